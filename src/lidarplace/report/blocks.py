"""What a report page is made of: sections of blocks (tables, figures, notes, trusted HTML), and
what a section function is given. :mod:`.html` builds them; ``templates/report.html.j2`` draws them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping


@dataclass(frozen=True)
class Cell:
    """One table cell."""

    text: str
    """What it shows."""
    num: bool = False
    """A number: right-aligned, tabular digits."""


@dataclass(frozen=True)
class Table:
    """A table block."""

    header: tuple[str, ...]
    """Column titles."""
    rows: tuple[tuple[Cell, ...], ...]
    """The rows, each one cell per column."""
    kind: str = "table"
    """Block kind, for the template."""


@dataclass(frozen=True)
class Figure:
    """An embedded image block."""

    name: str
    """Figure name (``data-figure`` attribute), e.g. ``cylinder``."""
    caption: str
    """Caption and alt text."""
    mime: str
    """``image/png`` or ``image/svg+xml``."""
    data: str
    """The image, base64."""
    kind: str = "figure"
    """Block kind, for the template."""


@dataclass(frozen=True)
class Note:
    """A line of text: a warning about something not shown (``note``) or a hint (``help``)."""

    text: str
    """The line."""
    kind: str = "note"
    """``note`` or ``help``."""


@dataclass(frozen=True)
class Markup:
    """HTML made by a trusted library (Plotly's view), put in the page as it is."""

    markup: str
    """The fragment."""
    kind: str = "html"
    """Block kind, for the template."""


@dataclass(frozen=True)
class Section:
    """One section of the page."""

    title: str
    """Heading."""
    id: str = ""
    """Element id (an anchor), or none."""
    blocks: tuple = ()
    """Table, Figure, Note and Markup blocks, in order."""
    needs_plotly: bool = False
    """The page must inline plotly.js for it."""
    collapsed: bool = False
    """Folded away under its title (details/summary): for raw dumps at the end."""


@dataclass(frozen=True)
class ReportContext:
    """What a section function is given."""

    result: Mapping
    """result.json."""
    config: Mapping | None
    """config.json, when there."""
    run_dir: Path | None
    """Where they live (figures/ beside them), when known."""
    raw: Mapping | None = None
    """result.json as written, when ``result`` is a view of it (a train run shows its placement)."""

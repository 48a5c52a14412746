"""Shared fixtures: the real vehicle meshes (skipped where absent) and a private cache directory."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
_NUMERIC = ("scale_to_m", "length_m", "width_m", "height_m")


def shared_mesh_root() -> Path:
    """Where the shared meshes live: $LIDARPLACE_TEST_MESHES, else ../shared/vehicles beside the repo."""
    env = os.environ.get("LIDARPLACE_TEST_MESHES")
    return Path(env) if env else REPO.parent / "shared" / "vehicles"


def read_manifest(root: Path) -> list[dict]:
    """Rows of ``root/manifest.csv`` with the numeric columns as floats ([] when there is none)."""
    file = root / "manifest.csv"
    if not file.is_file():
        return []
    with file.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        for key in _NUMERIC:
            row[key] = float(row[key])
    return rows


def _missing_reason(root: Path) -> str:
    return f"shared vehicle meshes not found at {root} (set LIDARPLACE_TEST_MESHES to the folder with manifest.csv)"


@pytest.fixture(scope="session")
def mesh_dir() -> Path:
    """The folder of shared real meshes (with manifest.csv); skips the test where it is absent."""
    root = shared_mesh_root()
    if not (root / "manifest.csv").is_file():
        pytest.skip(_missing_reason(root))
    return root


@pytest.fixture(scope="session")
def manifest(mesh_dir) -> list[dict]:
    """manifest.csv as dicts: path, label, class, format, scale_to_m, up_axis, length_axis, length_m,
    width_m, height_m (floats where numeric), license, attribution."""
    return read_manifest(mesh_dir)


def pytest_generate_tests(metafunc):
    """A test asking for ``manifest_row`` runs once per shared mesh (skipped where they are absent)."""
    if "manifest_row" in metafunc.fixturenames:
        root = shared_mesh_root()
        rows = read_manifest(root)
        if rows:
            metafunc.parametrize("manifest_row", rows, ids=[r["path"] for r in rows])
        else:
            metafunc.parametrize("manifest_row", [pytest.param(None, marks=pytest.mark.skip(reason=_missing_reason(root)))])


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    """Tests never read or write the user's ~/.cache/lidarplace."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LIDARPLACE_CACHE", str(tmp_path_factory.mktemp("lidarplace-cache")))
        yield


@pytest.fixture(scope="session")
def step_vehicle():
    """A 1 m high deck x in [-2, 0] and a 2 m high block x in [0, 2], both 2 m wide: a step to climb."""
    import numpy as np

    from lidarplace.vehicle import Vehicle

    low, high = Vehicle.box(2.0, 2.0, 1.0), Vehicle.box(2.0, 2.0, 2.0)
    vertices = np.vstack([low.vertices - [1.0, 0, 0], high.vertices + [1.0, 0, 0]])
    faces = np.vstack([low.faces, high.faces + len(low.vertices)])
    return Vehicle("step", vertices, faces)

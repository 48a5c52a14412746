"""The brief's sizes, kept true: no function in src/lidarplace over FUNCTION_LINES lines, no module
over MODULE_LINES lines except pure data tables (DATA_TABLES). Lines are counted with ``ast``: a
function from its ``def`` line to its last line (docstring and nested functions included,
decorators not), a module by its physical lines.

A Typer command (a function decorated with ``<app>.command(...)``) is counted from its docstring:
its parameter list is the command's option table, one line an option with its help text, which is
data the CLI shows rather than steps a reader follows (``optimize`` has 38 options). Its body, the
parsing and the calls, is held to the same limit as any function.
"""

import ast
from pathlib import Path


PACKAGE = Path(__file__).resolve().parents[1] / "src" / "lidarplace"
FUNCTION_LINES = 60
"""The brief: functions of about 60 lines at most."""
MODULE_LINES = 400
"""The brief: a module a reader can hold, about 400 lines at most."""
DATA_TABLES: dict[str, str] = {}
"""Modules (paths relative to src/lidarplace) allowed over MODULE_LINES because they are pure data
tables, each with the reason. None is today: body_styles.py, the largest table, is 324 lines."""


def modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def is_command(node) -> bool:
    """Whether a function is a Typer command: decorated with ``something.command(...)``."""
    return any(isinstance(d, ast.Call) and isinstance(d.func, ast.Attribute) and d.func.attr == "command"
               for d in node.decorator_list)


def function_lines(node) -> int:
    """Lines of a function from its ``def`` (a command: from its first statement) to its end."""
    first = node.body[0].lineno if is_command(node) else node.lineno
    return node.end_lineno - first + 1


def long_functions(path: Path, limit: int) -> list[tuple[str, int]]:
    """(qualified name with line number, lines) of every function in ``path`` longer than ``limit``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    lines = function_lines(child)
                    if lines > limit:
                        out.append((f"{name} (line {child.lineno})", lines))
                visit(child, name + ".")
            else:
                visit(child, prefix)

    visit(tree, "")
    return out


def module_lines(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def test_the_checker_counts_what_it_should(tmp_path):
    """The counting on a module written here: a 3-line function, a 62-line one (decorator not
    counted), and a method of 61 lines with a nested function of 5."""
    body = "\n".join(f"    x{i} = {i}" for i in range(60))
    source = ('def short():\n    """Doc."""\n    return 1\n\n'
              '@decorator\n@another\ndef long_one():\n    """Doc."""\n' + body + "\n\n"
              "class C:\n    def method(self):\n        def inner():\n            a = 1\n            b = 2\n"
              "            c = 3\n            return a + b + c\n"
              + "\n".join(f"        y{i} = {i}" for i in range(54)) + "\n        return inner\n")
    path = tmp_path / "m.py"
    path.write_text(source)
    found = dict(long_functions(path, FUNCTION_LINES))
    assert found == {"long_one (line 7)": 62, "C.method (line 71)": 61}
    assert long_functions(path, 61) == [("long_one (line 7)", 62)]
    assert dict(long_functions(path, 4)) == {**found, "C.method.inner (line 72)": 5}
    assert module_lines(path) == source.count("\n")


def test_a_command_is_counted_from_its_body(tmp_path):
    """A Typer command's option table is not counted, its body is; a decorator that is not
    ``.command(...)`` changes nothing."""
    options = "".join(f"    o{i}: int = {i},\n" for i in range(40))
    body = "".join(f"    x{i} = {i}\n" for i in range(59))
    source = ('@app.command()\ndef short_body(\n' + options + ') -> None:\n    """Doc."""\n    pass\n\n'
              '@app.command("long")\ndef long_body(\n' + options + ') -> None:\n    """Doc."""\n' + body +
              '\n@app.callback()\ndef not_a_command(\n' + options + ') -> None:\n    pass\n')
    path = tmp_path / "cli.py"
    path.write_text(source)
    # long_body: the docstring and 59 lines = 60, at the limit; not_a_command: def, 40 options, ")" and pass = 43
    assert long_functions(path, FUNCTION_LINES) == []
    assert long_functions(path, 59) == [("long_body (line 48)", 60)]
    assert dict(long_functions(path, 42)) == {"long_body (line 48)": 60, "not_a_command (line 152)": 43}


def test_no_function_over_the_limit():
    offenders = [f"{p.relative_to(PACKAGE)}: {name} is {n} lines"
                 for p in modules() for name, n in long_functions(p, FUNCTION_LINES)]
    assert not offenders, (f"functions over {FUNCTION_LINES} lines (split them into named steps):\n  "
                           + "\n  ".join(offenders))


def test_no_module_over_the_limit():
    allowed = DATA_TABLES.keys()
    offenders = [f"{p.relative_to(PACKAGE)}: {module_lines(p)} lines" for p in modules()
                 if module_lines(p) > MODULE_LINES and str(p.relative_to(PACKAGE)) not in allowed]
    assert not offenders, (f"modules over {MODULE_LINES} lines (split them by topic, or list a pure data "
                           "table in DATA_TABLES):\n  " + "\n  ".join(offenders))
    missing = [name for name in allowed if not (PACKAGE / name).is_file()]
    assert not missing, f"listed in DATA_TABLES but not in src/lidarplace: {', '.join(missing)}"

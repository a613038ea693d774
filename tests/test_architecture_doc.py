"""docs/architecture.md's module tables name every module of `flexsuite/`, `agents/` and `analysis/`, and no
module that is gone.

A module table is a Markdown table whose header's first cell is ``module``; the first cell of each of its rows
names files in backquotes: a path from the repository root (``flexsuite/suite.py``), a brace group
(``flexsuite/tasks/{reacher,thrower,ant}.py``), a bare name in the folder of the cell's path before it
(``flexsuite/entities/ant.py``, ``ant_observables.py``), or a package folder (``flexsuite/batched/``), which
stands for its ``__init__.py``.
"""

from __future__ import annotations

import re
from pathlib import Path, PurePosixPath

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
PACKAGES = ("flexsuite", "agents", "analysis")


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def _expand(token: str) -> list[str]:
    """``a/{x,y}.py`` -> ``a/x.py``, ``a/y.py``; any other token as it is."""
    match = re.fullmatch(r"(.*)\{([^}]*)\}(.*)", token)
    if match is None:
        return [token]
    head, choices, tail = match.groups()
    return [f"{head}{choice.strip()}{tail}" for choice in choices.split(",")]


def _first_cell_files(cell: str) -> list[str]:
    """The files a module row's first cell names (module docstring), as paths from the repository root."""
    files, folder = [], None
    for token in re.findall(r"`([^`]+)`", cell):
        for name in _expand(token):
            if not (name.endswith(".py") or name.endswith("/")):
                continue
            if name.endswith("/"):  # a package folder
                folder = PurePosixPath(name.rstrip("/"))
                path = folder / "__init__.py"
            elif "/" in name:
                folder = PurePosixPath(name).parent
                path = PurePosixPath(name)
            elif folder is not None:
                path = folder / name
            else:
                path = PurePosixPath(name)  # a bare name with no folder before it: names no module of a package
            files.append(str(path))
    return files


def documented_modules(text: str) -> list[str]:
    """Every file the module tables of Markdown `text` name, in order (repeats kept)."""
    named: list[str] = []
    in_module_table = previous_was_row = False
    for line in text.splitlines():
        is_row = line.lstrip().startswith("|")
        if is_row and not previous_was_row:  # a table's header
            in_module_table = _cells(line)[0].lower() == "module"
        elif is_row and in_module_table and not re.fullmatch(r"\|?[\s|:-]+\|?", line.strip()):
            named += _first_cell_files(_cells(line)[0])
        previous_was_row = is_row
    return named


def package_modules(root: Path) -> set[str]:
    """Every ``.py`` file of `PACKAGES` under `root`, as paths from `root`."""
    return {path.relative_to(root).as_posix() for package in PACKAGES for path in (root / package).rglob("*.py")}


def unlisted(text: str, modules: set[str]) -> list[str]:
    """The modules no module table of `text` names."""
    return sorted(modules - set(documented_modules(text)))


def gone(text: str, modules: set[str]) -> list[str]:
    """The files module tables of `text` name that are not among `modules`."""
    return sorted(set(documented_modules(text)) - modules)


def test_every_module_has_a_row():
    missing = unlisted(DOC.read_text(encoding="utf-8"), package_modules(ROOT))
    assert missing == [], f"docs/architecture.md has no module-table row naming: {', '.join(missing)}"


def test_no_row_names_a_module_that_is_gone():
    stale = gone(DOC.read_text(encoding="utf-8"), package_modules(ROOT))
    assert stale == [], f"docs/architecture.md names modules that do not exist: {', '.join(stale)}"


def test_each_module_has_one_row():
    named = documented_modules(DOC.read_text(encoding="utf-8"))
    twice = sorted({name for name in named if named.count(name) > 1})
    assert twice == [], f"docs/architecture.md names these modules in more than one row: {', '.join(twice)}"


PLANTED = """# Doc

| file | owner |
|---|---|
| `pkg/not_a_module_row.py` | a table of another kind: not read |

| module | one job |
|---|---|
| `pkg/` | the package |
| `pkg/a.py`, `b.py` | two modules of one folder |
| `pkg/sub/{c,d}.py` | a brace group |
| `pkg/sub/` | a package folder |
"""


def test_the_reading_covers_each_way_a_row_names_modules():
    assert documented_modules(PLANTED) == ["pkg/__init__.py", "pkg/a.py", "pkg/b.py", "pkg/sub/c.py",
                                           "pkg/sub/d.py", "pkg/sub/__init__.py"]


def test_a_planted_missing_row_and_a_row_for_a_gone_file_are_found():
    on_disk = {"pkg/__init__.py", "pkg/a.py", "pkg/b.py", "pkg/sub/__init__.py", "pkg/sub/c.py", "pkg/sub/d.py"}
    assert unlisted(PLANTED, on_disk) == [] and gone(PLANTED, on_disk) == []
    assert unlisted(PLANTED, {*on_disk, "pkg/e.py"}) == ["pkg/e.py"]  # a new module without its row
    assert gone(PLANTED, on_disk - {"pkg/b.py"}) == ["pkg/b.py"]  # a row for a removed module
    # the real document with one row taken out: its module is reported
    text = DOC.read_text(encoding="utf-8")
    row = next(line for line in text.splitlines() if line.startswith("| `flexsuite/seeding.py` |"))
    assert unlisted(text.replace(row + "\n", ""), package_modules(ROOT)) == ["flexsuite/seeding.py"]

"""Comparing a generated Markdown block (docs/tasks.md, docs/baselines.md) with a fresh regeneration, each
numeric cell within the tolerance of its column; reading a block out of its document and splicing a new one in.

A number that comes out of a chaotic rollout (the ant's contacts) is reproducible only on the machine that
recorded it: another CPU changes its last bits and the rollout amplifies them (`flexsuite.measure.reproducibility`).
Every such column is declared once in `COLUMN_TOLERANCES`, by its header, with the measured spread the
tolerance rests on; every other cell, and every line that is not a table row, must match as text. A table
regenerated after a real change of the physics or of a reward moves further than that and is reported.

    problems = differences(recorded_block, report.generated_markdown())   # [] when the docs are current
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence

NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """How far a column's printed numbers may move across machines: `absolute`, in the column's own unit,
    plus one unit in the last printed digit (two values that close can round that far apart); `why` says
    what it rests on (a measurement: docs/reliability.md, "Numbers recorded on another machine").

    `rows` narrows it to the rows of a kind: column -> the cell values for which it applies (e.g. the
    policies whose rollouts are chaotic); the column's other rows are compared exactly. Empty: every row.
    """

    absolute: float
    why: str
    rows: Mapping[str, frozenset[str]] = dataclasses.field(default_factory=dict)

    def applies(self, header: Sequence[str], row: Sequence[str]) -> bool:
        """Whether this tolerance holds for `row` of a table with `header` (see `rows`)."""
        cells = dict(zip(header, row, strict=False))
        return all(cells.get(column) in values for column, values in self.rows.items())


def tolerance_for(header: Sequence[str], row: Sequence[str], column: str,
                  tolerances: Mapping[str, Tolerance]) -> Tolerance | None:
    """The tolerance of `column` in this row, or None: compared exactly."""
    tolerance = tolerances.get(column)
    return tolerance if tolerance is not None and tolerance.applies(header, row) else None


# Measured: the range (largest minus smallest) of each column's printed numbers over 11 regenerations of
# docs/tasks.md's tables on one machine, from its own starts and from 10 nudged ones (`python -m
# flexsuite.measure.reproducibility --nudges 10`; docs/reliability.md, "Numbers recorded on another machine"); each
# tolerance is about twice that range. Rows and columns not listed never moved: they are compared exactly.
_CHAOTIC_POLICIES = {"policy": frozenset({"random", "trot"})}  # the zero policy's ant stands still: not chaotic
_PUCK_AT_REST = {"task": frozenset({"flex_thrower/throw"})}  # the thrower's puck rests in contact on the table
COLUMN_TOLERANCES: Mapping[str, Tolerance] = {
    # "Reference scores of the ant": means of 3 episodes of 200 control steps (episode lengths stay exact).
    "return": Tolerance(60.0, "the ant's contacts: ranges up to 30.1 (trot, level 4: 275.4 to 305.5)",
                        rows=_CHAOTIC_POLICIES),
    "forward distance (m)": Tolerance(3.0, "the ant's contacts: ranges up to 1.51 m (trot, level 4)",
                                      rows=_CHAOTIC_POLICIES),
    # "Ball-joint dynamics of the ant (measured)": peaks over every ball while the ant stands on the floor.
    "peak bend, pulse (rad)": Tolerance(0.015, "the ant's contacts, 22 control steps: ranges up to 0.007 rad"),
    "peak bend, bang-bang (rad)": Tolerance(0.12, "the ant's contacts, 200 control steps: ranges up to 0.056 rad"),
    "peak bend, trot (rad)": Tolerance(0.1, "the ant's contacts, 200 control steps: ranges up to 0.047 rad"),
    # "The bend in the arm tasks' inputs": the thrower's rows, a random policy and a puck at rest in contact.
    # Every row: the thrower's from the puck's resting contact; the reacher's is rounding noise of the bend's
    # closed-form roots (tasks version 2, level 8: 5.2e-16 to 5.6e-16 rad under nudged starts).
    "median error (rad)": Tolerance(5e-5, "the puck's resting contact: 2.9e-10 to 1.8e-5 rad; the reacher's"
                                    " roots: rounding noise, about 5e-16 rad (pinned: < 1e-3)"),
    # Tasks version 2's puck lies anywhere on the far side, where the random policy's link strikes it at a time
    # the nudge decides: the spread over 9 regenerations (own start and nudges 0-7) ranged 0.023 to 0.523 rad,
    # so this column of the thrower's rows is not a check of anything but its form.
    "bend spread (rad)": Tolerance(1.0, "the puck's contacts under a random policy (version 2's far-side puck): "
                                   "ranges 0.023 to 0.523 rad over 9 regenerations", rows=_PUCK_AT_REST),
}


def table_cells(line: str) -> tuple[str, ...] | None:
    """The cells of a Markdown table row (stripped), or None if `line` is not a table row."""
    stripped = line.strip()
    if not (stripped.startswith("|") and stripped.endswith("|") and len(stripped) > 1):
        return None
    return tuple(cell.strip() for cell in stripped[1:-1].split("|"))


def _is_separator(cells: Sequence[str]) -> bool:
    return all(set(cell) <= set("-:") and cell for cell in cells)


def _last_digit(number: str) -> float:
    """One unit in the last printed digit of `number` ("298.4" -> 0.1, "5" -> 1, "3.9e-16" -> 1e-17)."""
    mantissa, _, exponent = number.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def cell_difference(recorded: str, fresh: str, tolerance: Tolerance | None) -> str | None:
    """None if the two cells agree: as text, or (with a `tolerance`) the same text around numbers that are
    each within it; otherwise what differs."""
    if recorded == fresh:
        return None
    if tolerance is None:
        return f"{recorded!r} != {fresh!r} (compared exactly)"
    recorded_numbers, fresh_numbers = NUMBER.findall(recorded), NUMBER.findall(fresh)
    if NUMBER.sub("#", recorded) != NUMBER.sub("#", fresh) or len(recorded_numbers) != len(fresh_numbers):
        return f"{recorded!r} != {fresh!r} (not the same text around the numbers)"
    for a, b in zip(recorded_numbers, fresh_numbers, strict=True):
        allowed = tolerance.absolute + max(_last_digit(a), _last_digit(b))
        if abs(float(a) - float(b)) > allowed * (1 + 1e-9):
            return f"{recorded!r} != {fresh!r} (|difference| {abs(float(a) - float(b)):.4g} > {allowed:.4g})"
    return None


def row_differences(header: Sequence[str], recorded: Sequence[str], fresh: Sequence[str],
                    tolerances: Mapping[str, Tolerance] = COLUMN_TOLERANCES) -> list[str]:
    """What differs between two rows of a table with `header`, column by column (empty if they agree)."""
    if len(recorded) != len(fresh) or len(fresh) != len(header):
        return [f"{len(recorded)} cells recorded, {len(fresh)} regenerated, {len(header)} columns"]
    return [f"column {name!r}: {problem}" for name, a, b in zip(header, recorded, fresh, strict=True)
            if (problem := cell_difference(a, b, tolerance_for(header, recorded, name, tolerances))) is not None]


def differences(recorded: str, fresh: str, tolerances: Mapping[str, Tolerance] = COLUMN_TOLERANCES
                ) -> list[str]:
    """Every place where the regenerated block `fresh` departs from `recorded`, line by line: lines that are
    not table rows (headings, prose, headers, separators) exactly, table rows by `row_differences` under the
    header above them. Empty when the recorded block is current."""
    recorded_lines, fresh_lines = recorded.splitlines(), fresh.splitlines()
    if len(recorded_lines) != len(fresh_lines):
        return [f"{len(recorded_lines)} lines recorded, {len(fresh_lines)} regenerated"]
    problems: list[str] = []
    header: tuple[str, ...] | None = None
    for number, (a, b) in enumerate(zip(recorded_lines, fresh_lines, strict=True), start=1):
        cells_a, cells_b = table_cells(a), table_cells(b)
        in_body = header is not None and cells_a is not None and cells_b is not None
        if in_body and not _is_separator(cells_b):
            problems += [f"line {number}: {p}" for p in row_differences(header, cells_a, cells_b, tolerances)]
            continue
        if a != b:
            problems.append(f"line {number}: {a!r} != {b!r}")
        if cells_b is None:
            header = None
        elif header is None:
            header = cells_b
    return problems


def missing_rows(recorded: str, fresh_rows: Sequence[str], header: Sequence[str],
                 tolerances: Mapping[str, Tolerance] = COLUMN_TOLERANCES) -> list[str]:
    """The rows of `fresh_rows` (Markdown, one table's columns `header`) that no row of a table with that
    header in `recorded` matches within the tolerances (a document that holds more rows than were
    recomputed: docs/baselines.md)."""
    candidates, current = [], None
    for line in recorded.splitlines():
        cells = table_cells(line)
        if cells is None:
            current = None
        elif current is None:
            current = cells
        elif tuple(current) == tuple(header) and not _is_separator(cells):
            candidates.append(cells)
    return [row for row in fresh_rows
            if not any(not row_differences(header, cells, table_cells(row), tolerances) for cells in candidates)]


def block(document: str, start: str, end: str) -> str:
    """The text of `document` from the marker `start` to the marker `end`, both included."""
    if start not in document or end not in document:
        raise ValueError(f"the document has no generated block between {start!r} and {end!r}")
    return document[document.index(start): document.index(end) + len(end)]


def splice(document: str, generated: str, start: str, end: str) -> str:
    """`document` with its block from the marker `start` to `end` replaced by `generated` (which carries the
    markers itself), or with `generated` appended where the document has no such block."""
    if start in document and end in document:
        head = document[: document.index(start)]
        tail = document[document.index(end) + len(end):]
        return head + generated + tail
    return document.rstrip("\n") + "\n\n" + generated + "\n"


def column_spread(reference: str, others: Sequence[str], tolerances: Mapping[str, Tolerance] = COLUMN_TOLERANCES
                  ) -> dict[str, float]:
    """How far the printed numbers of each column moved between `reference` and each block of `others` (the
    same lines: regenerations from nudged starts, `flexsuite.measure.reproducibility`): the largest |difference|,
    over every table with the column, keyed by the column's header, with " (exact)" added for the cells that
    `tolerances` compares exactly (these must never move); columns that never moved are left out. How
    `COLUMN_TOLERANCES` was measured."""
    spread: dict[str, float] = {}
    for other in others:
        header = None
        for a, b in zip(reference.splitlines(), other.splitlines(), strict=True):
            cells_a, cells_b = table_cells(a), table_cells(b)
            if cells_a is None or cells_b is None or header is None:
                header = None if cells_a is None or cells_b is None else cells_a
                continue
            if _is_separator(cells_a):
                continue
            for name, x, y in zip(header, cells_a, cells_b, strict=True):
                key = name if tolerance_for(header, cells_a, name, tolerances) else f"{name} (exact)"
                xs, ys = NUMBER.findall(x), NUMBER.findall(y)
                moved = [abs(float(p) - float(q)) for p, q in zip(xs, ys, strict=True)] if len(xs) == len(ys) \
                    else []
                moved = moved or [float("inf")]  # the text around the numbers changed
                if x != y:
                    spread[key] = max(spread.get(key, 0.0), *moved)
    return spread


def section(document: str, heading: str) -> str:
    """The body of the section ``### heading`` of a generated block: from the blank line after the heading to
    the next heading or HTML comment (the block's end marker), without the blank lines around it."""
    marker = f"### {heading}\n\n"
    if marker not in document:
        raise ValueError(f"the document has no section {heading!r}")
    start = document.index(marker) + len(marker)
    ends = [i for i in (document.find("\n\n### ", start), document.find("\n\n<!--", start)) if i >= 0]
    return document[start: min(ends, default=len(document))].strip("\n")

"""The one validating reader of a sweep's result files: each file checked against what its writer writes.

    summary = results.read(path, "summary")       # DamagedResult naming the file and what is wrong with it
    results.problem(path, "robustness")           # None (sound or absent) or what is wrong, in words
    results.set_aside(path)                       # path.damaged-<UTC time>: kept for the user, never deleted

Kinds (`KINDS`): a training run's ``summary.json`` (`agents.trainer.Trainer.finish`), a robustness evaluation
(`analysis.experiments.work.robustness`), a cell of reference scores (`work.references`), a run's primary score
(`work.score`), an information job (`work.information`), a failure report (``failures/<job key>.json``) and
``definition.json``. A file is damaged when it is not JSON (empty, truncated, garbled, not UTF-8), is not an
object, lacks a field the experiments read, or holds a value of the wrong type there (a string where a number
belongs). The sweep treats a damaged result as not done: `flexsuite-experiment run` sets it aside and redoes its
job, `status` lists it, `tables` and `report` name it instead of failing with the reader's own error.
"""

from __future__ import annotations

import json
import numbers
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

DAMAGED_SUFFIX = ".damaged-"


class DamagedResult(ValueError):
    """A result file that cannot be read as its kind: `path` and `problem` (in words)."""

    def __init__(self, path: Path | str, problem: str):
        super().__init__(f"{path} is damaged: {problem}")
        self.path, self.problem = Path(path), problem


class _Bad(Exception):
    """What a schema found wrong (the reader adds the file)."""


def _describe(value) -> str:
    text = json.dumps(value)
    return f"{text[:40]}..." if len(text) > 43 else text


def _type_name(value) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(value), "a number")


def _field(obj: dict, name: str, check: Callable[[object], bool], what: str, where: str = ""):
    if not isinstance(obj, dict):
        raise _Bad(f"{where or 'the file'} is {_type_name(obj)}, not an object")
    if name not in obj:
        raise _Bad(f"no {where + '.' if where else ''}{name!r} field")
    value = obj[name]
    if not check(value):
        raise _Bad(f"{where + '.' if where else ''}{name!r} is {_describe(value)} ({_type_name(value)}), "
                   f"not {what}")
    return value


def _number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _number_or_null(value) -> bool:
    return value is None or _number(value)


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _text(value) -> bool:
    return isinstance(value, str)


def _object(value) -> bool:
    return isinstance(value, dict)


def _list(value) -> bool:
    return isinstance(value, list)


def _summary(obj) -> None:
    for name in ("best_eval_return", "final_success_rate"):
        _field(obj, name, _number_or_null, "a number or null")
    for name in ("final_eval_return", "train_time_s"):
        _field(obj, name, _number, "a number")
    for name in ("steps", "episodes"):
        _field(obj, name, _integer, "an integer")


def _level_rows(obj, policy: str, levels: list) -> None:
    rows = _field(obj, policy, _list, "a list of rows, one per level")
    if len(rows) != len(levels):
        raise _Bad(f"{policy!r} has {len(rows)} rows for {len(levels)} levels")
    for i, row in enumerate(rows):
        where = f"{policy}[{i}]"
        _field(row, "flex", _integer, "an integer level", where)
        _field(row, "return", _number, "a number", where)
        _field(row, "success_rate", _number_or_null, "a number or null", where)


def _robustness(obj) -> None:
    levels = _field(obj, "levels", _list, "a list of levels")
    for policy in ("best", "final"):
        _level_rows(obj, policy, levels)


def _reference(obj) -> None:
    scores = _field(obj, "scores", _object, "an object of scores per policy")
    for name in ("zero", "random"):
        _field(scores, name, _object, "an object", "scores")
    for name, score in scores.items():
        _field(score, "return", _number, "a number", f"scores.{name}")


def _score(obj) -> None:
    _field(obj, "level", _integer, "an integer level")
    _field(obj, "return", _number, "a number")
    _field(obj, "return_se", _number_or_null, "a number or null")
    _field(obj, "success_rate", _number_or_null, "a number or null")
    returns = _field(obj, "returns", _list, "a list of per-episode returns")
    if not returns or not all(_number(r) for r in returns):
        raise _Bad("'returns' must be a non-empty list of numbers")


def _information(obj) -> None:
    rows = _field(obj, "rows", _list, "a list of rows")
    for i, row in enumerate(rows):
        for name in ("robot", "sensors", "target", "label"):
            _field(row, name, _text, "a string", f"rows[{i}]")
        _field(row, "level", _integer, "an integer level", f"rows[{i}]")


def _failure(obj) -> None:
    _field(obj, "error", _text, "a string")


def _definition(obj) -> None:
    """Any JSON object: one that describes another content is not damaged but another definition, which
    `layout.prepare_folders` refuses (results are never mixed)."""
    if not isinstance(obj, dict):
        raise _Bad(f"the file is {_type_name(obj)}, not an object")


class Schema(NamedTuple):
    """A kind of result file: what it is, in words (a damage report says "not <what>"), and its check (raises
    `_Bad` saying what is wrong)."""

    what: str
    check: Callable[[object], None]


# Every kind of result file, declared once: a new kind of job whose result has a shape of its own adds its
# entry here (`analysis.experiments.registry.JobKind.result_kind` names it).
SCHEMAS: dict[str, Schema] = {
    "summary": Schema("a training run's summary", _summary),
    "robustness": Schema("a robustness evaluation", _robustness),
    "reference": Schema("a cell of reference scores", _reference),
    "score": Schema("a run's primary score", _score),
    "information": Schema("an information job's result", _information),
    "failure": Schema("a failure report", _failure),
    "definition": Schema("a results folder's definition", _definition),
}
KINDS = tuple(SCHEMAS)


def read(path: Path | str, kind: str):
    """The JSON object of the result file `path` of `kind` (`KINDS`), checked. Raises FileNotFoundError for no
    file and DamagedResult (a ValueError naming the file and what is wrong) for a damaged one."""
    path = Path(path)
    data = path.read_bytes()
    if not data.strip():
        raise DamagedResult(path, "the file is empty" if not data else "the file holds only whitespace")
    try:
        obj = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise DamagedResult(path, f"not UTF-8 text (byte {e.start} of {len(data)})") from None
    except json.JSONDecodeError as e:
        ends = e.pos >= len(data.rstrip()) or e.msg.startswith("Unterminated")
        cut = " (cut short: the file ends mid-way)" if ends else ""
        raise DamagedResult(path, f"not JSON: {e.msg} at line {e.lineno} column {e.colno}{cut}") from None
    try:
        SCHEMAS[kind].check(obj)
    except _Bad as e:
        raise DamagedResult(path, f"not {SCHEMAS[kind].what}: {e}") from None
    return obj


def read_if_sound(path: Path | str, kind: str):
    """`read`'s object, or None where the file is absent or damaged (a caller that lists damage separately:
    `problem`)."""
    try:
        return read(path, kind)
    except (FileNotFoundError, DamagedResult):
        return None


def problem(path: Path | str, kind: str) -> str | None:
    """What is wrong with the result file `path` (`read`'s words), or None where it is sound or absent."""
    try:
        read(path, kind)
    except FileNotFoundError:
        return None
    except DamagedResult as e:
        return e.problem
    return None


def set_aside(path: Path | str) -> Path:
    """Rename the damaged file `path` to ``<name>.damaged-<UTC time>`` beside it (never deleted: the user may
    want it), so that its job runs again; the new path."""
    path = Path(path)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    target = path.with_name(f"{path.name}{DAMAGED_SUFFIX}{stamp}")
    n = 1
    while os.path.lexists(target):
        n += 1
        target = path.with_name(f"{path.name}{DAMAGED_SUFFIX}{stamp}-{n}")
    os.rename(path, target)
    return target


def set_aside_files(folder: Path | str) -> list[Path]:
    """The damaged files set aside under `folder` (any depth), sorted."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.rglob(f"*{DAMAGED_SUFFIX}*") if p.is_file())

"""What a resume restores, as one record: the trainer's counters and a list of `Part`s, each saved and restored
by the same entry (so a new piece of state is added in one place, `Member.parts`).

`latest/`'s meta.json holds the counters as top-level keys and each JSON part at its key (`("rng", "act")` is
`meta["rng"]["act"]`); array parts are `.npz` files named by their key. Checkpoints written before this module
have the same keys, so they restore unchanged.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass


@dataclass
class TrainerState:
    """The trainer's counters (meta.json keys of the same names)."""

    step: int = 0  # environment steps taken (heat-up included)
    episode: int = 0  # training episodes finished
    evals: int = 0  # evaluations done
    best_return: float | None = None  # the best mean evaluation return (best/ holds its policy); None: none yet
    best_step: int | None = None  # the env step best/ was saved at
    last_eval: float | None = None  # the last evaluation's mean return
    last_eval_step: int | None = None
    elapsed: float = 0.0  # wall seconds of training across resumes (informational)
    done: bool = False  # training finished (only the final re-evaluation may be left)


@dataclass(frozen=True)
class Part:
    """One piece of resumable state: `get()` its value now, `set(value)` restores it. `key` is its place in
    meta.json (a JSON value) or, with `array`, the stem of the .npz file of its {name: array}."""

    key: tuple[str, ...]
    get: Callable[[], object]
    set: Callable[[object], None]
    array: bool = False


def counter_parts(state: TrainerState) -> list[Part]:
    """One Part per TrainerState field, a top-level meta.json key."""
    return [Part((f.name,), lambda n=f.name: getattr(state, n), lambda v, n=f.name: setattr(state, n, v))
            for f in dataclasses.fields(state)]


def save(parts: Sequence[Part]) -> tuple[dict[str, dict], dict]:
    """(arrays, meta) holding every part's value."""
    arrays, meta = {}, {}
    for part in parts:
        if part.array:
            arrays[part.key[0]] = part.get()
            continue
        node = meta
        for k in part.key[:-1]:
            node = node.setdefault(k, {})
        node[part.key[-1]] = part.get()
    return arrays, meta


def restore(parts: Sequence[Part], arrays: dict[str, dict], meta: dict) -> None:
    """Set every part from `save`'s (arrays, meta), in the order of `parts`."""
    for part in parts:
        if part.array:
            part.set(arrays[part.key[0]])
            continue
        value = meta
        for k in part.key:
            value = value[k]
        part.set(value)

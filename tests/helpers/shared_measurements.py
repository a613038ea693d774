"""Measurements that several tests make of the same robot: each computed once per test session.

The arm's measured dynamics (`flexsuite.measure.dynamics`) and the ant's (`flexsuite.measure.ant_dynamics`) are
pure functions of their arguments (a level, a tasks version: each builds its own model and rolls it out), and
the tests of those modules and the check of docs/tasks.md's generated tables (which prints them) ask for the same
measurements: the arm's alone take minutes. A test that asks for the fixture `shared_measurements`
(tests/conftest.py) gets these functions memoised in a dictionary the session keeps; every other test, and any
code run under a patch of the physics (nudged starts, a changed reward), computes them afresh."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable

# (module, function) pairs; report.py imports `pulse_response` by name, and the patch follows it there.
MEASUREMENTS = (
    ("flexsuite.measure.dynamics", "free_release"),
    ("flexsuite.measure.dynamics", "held_release"),
    ("flexsuite.measure.dynamics", "worst_bang_bang"),
    ("flexsuite.measure.dynamics", "pulse_response"),
    ("flexsuite.measure.ant_dynamics", "free_bending"),
    ("flexsuite.measure.ant_dynamics", "bend_summary"),
    ("flexsuite.measure.ant_dynamics", "resonant_half_period"),
    ("flexsuite.measure.ant_dynamics", "standing_height"),
)
IMPORTED_BY_NAME = ("flexsuite.measure.report",)


def memoised(function: Callable, memo: dict) -> Callable:
    """`function` remembering its results in `memo`, keyed by its name and the repr of its bound arguments
    (defaults filled in, so `f(3)` and `f(3, version=2)` are one call where 2 is the default; floats print
    exactly)."""
    signature = inspect.signature(function)

    @functools.wraps(function)
    def once(*args, **kwargs):
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        key = (function.__module__, function.__qualname__, repr(tuple(bound.arguments.items())))
        if key not in memo:
            memo[key] = function(*args, **kwargs)
        return memo[key]

    return once


def share(monkeypatch, memo: dict) -> None:
    """Patch (for one test, with `monkeypatch`) every function of `MEASUREMENTS`, and the modules of
    `IMPORTED_BY_NAME` that imported one by name, with its memoised form over `memo`."""
    import importlib

    for module_name, name in MEASUREMENTS:
        module = importlib.import_module(module_name)
        original = getattr(module, name)
        once = memoised(original, memo)
        monkeypatch.setattr(module, name, once)
        for importer in map(importlib.import_module, IMPORTED_BY_NAME):
            if getattr(importer, name, None) is original:
                monkeypatch.setattr(importer, name, once)

"""The flexibility tables: levels 0..8 of every tasks version (`ladder`), and `LEVELS`, the first one.

Level 0 is rigid (no pseudo-joint in the model). Levels 1..8 give the hidden pseudo-joint a spring of a
natural period and damping ratio from the version's `flexsuite.versions.ArmDesign` (the periods and damping
ratios are data there, the one source of truth):

* `LEVELS` (version 1, and the ant's ladder in every version, `flexsuite.entities.ant.ball_period`): a
  geometric ladder from 0.05 s (stiff) to 0.5 s (floppy), damping ratio 0.1.
* version 2 (the arm's default): the periods at which a PD controller tuned once on the rigid arm loses a
  comparable share of its ``stay`` return per level (docs/tasks.md), damping ratio 0.02.

The paper scanned flexibility "by adjusting the time-constant on the middle joint"; we use
MuJoCo's ``springdamper="timeconst dampratio"`` joint attribute, which makes the compiler choose stiffness
and damping from the joint's effective inertia so the mass-spring-damper has that time constant and damping
ratio. In MuJoCo's convention the natural period is ``2 * pi * timeconst * dampratio``.

See ``docs/tasks.md`` for the compiled stiffness, damping and measured bends per level. Points between the
levels and explicit springs (``flex=3.5``, ``flex=dict(period=..., damping_ratio=...)``) and springs drawn
per episode are `flexsuite.flexibility`'s.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import re

from flexsuite import versions

NUM_LEVELS = 9
DEFAULT_LEVEL = 4
STIFFEST_PERIOD = versions.DESIGNS[1].arm.periods[0]  # seconds, level 1 of `LEVELS` (0.05 s)
FLOPPIEST_PERIOD = versions.DESIGNS[1].arm.periods[-1]  # seconds, level 8 of `LEVELS` (0.5 s)
DAMPING_RATIO = versions.DESIGNS[1].arm.damping_ratio  # of `LEVELS` (0.1)


@dataclasses.dataclass(frozen=True)
class FlexLevel:
    """One flexibility level.

    Attributes:
      level: index 0..8 of the table; a float between two levels for a point on the ladder between them
        (`flexsuite.flexibility.interpolate`); None for an explicit spring (``flex=dict(period=...)``), whose
        period is the robot's own (the ant does not compress it, `flexsuite.entities.ant.ball_period`).
      period: undamped natural period of the pseudo-joint's mass-spring-damper in seconds (None if rigid).
      damping_ratio: dimensionless damping ratio zeta (None if rigid).
    """

    level: int | float | None
    period: float | None
    damping_ratio: float | None

    @property
    def rigid(self) -> bool:
        return self.period is None

    @property
    def time_constant(self) -> float | None:
        """MuJoCo's springdamper time constant in seconds: period / (2 pi zeta)."""
        if self.rigid:
            return None
        return self.period / (2.0 * math.pi * self.damping_ratio)

    def springdamper(self) -> tuple[float, float] | None:
        """The ``(timeconst, dampratio)`` pair for MuJoCo's ``springdamper`` attribute (None if rigid)."""
        if self.rigid:
            return None
        return (self.time_constant, self.damping_ratio)


@functools.cache
def _build_table(arm: versions.ArmDesign) -> tuple[FlexLevel, ...]:
    flexible = tuple(FlexLevel(level=i + 1, period=float(p), damping_ratio=arm.damping_ratio)
                     for i, p in enumerate(arm.periods))
    return (FlexLevel(level=0, period=None, damping_ratio=None), *flexible)


LEVELS: tuple[FlexLevel, ...] = _build_table(versions.DESIGNS[1].arm)
VALID_LEVELS: tuple[int, ...] = tuple(level.level for level in LEVELS)


def ladder(version: object = versions.TASKS_VERSION) -> tuple[FlexLevel, ...]:
    """The arm's levels 0..8 of a tasks version (`flexsuite.versions`; ValueError naming the valid ones); the
    same tuple of the same `FlexLevel` objects at every call."""
    return _build_table(versions.design(version).arm)


def get_level(level: object, levels: tuple[FlexLevel, ...] = LEVELS) -> FlexLevel:
    """Returns the `FlexLevel` of `levels` (a `ladder`, default `LEVELS`) for an integer level 0..8.

    Raises:
      ValueError: for anything that is not an integer in 0..8 (floats such as 2.5, strings, booleans),
        naming the valid levels.
    """
    valid = f"valid levels are the integers {VALID_LEVELS[0]}..{VALID_LEVELS[-1]}"
    if isinstance(level, bool) or not isinstance(level, numbers.Integral):
        raise ValueError(f"flex level must be an integer, got {level!r} ({type(level).__name__}); {valid}.")
    if not 0 <= int(level) < NUM_LEVELS:
        raise ValueError(f"unknown flex level {level!r}; {valid}.")
    return levels[int(level)]


def parse_levels(tokens: list[str] | tuple[str, ...]) -> tuple[int, ...]:
    """Levels from command-line words: integers ("0 4 8") and inclusive ranges ("0-8", "2-4"), mixed freely
    ("0 2-4 8"), in the order given.

    Raises:
      ValueError: for no words, a word that is neither an integer nor a range low-high with low <= high, a
        level outside 0..8 or a level given twice, naming the valid levels.
    """
    valid = (f"valid levels are the integers {VALID_LEVELS[0]}..{VALID_LEVELS[-1]}, given as a list "
             f"(0 4 8) or ranges ({VALID_LEVELS[0]}-{VALID_LEVELS[-1]})")
    if not tokens:
        raise ValueError(f"no levels given; {valid}.")
    levels: list[int] = []
    for token in tokens:
        word = re.fullmatch(r"\s*(-?\d+)\s*(?:-\s*(\d+)\s*)?", token)
        if word is None:
            raise ValueError(f"cannot read the level {token!r}; {valid}.")
        low, high = word.groups()
        span = [int(low)] if high is None else range(int(low), int(high) + 1)
        if not span:
            raise ValueError(f"the level range {token!r} is empty (its low end exceeds its high end); {valid}.")
        for level in span:
            if level not in VALID_LEVELS:
                raise ValueError(f"unknown flex level {level} (in {token!r}); {valid}.")
            if level in levels:
                raise ValueError(f"level {level} is given twice (in {token!r}); {valid}.")
            levels.append(level)
    return tuple(levels)

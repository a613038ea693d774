"""Flexibility as a parameter: the ``flex`` task keyword in all its forms, and the per-episode draws.

``flex`` (`resolve`) takes:

* an integer level 0..8: the ladder's entry itself (the task's ladder, `flexsuite.levels.ladder` of its
  tasks version; `flexsuite.levels.LEVELS` by default), so the compiled model and every trajectory are
  exactly the integer level's (a float with an integer value, 4.0, is that level too);
* a float in [1, 8]: a point on the same ladder between two levels (`interpolate`): log-period linear and
  damping-ratio linear in the level, ``T(x) = T_i ** (1 - f) * T_(i+1) ** f`` and
  ``zeta(x) = (1 - f) zeta_i + f zeta_(i+1)`` with ``i = floor(x)``, ``f = x - i``; on version 1's geometric
  ladder that is ``T(x) = 0.05 s * 10 ** ((x - 1) / 7)``. A float in (0, 1) is refused: level 0 has no
  pseudo-joint to interpolate towards (a stiffer spring than level 1's is ``dict(period=...)``);
* ``dict(period=T, damping_ratio=zeta)``: an explicit spring, period in seconds, for the robot as it is
  (the ant's ball springs get this period directly, not the ant's compressed ladder);
* ``dict(timeconst=tc, dampratio=zeta)``: MuJoCo's own ``springdamper="timeconst dampratio"`` pair, the
  natural period being ``2 pi tc zeta``. The paper "scan[ned] through different levels of flexibility by
  adjusting the time-constant on the middle joint"; its authors' launch scripts list the time constants
  0.0, 0.05, 0.10, ..., 0.40 s, and their damping ratio is unpublished. ``timeconst=0`` (and ``period=0``)
  is the rigid arm: no pseudo-joint, as level 0.

Per-episode draws (`EpisodeDraws`, made by `episode_draws`), from the task's own random state at the start of
each episode (so ``random=seed`` runs are reproducible), written into the compiled model's fields
(``jnt_stiffness``, ``dof_damping``, ``body_mass``) without recompiling:

* ``flex_range=(a, b)``: a level uniform in [a, b] (1 <= a <= b <= 8), mapped by `interpolate`;
* ``period_range=(lo, hi)`` (seconds, log-uniform) and/or ``damping_ratio_range=(lo, hi)`` (uniform); the
  one not drawn is the compiled ``flex``'s;
* ``payload=m`` or ``payload_range=(lo, hi)`` (kg, uniform; arm tasks): a point mass at the arm's tip.

A range may be a single point (lo == hi). Every bad value raises one ValueError naming the valid choices.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping

import numpy as np

from flexsuite.levels import DEFAULT_LEVEL, LEVELS, NUM_LEVELS, FlexLevel, get_level

TOP_LEVEL = NUM_LEVELS - 1  # 8
FORMS = ("an integer level 0..8", "a float level in [1, 8]", "dict(period=s, damping_ratio=zeta)",
         "dict(timeconst=s, dampratio=zeta)")
DICT_FORMS = ({"period", "damping_ratio"}, {"timeconst", "dampratio"})
# The units of `flexibility` readings (a robot's ``flexibility(physics)``) and of a task's ``flex_<name>``
# diagnostics.
UNITS = {"period": "s", "damping_ratio": "1", "stiffness": "N m/rad", "damping": "N m s/rad", "payload": "kg"}
RIGID = LEVELS[0]


def spring_constants(inertia: float, level: FlexLevel) -> tuple[float, float]:
    """``(stiffness N m/rad, damping N m s/rad)`` of a mass-spring-damper of `inertia` (kg m^2) with the
    level's natural period T and damping ratio zeta: ``k = I w^2``, ``b = 2 zeta I w``, ``w = 2 pi / T``;
    MuJoCo's ``springdamper`` gives the same from ``I = 1 / dof_invweight0``."""
    omega = 2.0 * math.pi / level.period
    return inertia * omega**2, 2.0 * level.damping_ratio * inertia * omega


def spring_reading(inertia: np.ndarray, stiffness: np.ndarray, damping: np.ndarray) -> dict[str, np.ndarray]:
    """Period (s) and damping ratio of springs (N m/rad, N m s/rad) on `inertia` (kg m^2), and the springs:
    `flexibility.UNITS`; broadcasts."""
    return {"period": 2.0 * np.pi * np.sqrt(inertia / stiffness),
            "damping_ratio": damping / (2.0 * np.sqrt(stiffness * inertia)),
            "stiffness": np.asarray(stiffness, dtype=float), "damping": np.asarray(damping, dtype=float)}


def _valid() -> str:
    return "valid flex values are " + ", ".join(FORMS)


def _number(value: object, name: str, valid: str) -> float:
    """`value` as a finite float, else ValueError naming `valid`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}; {valid}.")
    return float(value)


def interpolate(level: float, levels: tuple[FlexLevel, ...] = LEVELS) -> FlexLevel:
    """The point of `levels` (a `flexsuite.levels.ladder`) at a level in [1, 8]: log-period and damping-ratio
    linear between the two table levels around it (the module docstring); an integral value gives the
    table's entry itself."""
    if level == int(level):
        return levels[int(level)]
    low = math.floor(level)
    f = level - low
    a, b = levels[low], levels[low + 1]
    period = math.exp((1.0 - f) * math.log(a.period) + f * math.log(b.period))
    return FlexLevel(level=float(level), period=period, damping_ratio=(1.0 - f) * a.damping_ratio
                     + f * b.damping_ratio)


def _explicit(spec: Mapping) -> FlexLevel:
    keys = set(spec)
    if keys not in DICT_FORMS:
        raise ValueError(f"a flex dict has the keys {sorted(DICT_FORMS[0])} or {sorted(DICT_FORMS[1])}, got "
                         f"{sorted(map(str, keys))}; {_valid()}.")
    valid = "periods and time constants are >= 0 s (0: rigid), damping ratios > 0"
    if keys == DICT_FORMS[0]:
        period = _number(spec["period"], "period", valid)
        zeta = _number(spec["damping_ratio"], "damping_ratio", valid)
    else:
        timeconst = _number(spec["timeconst"], "timeconst", valid)
        zeta = _number(spec["dampratio"], "dampratio", valid)
        period = 2.0 * math.pi * timeconst * zeta
        if timeconst < 0:
            raise ValueError(f"timeconst must be >= 0, got {timeconst}; {valid}.")
    if period < 0 or zeta <= 0:
        raise ValueError(f"got period {period} s and damping ratio {zeta}; {valid}.")
    return RIGID if period == 0 else FlexLevel(level=None, period=period, damping_ratio=zeta)


def resolve(flex: object = DEFAULT_LEVEL, levels: tuple[FlexLevel, ...] = LEVELS) -> FlexLevel:
    """The `FlexLevel` of a ``flex`` value in any of the module docstring's forms (a `FlexLevel` passes), on
    the ladder `levels` (`flexsuite.levels.ladder` of a tasks version; default `flexsuite.levels.LEVELS`).

    Raises:
      ValueError: for a level outside [0, 8] or in (0, 1), a non-finite or negative period, time constant or
        damping ratio, a dict with other keys, or another type, naming the valid forms.
    """
    if isinstance(flex, FlexLevel):
        return flex
    if isinstance(flex, Mapping):
        return _explicit(flex)
    if isinstance(flex, numbers.Integral) and not isinstance(flex, bool):
        return get_level(flex, levels)  # its message names the integer levels, as the command lines take them
    if isinstance(flex, bool) or not isinstance(flex, numbers.Real):
        raise ValueError(f"flex must be a level or a dict, got {flex!r} ({type(flex).__name__}); {_valid()}.")
    level = _number(flex, "flex", _valid())
    if not 0 <= level <= TOP_LEVEL:
        raise ValueError(f"flex level {flex!r} is outside [0, {TOP_LEVEL}]; {_valid()}.")
    if level == int(level):
        return levels[int(level)]
    if level < 1:
        raise ValueError(f"flex level {flex!r} lies between level 0, which has no pseudo-joint, and level 1: "
                         f"nothing to interpolate; a spring stiffer than level 1's (period "
                         f"{levels[1].period:.4g} s) is dict(period=..., damping_ratio=...); {_valid()}.")
    return interpolate(level, levels)


def check_range(value: object, name: str, low: float, high: float = math.inf, unit: str = "",
                above_low: bool = False) -> tuple[float, float]:
    """`value` as a (lo, hi) pair of finite numbers with low <= lo <= hi <= high (low < lo if `above_low`).

    Raises:
      ValueError: for anything else (not a pair, empty, reversed, out of bounds, non-finite), naming the
        valid ranges.
    """
    top = "" if high == math.inf else f" <= {high}"
    valid = f"{name} is a pair (lo, hi) of finite numbers with {low} {'<' if above_low else '<='} lo <= hi{top}{unit}"
    if isinstance(value, str | bytes | Mapping) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"{name} must be a pair (lo, hi), got {value!r}; {valid}.")
    lo, hi = (_number(v, name, valid) for v in value)
    if lo > hi:
        raise ValueError(f"{name} {tuple(value)} is reversed (lo > hi); {valid}.")
    if lo < low or hi > high or (above_low and lo == low):
        raise ValueError(f"{name} {tuple(value)} is out of bounds; {valid}.")
    return lo, hi


def check_payload(value: object) -> float:
    """A payload mass, kg: a finite number >= 0; else ValueError."""
    mass = _number(value, "payload", "a payload is a mass >= 0 kg")
    if mass < 0:
        raise ValueError(f"payload must be >= 0 kg, got {mass}.")
    return mass


@dataclasses.dataclass(frozen=True)
class EpisodeDraws:
    """What a task draws at the start of every episode, in this order from its random state.

    Attributes:
      fixed: the compiled `FlexLevel`: the damping ratio or period not drawn.
      level_range: (a, b): a level uniform in [a, b] (`interpolate`), or None.
      period_range: (lo, hi) seconds, log-uniform, or None.
      damping_ratio_range: (lo, hi), uniform, or None.
      payload: a fixed tip mass (kg), or None.
      payload_range: (lo, hi) kg, uniform, or None.
      levels: the ladder `level_range` draws on (`flexsuite.levels.ladder`).
    """

    fixed: FlexLevel
    level_range: tuple[float, float] | None = None
    period_range: tuple[float, float] | None = None
    damping_ratio_range: tuple[float, float] | None = None
    payload: float | None = None
    payload_range: tuple[float, float] | None = None
    levels: tuple[FlexLevel, ...] = LEVELS

    @property
    def draws_spring(self) -> bool:
        return any(r is not None for r in (self.level_range, self.period_range, self.damping_ratio_range))

    @property
    def has_payload(self) -> bool:
        return self.payload is not None or self.payload_range is not None

    def spring(self, random_state: np.random.RandomState) -> FlexLevel:
        """The episode's spring, drawn from `random_state` (advanced in place)."""
        if self.level_range is not None:
            return interpolate(float(random_state.uniform(*self.level_range)), self.levels)
        period, zeta = self.fixed.period, self.fixed.damping_ratio
        if self.period_range is not None:
            period = float(np.exp(random_state.uniform(*np.log(self.period_range))))
        if self.damping_ratio_range is not None:
            zeta = float(random_state.uniform(*self.damping_ratio_range))
        # An undrawn period stays the compiled level's, on its ladder (the ant compresses it, `ball_period`).
        level = self.fixed.level if self.period_range is None else None
        return FlexLevel(level=level, period=period, damping_ratio=zeta)

    def payload_mass(self, random_state: np.random.RandomState) -> float:
        """The episode's tip mass, kg (drawn from `random_state` for a range)."""
        if self.payload_range is not None:
            return float(random_state.uniform(*self.payload_range))
        return float(self.payload)


def episode_draws(flex: object = None, flex_range: object = None, period_range: object = None,
                  damping_ratio_range: object = None, levels: tuple[FlexLevel, ...] = LEVELS
                  ) -> tuple[FlexLevel, EpisodeDraws | None]:
    """The compiled `FlexLevel` and the per-episode spring draws (None when nothing is drawn) of the ``flex``,
    ``flex_range``, ``period_range`` and ``damping_ratio_range`` task keywords (the module docstring), on the
    ladder `levels`. With ``flex_range`` the compiled spring is the default level's (the draws replace it
    before every episode).

    Raises:
      ValueError: for a bad value of any of them (`resolve`, `check_range`), ``flex_range`` together with
        ``flex`` or an explicit range, or a spring range on a rigid ``flex``, naming the valid choices.
    """
    if flex_range is not None and (flex is not None or period_range is not None or damping_ratio_range is not None):
        raise ValueError("flex_range draws the whole spring: give it without flex, period_range and "
                         "damping_ratio_range (or give those without flex_range).")
    level = resolve(DEFAULT_LEVEL if flex is None else flex, levels)
    draws = EpisodeDraws(
        fixed=level, levels=levels,
        level_range=None if flex_range is None else check_range(flex_range, "flex_range", 1, TOP_LEVEL),
        period_range=(None if period_range is None
                      else check_range(period_range, "period_range", 0, unit=" s", above_low=True)),
        damping_ratio_range=(None if damping_ratio_range is None
                             else check_range(damping_ratio_range, "damping_ratio_range", 0, above_low=True)),
    )
    if not draws.draws_spring:
        return level, None
    if level.rigid:
        raise ValueError("period_range and damping_ratio_range draw the pseudo-joint's spring, but flex is rigid "
                         f"(no pseudo-joint); give a flexible flex ({_valid()}, not 0).")
    return level, draws


def check_payloads(payload: object = None, payload_range: object = None) -> None:
    """Validates the ``payload`` and ``payload_range`` task keywords (either, not both).

    Raises:
      ValueError: for both given, a negative or non-finite mass, or a bad range, naming the valid values.
    """
    if payload is not None and payload_range is not None:
        raise ValueError("give payload (a fixed tip mass, kg) or payload_range (drawn per episode), not both.")
    if payload is not None:
        check_payload(payload)
    if payload_range is not None:
        check_range(payload_range, "payload_range", 0, unit=" kg")


def with_payload(level: FlexLevel, draws: EpisodeDraws | None, payload: object = None,
                 payload_range: object = None) -> EpisodeDraws | None:
    """`draws` (or none, on the compiled `level`) with a tip payload added: a fixed ``payload`` (kg) or one
    drawn from ``payload_range``; `draws` itself when neither is given.

    Raises:
      ValueError: as `check_payloads`.
    """
    check_payloads(payload, payload_range)
    if payload is None and payload_range is None:
        return draws
    return dataclasses.replace(draws or EpisodeDraws(fixed=level),
                               payload=None if payload is None else check_payload(payload),
                               payload_range=(None if payload_range is None
                                              else check_range(payload_range, "payload_range", 0, unit=" kg")))

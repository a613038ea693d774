"""All settings of a DDPG run: one frozen dataclass, two named presets.

`paper` reproduces the RL-Coach 0.11 `Mujoco_DDPG` preset, the settings the paper ran with (the paper's
Methods section: "Intel's RL-Coach implementation of DDPG was employed"); `modern` swaps in the TD3-era
exploration and target rate (Gaussian sigma 0.1, tau 0.005), which learns much faster (docs/agents.md, "Learning
results"). Any field can be overridden with `dataclasses.replace` or from the command line (`--field-name value`).

Every Config is checked when it is made (`__post_init__`: field types, ranges, choices), however it is made
(`Config(...)`, `make_config`, `Config.from_dict`, `dataclasses.replace`), so code holding a Config trusts it.

Each field is declared once, with everything known of it (`setting`): its default, its flag's help
(`agents.cli` makes the flags from it), its valid `Range` and its roles (`ROLES`: output-only, optional,
member of a multi-seed run, learner, from which `agents.ddpg.DDPGHyperparams` is generated).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field

from flexsuite.levels import DEFAULT_LEVEL
from flexsuite.versions import TASKS_VERSION, UNVERSIONED, VERSIONS

SUITES = ("dm_control", "flexsuite")
NOISES = ("ou", "gaussian")
RECORD_MODES = ("none", "eval")

# The roles a Config field can have (a field's `roles` metadata):
OUTPUT = "output"  # says only what is written beside a run, never how it learns: a run may resume with others
OPTIONAL = "optional"  # None means "not used" (a feature off, every run before the field existed): an
# experiment's version (analysis.experiments.sweep) leaves it out at None, so adding such a field keeps results
MEMBER = "member"  # the members of one multi-seed run may differ in it (agents.multiseed)
LEARNER = "learner"  # the maths of the DDPG update depend on it (agents.ddpg.DDPGHyperparams holds these)
ROLES = (OUTPUT, OPTIONAL, MEMBER, LEARNER)


@dataclass(frozen=True)
class Range:
    """A numeric field's valid values: [low, high] (None: unbounded), each end open where said; the value must
    also be finite (a NaN learning rate passes `nan > 0 is False` checks the wrong way round) and, for an int
    `low`, an integer."""

    low: int | float
    high: int | float | None = None
    low_open: bool = False
    high_open: bool = False


def setting(default, help: str, range: Range | None = None, roles: tuple[str, ...] = (), **kwargs):
    """A Config field and everything known of it: its default, its flag's help (the presets' values are added
    to it), its valid range and its roles (`ROLES`), in `dataclasses.field`'s metadata."""
    unknown = set(roles) - set(ROLES)
    if unknown:
        raise ValueError(f"unknown roles {sorted(unknown)}; valid: {', '.join(ROLES)}")
    return field(default=default, metadata={"help": help, "range": range, "roles": tuple(roles)}, **kwargs)


POSITIVE, NON_NEGATIVE = Range(0.0, low_open=True), Range(0.0)
AT_LEAST_1, AT_LEAST_0 = Range(1), Range(0)


@dataclass(frozen=True)
class Config:
    # ---- what to train on ------------------------------------------------------------------------------
    suite: str = setting("flexsuite", f"one of {', '.join(SUITES)}")
    domain: str = setting("flex_reacher", "the suite's domain (flex_reacher, flex_thrower, flex_ant; cartpole, ...)")
    task: str = setting("reach", "the domain's task (reach, stay, throw, walk; balance, ...)")
    flex: int | None = setting(DEFAULT_LEVEL, "flexibility level 0..8 (flexsuite; suite.load's default)",
                               roles=(MEMBER,))
    sensors: str | None = setting("angles", "angles, imu or both (flexsuite)")
    task_inputs: str | None = setting("tip", "tip (the paper's) or goal (hides the bend) (flexsuite arm tasks)")
    # Every episode, training and evaluation alike, draws a level uniform in [a, b] (`flexsuite.flexibility`);
    # it replaces `flex`, which is then None. None: train at `flex`.
    flex_range: tuple[float, float] | None = setting(
        None, "train on a level drawn uniform in [A, B] every episode, 1 <= A <= B <= 8, in place of --flex "
              "(flexsuite; evaluations during training draw too)", roles=(OPTIONAL,))
    # The arm's physics and the thrower's puck differ between versions (`flexsuite.versions`), so results of two
    # never compare. A config.json without it (written before versions existed) reads as version 1, the
    # physics those runs were trained on.
    tasks_version: int = setting(TASKS_VERSION, "the flexsuite tasks version trained on")
    seed: int = setting(0, "the run's seed (agent, noise, replay and environments draw from it)", AT_LEAST_0,
                        roles=(MEMBER,))
    steps: int = setting(100_000, "training environment steps (heat-up included)", AT_LEAST_1)

    # ---- DDPG (RL-Coach 0.11 Mujoco_DDPG) ----------------------------------------------------------------
    actor_hidden: tuple[int, ...] = setting((400, 300), "the actor's hidden layer sizes", roles=(LEARNER,))
    critic_hidden: tuple[int, ...] = setting((400, 300), "the critic's hidden layer sizes (the action joins at the "
                                             "second)", roles=(LEARNER,))
    actor_lr: float = setting(1e-4, "the actor's Adam step size", POSITIVE, roles=(LEARNER,))
    critic_lr: float = setting(1e-3, "the critic's Adam step size", POSITIVE, roles=(LEARNER,))
    batch_size: int = setting(64, "transitions per update", AT_LEAST_1)
    replay_size: int = setting(1_000_000, "replay capacity in transitions (at most --steps are kept)", AT_LEAST_1)
    tau: float = setting(0.001, "soft target update rate, applied after every update", Range(0.0, 1.0, True),
                         roles=(LEARNER,))
    discount: float = setting(0.99, "gamma, multiplied by the dm_env discount (0 at a terminal goal, 1 at a time "
                              "limit)", Range(0.0, 1.0), roles=(LEARNER,))
    heatup_steps: int = setting(1000, "first steps of uniform random actions, no updates, no noise advance",
                                AT_LEAST_0)
    noise: str = setting("ou", f"exploration noise: {' or '.join(NOISES)}")
    ou_theta: float = setting(0.15, "Ornstein-Uhlenbeck mean reversion rate", NON_NEGATIVE)
    ou_sigma: float = setting(0.2, "Ornstein-Uhlenbeck scale", NON_NEGATIVE)
    ou_dt: float = setting(0.01, "Ornstein-Uhlenbeck time step", POSITIVE)
    gaussian_sigma: float = setting(0.1, "Gaussian noise standard deviation (normalised actions)", NON_NEGATIVE)
    final_init: float = setting(3e-3, "output layers start uniform in +-final_init (Lillicrap et al.)", POSITIVE,
                                roles=(LEARNER,))
    batch_norm: bool = setting(False, "batch norm on the hidden layers (Coach had it; off by default here)",
                               roles=(LEARNER,))
    bn_momentum: float = setting(0.99, "running-statistics decay with --batch-norm", Range(0.0, 1.0),
                                 roles=(LEARNER,))
    actor_uses_updated_critic: bool = setting(
        False, "false: the actor's gradient uses the critic before this update's critic step (RL-Coach's order); "
               "true: the critic just updated (CleanRL, Spinning Up)", roles=(LEARNER,))

    # ---- how updates are scheduled ------------------------------------------------------------------------
    # One update per environment step on average: every `update_every` steps after heat-up, `update_every`
    # updates run in one jitted call (lax.scan). The count equals the paper's one update per step; the
    # acting policy lags by at most update_every - 1 updates. update_every=1 is exactly one update per step.
    update_every: int = setting(50, "every N steps after heat-up, N updates in one call (1: one per step)",
                                AT_LEAST_1)
    # The acting policy then lags by at most 2 * update_every - 1 updates. Uses the second core.
    overlap_updates: bool = setting(False, "run a chunk's updates while the next chunk's steps are taken (with "
                                    "the actor of the chunk before)")

    # ---- evaluation, checkpoints ----------------------------------------------------------------------------
    eval_every_episodes: int = setting(10, "evaluate every N training episodes", AT_LEAST_1)
    eval_episodes: int = setting(5, "noise-free episodes per evaluation, on a separately seeded environment (0: "
                                 "none)", AT_LEAST_0)
    final_eval_episodes: int = setting(100, "episodes the best policy is re-evaluated on at the end", AT_LEAST_1)
    checkpoint_every_steps: int = setting(10_000, "latest/ is written at the first episode end past each multiple "
                                          "(mid-episode in a multi-seed run)", AT_LEAST_1)

    # ---- recordings (rerun .rrd files; they never change learning) ------------------------------------------
    record: str = setting("none", "none, or eval: record evaluation episodes to <run>/recordings/",
                          roles=(OUTPUT,))
    record_every: int = setting(5, "record every Kth evaluation (the first one included)", AT_LEAST_1,
                                roles=(OUTPUT,))

    preset: str = setting("paper", "the preset the other fields were taken from", roles=(OUTPUT,), compare=False)

    def __post_init__(self):
        self._check()

    def _check(self) -> None:
        """ValueError naming the problem and the valid choices (every field's type first, then the values)."""
        for name, kind in field_kinds().items():
            value = getattr(self, name)
            if not kind.check(value):
                raise ValueError(f"config field {name!r} must be {kind.name}, got {value!r}")
        if self.suite not in SUITES:
            raise ValueError(f"unknown suite {self.suite!r}; valid: {', '.join(SUITES)}")
        if self.noise not in NOISES:
            raise ValueError(f"unknown noise {self.noise!r}; valid: {', '.join(NOISES)}")
        if self.record not in RECORD_MODES:
            raise ValueError(f"unknown record mode {self.record!r}; valid: {', '.join(RECORD_MODES)}")
        for f in dataclasses.fields(self):
            # None is valid only where the type says so (checked above): an optional field's "not used"
            if f.metadata.get("range") is not None and getattr(self, f.name) is not None:
                _check_range(f.name, getattr(self, f.name), f.metadata["range"])
        if self.replay_size < self.batch_size:
            raise ValueError(f"--replay-size must be >= --batch-size ({self.batch_size}), got {self.replay_size}")
        for name in ("actor_hidden", "critic_hidden"):
            sizes = getattr(self, name)
            if not sizes or not all(h > 0 for h in sizes):
                raise ValueError(f"{_flag(name)} must be a non-empty comma-separated list of positive layer "
                                 f"sizes (e.g. 400,300), got {','.join(map(str, sizes)) or 'nothing'}")
        if len(self.critic_hidden) < 2:
            raise ValueError("--critic-hidden needs at least 2 layers (the action joins at the second), got "
                             f"{','.join(map(str, self.critic_hidden))}")
        if self.tasks_version not in VERSIONS:
            raise ValueError(f"unknown --tasks-version {self.tasks_version}; valid: {', '.join(map(str, VERSIONS))}")
        if self.suite == "flexsuite":
            if self.flex_range is not None:
                self._check_flex_range()
            elif self.flex is None or self.sensors is None:
                raise ValueError("flexsuite tasks need --flex (0..8) or --flex-range (A B, 1 <= A <= B <= 8), and "
                                 "--sensors (angles, imu, both)")
        elif self.flex is not None or self.sensors is not None or self.flex_range is not None:
            raise ValueError(f"--flex, --flex-range and --sensors apply to flexsuite tasks only; {self.suite}'s "
                             f"{self.domain}/{self.task} has none (got flex={self.flex}, flex_range="
                             f"{self.flex_range}, sensors={self.sensors})")

    def _check_flex_range(self) -> None:
        """ValueError unless `flex_range` is a pair 1 <= a <= b <= 8 given without `flex` (flexsuite's rule:
        `flexsuite.flexibility.episode_draws`)."""
        from flexsuite.flexibility import TOP_LEVEL, check_range

        try:
            check_range(self.flex_range, "--flex-range", 1, TOP_LEVEL)
        except ValueError as e:
            raise ValueError(f"{e} Level 0 (rigid) has no pseudo-joint to draw a spring for.") from None
        if self.flex is not None:
            raise ValueError(f"--flex-range draws every episode's level, so it replaces --flex: give --flex none "
                             f"with it (got --flex {self.flex} and --flex-range "
                             f"{' '.join(map(_num, self.flex_range))})")
        if self.sensors is None:
            raise ValueError("flexsuite tasks need --sensors (angles, imu, both)")

    # ---- serialisation --------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict) -> Config:
        """The Config of `to_dict` output (a config.json); ValueError for an unknown field or a bad value. A
        field missing from `d` (a config written before the field existed) takes its default, except the tasks
        version, which reads as `flexsuite.versions.UNVERSIONED` (1: the tasks of the time)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown config fields {sorted(unknown)}; valid: {', '.join(sorted(names))}")
        d = dict(d)
        d.setdefault("tasks_version", UNVERSIONED)
        for k in _tuple_fields(cls):  # JSON has lists, not tuples
            if isinstance(d.get(k), list):
                d[k] = tuple(d[k])
        return cls(**d)

    def env_key(self) -> dict:
        """The fields that say which environment a run trains on (used to refuse a run dir of another task)."""
        keys = ("suite", "domain", "task") + (("flex", "sensors", "task_inputs") if self.suite == "flexsuite" else ())
        key = {k: getattr(self, k) for k in keys}
        if self.flex_range is not None:  # left out at None: the key of every fixed-level run stays as it was
            key["flex_range"] = list(self.flex_range)
        if self.suite == "flexsuite" and self.tasks_version != UNVERSIONED:  # version 1 keys stay as they were
            key["tasks_version"] = self.tasks_version
        return key

    def flex_label(self) -> str:
        """The training flexibility in a name: "4" for level 4, "1to8" for `flex_range` (1, 8), "2.5to6"."""
        if self.flex_range is None:
            return str(self.flex)
        return "to".join(map(_num, self.flex_range))


def _tuple_fields(cls: type) -> tuple[str, ...]:
    """The fields of dataclass `cls` that hold a tuple (``tuple[...]`` or ``tuple[...] | None``), read from their
    annotations: those a JSON list is read back into."""
    def is_tuple(tp) -> bool:
        if typing.get_origin(tp) in (typing.Union, types.UnionType):
            return any(is_tuple(a) for a in typing.get_args(tp) if a is not type(None))
        return tp is tuple or typing.get_origin(tp) is tuple

    hints = typing.get_type_hints(cls)
    return tuple(f.name for f in dataclasses.fields(cls) if is_tuple(hints[f.name]))


def _num(x: float) -> str:
    """A number as short as it reads: 1.0 -> "1", 2.5 -> "2.5"."""
    return f"{x:g}"


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _check_range(name: str, value, valid_range: Range) -> None:
    """ValueError naming the flag and its valid range unless `value` is a finite number in it."""
    low, high, low_open, high_open = (valid_range.low, valid_range.high, valid_range.low_open,
                                      valid_range.high_open)
    left = "(" if low_open else "["
    right = ")" if high_open or high is None else "]"
    valid = f"{left}{low}, {'inf' if high is None else high}{right}"
    kind = "an integer" if isinstance(low, int) else "a finite number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{_flag(name)} must be {kind} in {valid}, got {value!r}")
    if isinstance(low, int) and not isinstance(value, int):
        raise ValueError(f"{_flag(name)} must be {kind} in {valid}, got {value!r}")
    too_low = value <= low if low_open else value < low
    too_high = high is not None and (value >= high if high_open else value > high)
    if too_low or too_high:
        raise ValueError(f"{_flag(name)} must be {kind} in {valid}, got {value!r}")


def fields_with(role: str) -> tuple[str, ...]:
    """The Config fields that have `role` (one of `ROLES`), in declaration order."""
    if role not in ROLES:
        raise ValueError(f"unknown role {role!r}; valid: {', '.join(ROLES)}")
    return tuple(f.name for f in dataclasses.fields(Config) if role in f.metadata["roles"])


def field_help(name: str) -> str:
    """The help of Config field `name` (its flag's)."""
    return next(f.metadata["help"] for f in dataclasses.fields(Config) if f.name == name)


# Views of the fields' roles under the names the rest of the project reads.
OUTPUT_ONLY_FIELDS = fields_with(OUTPUT)
OPTIONAL_FIELDS = fields_with(OPTIONAL)
MEMBER_FIELDS = fields_with(MEMBER)


PRESETS: dict[str, dict] = {
    "paper": {},
    "modern": {"noise": "gaussian", "gaussian_sigma": 0.1, "tau": 0.005, "actor_uses_updated_critic": True},
}


def make_config(preset: str = "paper", **overrides) -> Config:
    """A preset's Config with fields overridden; ValueError for an unknown preset or field."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; valid: {', '.join(PRESETS)}")
    names = {f.name for f in dataclasses.fields(Config)}
    unknown = set(overrides) - names
    if unknown:
        raise ValueError(f"unknown config fields {sorted(unknown)}; valid: {', '.join(sorted(names))}")
    values = {**PRESETS[preset], **overrides, "preset": preset}
    if values.get("flex_range") is not None:  # the range replaces the level (Config._check_flex_range)
        values.setdefault("flex", None)
    if values.get("suite") == "dm_control":
        values.setdefault("flex", None)
        values.setdefault("sensors", None)
        values.setdefault("task_inputs", None)
    return Config(**values)


# ---- field types: the one table of how a field is checked (a value) and parsed (a command-line string) -------

@dataclass(frozen=True)
class FieldKind:
    """How values of one Config field type are checked and parsed from the command line."""

    name: str  # for errors: "an integer", "a comma-separated list of integers or none", ...
    check: Callable[[object], bool]
    parse: Callable[[str], object]  # ValueError for a string that is not one (each of `nargs` words)
    nargs: int | None = None  # a flag of several words (--flex-range 1 8): a tuple of `parse`'s values


def _parse_bool(text: str) -> bool:
    if text.lower() in ("1", "true", "yes", "on"):
        return True
    if text.lower() in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"expected true or false, got {text!r}")


def _parse_int_list(text: str) -> tuple[int, ...]:
    """'400,300' -> (400, 300); empty items are dropped (an empty list is refused when the Config is made)."""
    return tuple(int(x) for x in text.split(",") if x.strip())


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return _is_int(v) or isinstance(v, float)


PAIR = tuple[float, float]
_KINDS = {
    PAIR: FieldKind("a pair of numbers", lambda v: isinstance(v, tuple) and len(v) == 2 and all(map(_is_number, v)),
                    float, nargs=2),
    int: FieldKind("an integer", _is_int, int),
    float: FieldKind("a number", _is_number, float),  # an int will do
    bool: FieldKind("true or false", lambda v: isinstance(v, bool), _parse_bool),
    str: FieldKind("a string", lambda v: isinstance(v, str), str),
    tuple: FieldKind("a comma-separated list of integers", lambda v: isinstance(v, tuple) and all(map(_is_int, v)),
                     _parse_int_list),
}


def _kind(tp) -> FieldKind:
    """The FieldKind of a field annotation: one of _KINDS' types, `tuple[int, ...]`, or `X | None`."""
    args = typing.get_args(tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType) and type(None) in args:
        inner = _kind(next(a for a in args if a is not type(None)))
        return FieldKind(f"{inner.name} or none", lambda v: v is None or inner.check(v),
                         lambda s: None if s.lower() == "none" else inner.parse(s), inner.nargs)
    return _KINDS[tp] if tp in _KINDS else _KINDS[typing.get_origin(tp) or tp]


@functools.cache
def field_kinds() -> dict[str, FieldKind]:
    """Field name -> its FieldKind, for every Config field."""
    hints = typing.get_type_hints(Config)
    return {f.name: _kind(hints[f.name]) for f in dataclasses.fields(Config)}


def field_types() -> dict[str, type]:
    """Deprecated: `field_kinds()` (how each field is checked and parsed). Field name -> its annotation."""
    import warnings

    warnings.warn("agents.config.field_types() is deprecated; use field_kinds()", DeprecationWarning, stacklevel=2)
    hints = typing.get_type_hints(Config)
    return {f.name: hints[f.name] for f in dataclasses.fields(Config)}

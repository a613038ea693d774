"""What an information analysis measures, as one typed value: `MISpec`, and `plan`, its checks before any work.

    spec = MISpec(robots=("flex_reacher",), levels=(0, 4, 8), samples=20_000, sensors=("angles", "both"))
    rows = analysis.mi.analyse(spec)           # the table rows (analysis.mi.pipeline)

A spec checks each of its fields when made (`SpecError`, naming the field and its valid choices); `plan`
checks the fields against each other and against the task (its position keys, the rollouts files' headers,
the seeds the levels use, enough samples for the resampling, the folds and the estimators) and fills in the
robots and levels (the defaults, or the files'). ``flexsuite-mi`` (`analysis.mi_cli`) builds a spec from its
flags and reports the same errors under their flag names (`Naming`).

The defaults are ``flexsuite-mi``'s and were chosen from the validation table (docs/mutual_information.md,
"Validation"): ASH with 50 bins and nreps 3 and 1 (7 and 3 grids, the two readings of the paper's "3
shifts"), KSG with k = 3 on at most 50,000 samples, the MLP decoder bound with 5 folds and 3000 Adam steps.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence

from analysis.mi.decoder import DECODERS
from analysis.rollouts import DEFAULT_ENVS, default_envs
from flexsuite.levels import VALID_LEVELS
from flexsuite.seeding import MAX_SEED
from flexsuite.sensors import BOTH, SENSOR_SETS, groups_for

# The sensor sets the analysis measures: those whose groups a sensors-"both" rollout records (the angles and imu
# groups: `flexsuite.sensors.SENSOR_GROUPS`), since the rollouts are collected once with "both". The paper's
# three sets; "imu_orientation" (its orientation group is not recorded) is not among them.
MI_SENSOR_SETS: tuple[str, ...] = tuple(s for s in SENSOR_SETS if set(groups_for(s)) <= set(groups_for(BOTH)))
TARGETS = ("end_effector", "reward")
DEFAULT_LEVELS = (0, 4, 8)
COLLECTORS = ("batched", "dm_env")
ESTIMATORS = ("ash", "ksg", "decoder")  # the binned estimate, the k-NN estimate, the decoder lower bound
OBSERVATIONS = ("all", "sensors")  # the agent's whole observation (the paper), or the sensor set's keys only
# Upper bound of samples. Collecting the rollouts peaks at about 4.8 kB per sample for the ant (74 float64
# columns kept as per-step arrays, then stacked; tracemalloc, 2000 samples, sensors "both") and 2.3 kB for the
# reacher, so 10^6 samples need about 5 GB; the paper's analysis uses 2 x 10^5. (That was measured on the former
# per-step collector; the collector preallocates one float64 per column and sample and copies one array at a
# time to order them, which needs less.)
MAX_SAMPLES = 1_000_000
PEAK_BYTES_PER_SAMPLE = 4_800
DEFAULT_SAMPLES = 200_000
KSG_K = 3
KSG_SAMPLES = 50_000
REWARD_ESTIMATORS = ("ksg", "mixed_ksg")
REWARD_ESTIMATOR = "ksg"
DECODER_SAMPLES = 50_000
DECODER_FOLDS = 5
DECODER_STEPS = 3000


class SpecError(ValueError):
    """A setting of an information analysis that cannot run: `field` (a `MISpec` field) and `message`."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field, self.message = field, message


@dataclasses.dataclass(frozen=True)
class Naming:
    """How an error message names the settings: `name(field)`, `setting(field, value)`, `without(estimator)`.
    `FIELDS` names `MISpec`'s fields (the library); ``flexsuite-mi`` names its flags."""

    name: Callable[[str], str]
    setting: Callable[[str, object], str]
    without: Callable[[str], str]


FIELDS = Naming(name=lambda field: field, setting=lambda field, value: f"{field}={value!r}",
                without=lambda estimator: f"estimators without {estimator!r}")


def _tuple(value, field: str) -> tuple:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise SpecError(field, f"must be a sequence (a tuple or list), got {value!r}")
    return tuple(value)


def _choices(values: Sequence, valid: Sequence, field: str) -> None:
    if not values:
        raise SpecError(field, f"is empty; valid: {', '.join(map(str, valid))}")
    for value in values:
        if value not in valid:
            raise SpecError(field, f"{value!r} is not valid; valid: {', '.join(map(str, valid))}")
    if len(set(values)) != len(values):
        raise SpecError(field, f"{list(values)} names a choice twice")


def _integer(value, field: str, minimum: int, maximum: int | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum or \
            (maximum is not None and value > maximum):
        valid = f"an integer >= {minimum}" if maximum is None else f"an integer in [{minimum}, {maximum}]"
        raise SpecError(field, f"must be {valid}; got {value!r}")


@dataclasses.dataclass(frozen=True)
class MISpec:
    """One information analysis: per robot and flexibility level, random-policy rollouts (`samples` steps,
    whole 200-step episodes; or the `rollouts` files), and per sensor set and target (the end-effector
    position, the reward) the mutual information in bits between the observation and the target by each of
    `estimators`.

    Fields (``flexsuite-mi``'s flags of the same names):
      robots: suite domains; None: the first of `flexsuite.suite.TASKS_BY_DOMAIN` (or the files').
      task: the task the rollouts sample; None: each domain's ``MI_TASK``.
      levels: flexibility levels 0..8; None: `DEFAULT_LEVELS` (or the files').
      sensors: the sensor sets whose observations are measured (`MI_SENSOR_SETS`).
      samples: random-policy steps per (robot, level), at most `MAX_SAMPLES`.
      estimators: of `ESTIMATORS`: "ash" (infotheory's binned estimator, the paper's, at every `bins` x
        `nreps`, with `null` whole-episode shuffles and `boot` episode-block bootstraps), "ksg" (k-NN, KSG with
        `ksg_k` neighbours on at most `ksg_samples` steps, the reward's by `reward_ksg`, `ksg_null` shuffles,
        `ksg_boot` half-samples), "decoder" (the cross-validated lower bound: `decoder` "mlp" or "knn" on at
        most `decoder_samples` steps, `decoder_folds` folds of whole episodes, `decoder_steps` Adam steps,
        `decoder_boot` bootstraps).
      position: the diagnostic used as end-effector position, ``KEY`` or ``KEY[a:b]``; None: the task's
        end-effector (`analysis.rollouts.mi_position`: the ant's first foot).
      obs: "all" (the agent's whole observation, the paper's) or "sensors" (the sensor set's keys only).
      seed: level L's simulation i is seeded ``seed + L * envs + i`` (dm_env collector: ``seed + L``); the
        estimators' resampling is seeded `seed`.
      collector: "batched" (one `flexsuite.batched.BatchedEnv` of `envs` simulations, fewer where the samples
        need fewer episodes, `threads` MuJoCo threads; 0: all CPUs) or "dm_env" (one simulation: one
        environment's episodes).
      rollouts: rollouts files (`analysis.rollouts_io`, sensors "both") analysed instead of collecting; they
        give the robots, task and levels.
      progress: progress bars while collecting.
    """

    robots: tuple[str, ...] | None = None
    task: str | None = None
    levels: tuple[int, ...] | None = None
    sensors: tuple[str, ...] = MI_SENSOR_SETS
    samples: int = DEFAULT_SAMPLES
    estimators: tuple[str, ...] = ESTIMATORS
    position: str | None = None
    obs: str = "all"
    bins: tuple[int, ...] = (50,)
    nreps: tuple[int, ...] = (3, 1)
    null: int = 20
    boot: int = 20
    ksg_k: int = KSG_K
    ksg_samples: int = KSG_SAMPLES
    ksg_null: int = 3
    ksg_boot: int = 6
    reward_ksg: str = REWARD_ESTIMATOR
    decoder: str = DECODERS[0]
    decoder_samples: int = DECODER_SAMPLES
    decoder_folds: int = DECODER_FOLDS
    decoder_steps: int = DECODER_STEPS
    decoder_boot: int = 20
    seed: int = 0
    collector: str = COLLECTORS[0]
    envs: int = DEFAULT_ENVS
    threads: int = 1
    rollouts: tuple[str, ...] = ()
    progress: bool = False

    def __post_init__(self):
        from flexsuite import suite  # the robots are the suite's domains

        for field in ("robots", "levels", "sensors", "estimators", "bins", "nreps", "rollouts"):
            value = getattr(self, field)
            if value is not None:
                object.__setattr__(self, field, _tuple(value, field))
        if self.robots is not None:
            _choices(self.robots, tuple(suite.TASKS_BY_DOMAIN), "robots")
        if self.levels is not None:
            _choices(self.levels, VALID_LEVELS, "levels")
        _choices(self.sensors, MI_SENSOR_SETS, "sensors")
        _choices(self.estimators, ESTIMATORS, "estimators")
        for field, valid in (("obs", OBSERVATIONS), ("reward_ksg", REWARD_ESTIMATORS), ("decoder", DECODERS),
                             ("collector", COLLECTORS)):
            if getattr(self, field) not in valid:
                raise SpecError(field, f"{getattr(self, field)!r} is not valid; valid: {', '.join(valid)}")
        for field, minimum in (("samples", 1), ("null", 0), ("boot", 0), ("ksg_k", 1), ("ksg_samples", 1),
                               ("ksg_null", 0), ("ksg_boot", 0), ("decoder_samples", 1), ("decoder_folds", 2),
                               ("decoder_steps", 1), ("decoder_boot", 0), ("envs", 1), ("threads", 0)):
            _integer(getattr(self, field), field, minimum)
        for field, minimum in (("bins", 2), ("nreps", 0)):
            if not getattr(self, field):
                raise SpecError(field, f"is empty; give integers >= {minimum}")
            for value in getattr(self, field):
                _integer(value, field, minimum)
        _integer(self.seed, "seed", 0, MAX_SEED - VALID_LEVELS[-1])
        if self.task is not None and not isinstance(self.task, str):
            raise SpecError("task", f"must be a task name, got {self.task!r}")

    def n_envs(self) -> int:
        """Simulations per level: one with the dm_env collector; else `envs`, or fewer where `samples` needs
        fewer episodes."""
        if self.collector == "dm_env":
            return 1
        return default_envs(None, self.samples, most=self.envs)

    def level_seed(self, level: int) -> int:
        """The first seed of level `level`'s rollouts: ``seed + level * envs`` (simulation i adds i; with one
        simulation, dm_env, ``seed + level``)."""
        return self.seed + level * self.n_envs()

    def knn_estimator(self, target: str) -> str:
        """The k-nearest-neighbour estimator of `target`: KSG, or `reward_ksg` for the reward."""
        return self.reward_ksg if target == "reward" else "ksg"

    def ash_label(self, bins: int, nreps: int) -> str:
        """The row label of the binned estimate with `bins` bins and ``2 * nreps + 1`` grids: ``ash50x7``."""
        return f"ash{bins}x{2 * nreps + 1}"

    def knn_label(self, target: str) -> str:
        """The row label of the k-NN estimate of `target`: ``ksg3``, or ``mksg3`` for the mixed estimator."""
        return f"{'mksg' if self.knn_estimator(target) == 'mixed_ksg' else 'ksg'}{self.ksg_k}"

    def bound_label(self) -> str:
        """The row label of the decoder bound: ``bound_mlp`` or ``bound_knn``."""
        return f"bound_{self.decoder}"


@dataclasses.dataclass(frozen=True)
class Plan:
    """A checked `MISpec` (`plan`) with its robots and levels filled in; `headers`: the rollouts files'."""

    spec: MISpec
    robots: tuple[str, ...]
    levels: tuple[int, ...]
    headers: tuple[dict, ...] = ()


def _check_files(spec: MISpec, say: Naming) -> tuple[tuple[dict, ...], tuple[str, ...], tuple[int, ...]]:
    """The rollouts files' headers, each a rollouts file of a known robot, task and level with sensors "both",
    one file per (robot, level), every robot at the same levels; and their robots and levels."""
    from analysis import rollouts_io
    from flexsuite import suite

    given = [say.name(f) for f in ("robots", "levels", "task") if getattr(spec, f) is not None]
    if given:
        raise SpecError("rollouts", f"the files give the robots, tasks and levels; drop {' '.join(given)}")
    headers, seen, tasks = [], {}, {}
    for path in spec.rollouts:
        try:
            header = rollouts_io.read_header(path)
        except ValueError as error:
            raise SpecError("rollouts", str(error)) from None
        meta = header["meta"]
        robot, task, level = meta.get("domain"), meta.get("task"), meta.get("flex")
        if robot not in suite.TASKS_BY_DOMAIN or task not in suite.TASKS_BY_DOMAIN[robot] or level not in VALID_LEVELS:
            raise SpecError("rollouts", f"{path!r} holds {robot}/{task} level {level}; valid robots "
                            f"{', '.join(suite.TASKS_BY_DOMAIN)}, their tasks, levels {VALID_LEVELS[0]}.."
                            f"{VALID_LEVELS[-1]}")
        if meta.get("sensors") != "both":
            raise SpecError("rollouts", f"{path!r} was collected with sensors {meta.get('sensors')!r}; the "
                            "analysis needs sensors 'both' (every sensor set's keys), as collecting writes them")
        if (robot, level) in seen:
            raise SpecError("rollouts", f"{seen[robot, level]!r} and {path!r} both hold {robot} level {level}")
        if tasks.setdefault(robot, task) != task:
            raise SpecError("rollouts", f"{robot} files hold the tasks {tasks[robot]} and {task}; give one task")
        seen[robot, level] = path
        headers.append(header)
    levels = {robot: sorted(level for r, level in seen if r == robot) for robot in tasks}
    if len({tuple(v) for v in levels.values()}) > 1:
        raise SpecError("rollouts", "every robot needs the same levels; the files hold "
                        + "; ".join(f"{robot} levels {' '.join(map(str, v))}" for robot, v in levels.items()))
    return tuple(headers), tuple(tasks), tuple(next(iter(levels.values())))


def _check_position(spec: MISpec, robots: Sequence[str]) -> None:
    from analysis import rollouts
    from flexsuite import suite

    try:
        position_key, _ = rollouts.parse_position(spec.position)
    except ValueError as error:
        raise SpecError("position", str(error)) from None
    for robot in robots:
        env = suite.load(robot, spec.task or rollouts.default_task(robot))
        try:
            env.reset()
            # the task's diagnostics in metres and its end-effector (the ant's "feet_position", 12 columns)
            valid = tuple(dict.fromkeys((*rollouts.position_keys(env), rollouts.end_effector(env)[0])))
        finally:
            env.close()
        if position_key not in valid:
            raise SpecError("position", f"{spec.position!r} is not a position of {robot}; valid: {', '.join(valid)}")


def plan(spec: MISpec, analysing: bool = True, say: Naming = FIELDS) -> Plan:
    """`spec` checked before any work (`SpecError` naming the setting, in `say`'s words, and the valid
    choices), with its robots and levels: the given ones, the defaults, or the rollouts files'.
    `analysing=False` checks only what collecting needs (``flexsuite-mi --collect-only``)."""
    from flexsuite import suite
    from flexsuite.tasks.base import EPISODE_STEPS

    headers: tuple[dict, ...] = ()
    if spec.rollouts:
        headers, robots, levels = _check_files(spec, say)
    else:
        robots = spec.robots or (next(iter(suite.TASKS_BY_DOMAIN)),)
        levels = spec.levels or DEFAULT_LEVELS
    for robot in robots:
        tasks = suite.TASKS_BY_DOMAIN[robot]
        if spec.task is not None and spec.task not in tasks:
            raise SpecError("task", f"{spec.task!r} is not a task of {robot}; valid: {', '.join(tasks)}")
    if spec.position is not None:
        _check_position(spec, robots)
    knn = "ksg" in spec.estimators
    resampling = (("null", "boot") if "ash" in spec.estimators else ()) + (("ksg_null", "ksg_boot") if knn else ())
    resampled = [say.setting(name, getattr(spec, name)) for name in resampling if getattr(spec, name)]
    no_resampling = " ".join(say.setting(name, 0) for name in ("null", "boot", "ksg_null", "ksg_boot"))
    if headers:
        samples, source = min(h["samples"] for h in headers), "rollouts"
        few = [h for h in headers if h["meta"]["episodes"] < 2]
        if resampled and few and analysing:
            raise SpecError("rollouts", f"a file holds {few[0]['meta']['episodes']} episode, but "
                            f"{' '.join(resampled)} need at least 2 episodes: give {no_resampling}")
    else:
        samples, source = spec.samples, "samples"
        if spec.samples > MAX_SAMPLES:
            raise SpecError("samples", f"{spec.samples} samples would need about "
                            f"{spec.samples * PEAK_BYTES_PER_SAMPLE / 1e9:.3g} GB of memory "
                            f"({PEAK_BYTES_PER_SAMPLE} bytes per sample); the limit is {MAX_SAMPLES}")
        if resampled and spec.samples <= EPISODE_STEPS and analysing:
            raise SpecError("samples", f"{spec.samples} samples may be a single episode ({EPISODE_STEPS} "
                            f"steps), but {' '.join(resampled)} need at least 2 episodes: give "
                            f"{say.setting('samples', EPISODE_STEPS + 1)} or more, or {no_resampling}")
        top = spec.level_seed(max(levels)) + spec.n_envs() - 1
        if top > MAX_SEED:
            raise SpecError("seed", f"level {max(levels)}'s last simulation would use seed {top} (seed + L * "
                            f"envs + i with {say.setting('envs', spec.n_envs())}), beyond {MAX_SEED}; give "
                            f"{say.setting('seed', spec.seed - (top - MAX_SEED))} or less, or fewer "
                            f"{say.name('envs')}")
    if analysing:
        _check_sizes(spec, samples, source, headers, say)
    return Plan(spec, tuple(robots), tuple(levels), headers)


def _check_sizes(spec: MISpec, samples: int, source: str, headers: tuple[dict, ...], say: Naming) -> None:
    """Enough samples for every estimator: a sample per bin, more than k + 1 for KSG, an episode per fold."""
    from flexsuite.tasks.base import EPISODE_STEPS

    if "ash" in spec.estimators and samples < max(spec.bins):
        raise SpecError(source, f"{samples} samples are fewer than {say.setting('bins', max(spec.bins))} (ASH "
                        "needs one sample per bin)")
    if "ksg" in spec.estimators and min(samples, spec.ksg_samples) <= spec.ksg_k + 1:
        raise SpecError("ksg_samples", f"KSG with {say.setting('ksg_k', spec.ksg_k)} needs more than "
                        f"{spec.ksg_k + 1} samples; got {say.setting(source, samples)}, "
                        f"{say.setting('ksg_samples', spec.ksg_samples)}")
    episodes = min(h["meta"]["episodes"] for h in headers) if headers else -(-samples // EPISODE_STEPS)
    if "decoder" in spec.estimators and episodes < spec.decoder_folds:
        raise SpecError("decoder_folds", f"{spec.decoder_folds} folds of whole episodes need at least as many "
                        f"episodes; {say.name(source)} gives {episodes}: give fewer folds, more samples or "
                        f"{say.without('decoder')}")


def rollouts_path(out: str | os.PathLike, robot: str, level: int) -> str:
    """Where collected rollouts of (robot, level) are written: ``<out>/rollouts_<robot>_flex<L>.npz``."""
    return os.path.join(out, f"rollouts_{robot}_flex{level}.npz")

"""flexsuite's task registry, shaped like `dm_control.suite`.

    from flexsuite import suite
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, sensors="angles", random=0))

`task_kwargs`: ``flex`` (flexibility level 0..8, default `flexsuite.levels.DEFAULT_LEVEL` = 4; 0 is rigid; also a
float level between two levels or an explicit spring, ``dict(period=s, damping_ratio=zeta)`` or
``dict(timeconst=s, dampratio=zeta)``: `flexsuite.flexibility`), ``flex_range``, ``period_range``,
``damping_ratio_range`` (the spring drawn per episode, every built-in task), ``payload`` or ``payload_range``
(a tip mass, kg, fixed or drawn per episode; arm tasks),
``version`` (the tasks version, `flexsuite.versions`: default ``TASKS_VERSION`` = 2, or 1, the first design;
the arm's motor, rotor, spring ladder and stop and the thrower's puck differ; the ant is the same),
``sensors`` (``"angles"`` default, ``"imu"``, ``"both"``, ``"imu_orientation"``), ``random`` (an integer seed
in [0, 2**32 - 1], a `np.random.RandomState`, used and advanced in place, or None), ``task_inputs`` (arm tasks
only: ``"tip"`` default, ``"goal"``; see `flexsuite.sensors.TASK_INPUTS`); for `flex_ant/walk` also
``terminate_when_unhealthy`` (True default, or False). `environment_kwargs` are passed to the composer
Environment (see `flexsuite.environment.ALLOWED_ENVIRONMENT_KWARGS`).

A domain is a module (or any object) with a ``SUITE = containers.TaggedTasks()`` of task factories ``(level,
sensors, random=None, environment_kwargs=None, **task_specific) -> Environment`` (given ``version`` where they take
it) and, optionally, ``MI_TASK`` (the task `mi_task` names) and ``ladder(version)`` (its levels 0..8 per tasks
version; default `flexsuite.levels.LEVELS`). The three built-in ones live in `flexsuite.tasks`; a new one is added
with one call, `register(domain_name, domain, references=..., budgets=...)` (or, undone on exit, ``with
registered(domain_name, domain, ...):``), after which `load`, `ALL_TASKS`, `BENCHMARKING`, `TASKS_BY_DOMAIN` and
`TASK_KWARGS` include it (read them as ``suite.ALL_TASKS``: `register` rebinds them), `flexsuite.batched`
steps it (its tasks' `flexsuite.tasks.declaration`), `flexsuite.measure.baselines` scores its references and the
experiments run it at the scales of its budgets.
"""

from __future__ import annotations

import contextlib
import inspect
from collections.abc import Iterator, Mapping

from dm_control import composer

from flexsuite import stability
from flexsuite.flexibility import check_payloads, episode_draws
from flexsuite.levels import LEVELS, FlexLevel
from flexsuite.seeding import check_random
from flexsuite.sensors import DEFAULT_SENSORS, check_task_inputs, groups_for
from flexsuite.tasks import ant, reacher, thrower
from flexsuite.versions import TASKS_VERSION, check_version

BUILTIN_DOMAINS = {
    "flex_reacher": reacher,
    "flex_thrower": thrower,
    "flex_ant": ant,
}
_DOMAINS = dict(BUILTIN_DOMAINS)
_EXTRAS: dict[str, dict[str, dict[str, object]]] = {}  # a registered domain's references and budgets, per task
COMMON_TASK_KWARGS = ("flex", "sensors", "random", "version")
# The spring drawn per episode: `load` makes them one `flexsuite.flexibility.EpisodeDraws`, given to the
# factories that take a ``draws`` argument.
SPRING_DRAW_KWARGS = ("flex_range", "period_range", "damping_ratio_range")
# A factory's parameters that are no task_kwargs: the suite's own arguments (``level`` and ``sensors`` are made
# from ``flex`` and ``sensors``).
FACTORY_ARGUMENTS = ("level", "sensors", "random", "environment_kwargs")
# The order task_kwargs are listed in (the built-in ones; a registered task's own follow in its signature's
# order).
_KWARGS_ORDER = (*COMMON_TASK_KWARGS, *SPRING_DRAW_KWARGS, "task_inputs", "terminate_when_unhealthy", "payload",
                 "payload_range")
# Every task_kwarg some registered task takes (`register` rebinds it): the common ones, and each factory's
# task-specific ones, read from its signature (`factory_kwargs`: arm tasks task_inputs, payload, payload_range;
# flex_ant/walk terminate_when_unhealthy; every built-in task the spring draws through ``draws``).
TASK_KWARGS: tuple[str, ...] = _KWARGS_ORDER


def _tasks_with_tag(tag: str | None) -> tuple[tuple[str, str], ...]:
    return tuple(
        (domain_name, task_name)
        for domain_name, module in _DOMAINS.items()
        for task_name in (module.SUITE.tagged(tag) if tag else module.SUITE)
    )


ALL_TASKS: tuple[tuple[str, str], ...] = ()
BENCHMARKING: tuple[tuple[str, str], ...] = ()
TASKS_BY_DOMAIN: dict[str, tuple[str, ...]] = {}


def _refresh() -> None:
    global ALL_TASKS, BENCHMARKING, TASKS_BY_DOMAIN, TASK_KWARGS
    ALL_TASKS = _tasks_with_tag(None)
    BENCHMARKING = _tasks_with_tag("benchmarking")
    TASKS_BY_DOMAIN = {domain_name: tuple(module.SUITE) for domain_name, module in _DOMAINS.items()}
    TASK_KWARGS = _in_order([*COMMON_TASK_KWARGS, *(name for d, t in ALL_TASKS
                                                    for name in factory_kwargs(_DOMAINS[d].SUITE[t]))])


def factory_kwargs(factory) -> tuple[str, ...]:
    """The task-specific task_kwargs a factory takes, read from its signature: each keyword parameter beyond
    `FACTORY_ARGUMENTS` by its own name, ``draws`` as the `SPRING_DRAW_KWARGS`, ``version`` (common to all)."""
    taken: list[str] = []
    for name, parameter in inspect.signature(factory).parameters.items():
        if name in FACTORY_ARGUMENTS or parameter.kind in (parameter.VAR_POSITIONAL, parameter.VAR_KEYWORD):
            continue
        taken.extend(SPRING_DRAW_KWARGS if name == "draws" else (name,))
    return tuple(taken)


def _in_order(names) -> tuple[str, ...]:
    """`names` without repeats, the built-in ones in `_KWARGS_ORDER`, then the others as they come."""
    names = list(dict.fromkeys(names))
    return (*(n for n in _KWARGS_ORDER if n in names), *(n for n in names if n not in _KWARGS_ORDER))


_refresh()


def register(domain_name: str, domain, *, references: Mapping[str, object] | None = None,
             budgets: Mapping[str, Mapping[str, object]] | None = None) -> None:
    """Adds a domain (an object with a non-empty ``SUITE`` `TaggedTasks` of task factories, see the module
    docstring) under `domain_name`, with everything else its tasks need; `unregister` removes it.

    Args:
      domain_name: the name `load` takes.
      domain: the domain module (or any object): ``SUITE``, optionally ``MI_TASK`` and ``ladder``. The task_kwargs
        its tasks accept are read from their factories' signatures (`factory_kwargs`).
      references: task name -> its reference policies (a `flexsuite.measure.baselines.TaskBaselines`): what
        `flexsuite.measure.baselines.reference_scores` and ``flexsuite-baselines`` score for it.
      budgets: task name -> {scale name: how the task runs in the experiments at that scale (an
        `analysis.experiments.definitions.TaskScale`: its levels and training budget)}; the experiments run a
        registered task at the scales named here.

    Raises:
      ValueError: if `domain_name` is taken (naming the registered domains), `domain` has no tasks, or
        `references` or `budgets` name a task the domain does not have (naming its tasks).
    """
    if domain_name in _DOMAINS:
        raise ValueError(f"domain {domain_name!r} is already registered; registered domains are {list(_DOMAINS)}.")
    tasks = getattr(domain, "SUITE", None)
    if tasks is None or not len(tuple(tasks)):
        raise ValueError(f"domain {domain_name!r} needs a non-empty SUITE (dm_control.utils.containers.TaggedTasks "
                         "of task factories)")
    extras = {"references": dict(references or {}), "budgets": {t: dict(b) for t, b in (budgets or {}).items()}}
    for kind, given in extras.items():
        for task_name in sorted(set(given) - set(tasks)):
            raise ValueError(f"{kind} for {domain_name}/{task_name}: the domain has no task {task_name!r}; its tasks "
                             f"are {list(tasks)}.")
    _DOMAINS[domain_name] = domain
    _EXTRAS[domain_name] = extras
    _refresh()


def added_domains() -> dict[str, tuple[object, dict[str, dict[str, object]]]]:
    """name -> (domain, {"references": ..., "budgets": ...}) of each domain `register` added (the built-in ones
    left out): what `register(name, domain, **extras)` needs to add it again in another process (a sweep's Ray
    workers import flexsuite afresh: `analysis.experiments.runner` sends them these)."""
    return {name: (_DOMAINS[name], {k: dict(v) for k, v in _EXTRAS[name].items()}) for name in _DOMAINS
            if name not in BUILTIN_DOMAINS}


def registered_references() -> dict[tuple[str, str], object]:
    """(domain, task) -> the reference policies `register` was given (registered domains only; the built-in
    tasks' are `flexsuite.measure.baselines.BASELINES`)."""
    return {(d, t): refs for d, extras in _EXTRAS.items() for t, refs in extras["references"].items()}


def registered_budgets() -> dict[tuple[str, str], dict[str, object]]:
    """(domain, task) -> {scale name: its experiment entry} as `register` was given them (registered domains
    only; the built-in tasks' are `analysis.experiments.definitions.SCALES`)."""
    return {(d, t): dict(scales) for d, extras in _EXTRAS.items() for t, scales in extras["budgets"].items()}


def unregister(domain_name: str) -> None:
    """Removes a domain added with `register`.

    Raises:
      ValueError: for a built-in or unknown domain, naming the domains that can be removed.
    """
    removable = [name for name in _DOMAINS if name not in BUILTIN_DOMAINS]
    if domain_name not in removable:
        raise ValueError(f"cannot unregister {domain_name!r}: registered (removable) domains are {removable}.")
    del _DOMAINS[domain_name]
    _EXTRAS.pop(domain_name, None)
    _refresh()


@contextlib.contextmanager
def registered(domain_name: str, domain, **extras) -> Iterator[None]:
    """`register` (with its keyword arguments) for the duration of a ``with`` block (tests, experiments):
    unregistered on exit."""
    register(domain_name, domain, **extras)
    try:
        yield
    finally:
        unregister(domain_name)


def ladder(domain_name: str, version: object = TASKS_VERSION) -> tuple[FlexLevel, ...]:
    """The flexibility levels 0..8 a domain's ``flex`` means in a tasks version (its ``ladder``, else
    `flexsuite.levels.LEVELS`); ValueError for an unknown domain or version, naming the valid ones."""
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains are {list(_DOMAINS)}.")
    version = check_version(version)
    own = getattr(_DOMAINS[domain_name], "ladder", None)
    return LEVELS if own is None else own(version)


def mi_task(domain_name: str) -> str:
    """The task the information analysis samples for a domain: its ``MI_TASK``, else its first task.

    Raises:
      ValueError: for an unknown domain, naming the valid ones.
    """
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains are {list(_DOMAINS)}.")
    return getattr(_DOMAINS[domain_name], "MI_TASK", TASKS_BY_DOMAIN[domain_name][0])


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: Mapping[str, object] | None = None,
    environment_kwargs: Mapping[str, object] | None = None,
) -> composer.Environment:
    """Returns a `dm_env.Environment` for a flexsuite task.

    Raises:
      ValueError: for an unknown domain, task, task_kwargs key (or one that does not apply to the task),
        flexibility level, sensor set, task inputs or ``random`` (`flexsuite.seeding.check_random`), and for
        a spring the physics timestep cannot integrate or a payload beyond the arm's bound
        (`flexsuite.stability`); the message names the valid choices.
    """
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains are {list(_DOMAINS)}.")
    tasks = TASKS_BY_DOMAIN[domain_name]
    if task_name not in tasks:
        raise ValueError(f"unknown task {task_name!r} for domain {domain_name!r}; valid tasks are {list(tasks)}.")
    kwargs = dict(task_kwargs or {})
    unknown = sorted(set(kwargs) - set(TASK_KWARGS))
    if unknown:
        raise ValueError(f"unknown task_kwargs {unknown}; valid task_kwargs are {list(TASK_KWARGS)}.")
    version = check_version(kwargs.get("version", TASKS_VERSION))
    level, draws = episode_draws(kwargs.get("flex"), **{k: kwargs[k] for k in SPRING_DRAW_KWARGS if k in kwargs},
                                 levels=ladder(domain_name, version))
    sensors = kwargs.get("sensors", DEFAULT_SENSORS)
    groups_for(sensors)  # validates
    random = check_random(kwargs.get("random"))
    factory = _DOMAINS[domain_name].SUITE[task_name]
    specific = {name: value for name, value in kwargs.items() if name not in COMMON_TASK_KWARGS}
    accepted = valid_task_kwargs(domain_name, task_name)
    for name in sorted(set(specific) - set(accepted)):
        raise ValueError(f"task_kwargs {name!r} does not apply to {domain_name}/{task_name} (its valid task_kwargs "
                         f"are {accepted}); it applies to {_tasks_taking(name)}.")
    if "task_inputs" in specific:
        specific["task_inputs"] = check_task_inputs(specific["task_inputs"])
    check_payloads(specific.get("payload"), specific.get("payload_range"))
    specific = {name: value for name, value in specific.items() if name not in SPRING_DRAW_KWARGS}
    if draws is not None:
        specific["draws"] = draws
    if "version" in inspect.signature(factory).parameters:
        specific["version"] = version
    elif version != TASKS_VERSION:
        raise ValueError(f"{domain_name}/{task_name} has one version only (its factory takes no version); "
                         f"leave version out or give {TASKS_VERSION}.")
    env = factory(level, sensors, random=random, environment_kwargs=environment_kwargs, **specific)
    payloads = specific.get("payload"), specific.get("payload_range")
    if level.level is None or draws is not None or payloads != (None, None):  # the user's own spring or payload
        try:
            stability.check_load(env, level, draws, *payloads)
        except ValueError:
            env.close()
            raise
    return env


def valid_task_kwargs(domain_name: str, task_name: str) -> list[str]:
    """The `task_kwargs` keys `load` accepts for a registered task: `COMMON_TASK_KWARGS` and the task-specific
    ones its factory takes (`factory_kwargs`), in `TASK_KWARGS` order."""
    return list(_in_order([*COMMON_TASK_KWARGS, *factory_kwargs(_DOMAINS[domain_name].SUITE[task_name])]))


def _takes(factory, kwarg: str) -> bool:
    """Whether a task factory takes a task-specific kwarg (the spring draws: a ``draws`` argument)."""
    return kwarg in factory_kwargs(factory)


def _tasks_taking(kwarg: str) -> list[str]:
    """The "domain/task" names whose factories take a task-specific kwarg."""
    return [f"{d}/{t}" for d, t in ALL_TASKS if _takes(_DOMAINS[d].SUITE[t], kwarg)]


def describe(domain_name: str, task_name: str) -> str:
    """The docstring of a task factory: what the task asks of the robot."""
    load_check = TASKS_BY_DOMAIN.get(domain_name, ())
    if task_name not in load_check:
        raise ValueError(f"unknown task {domain_name}/{task_name}; valid tasks are {list(ALL_TASKS)}.")
    return inspect.getdoc(_DOMAINS[domain_name].SUITE[task_name]) or ""

"""flexsuite's task registry, shaped like `dm_control.suite`.

    from flexsuite import suite
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, sensors="angles", random=0))

`task_kwargs`: ``flex`` (flexibility level 0..8, default `flexsuite.levels.DEFAULT_LEVEL` = 4; 0 is rigid),
``sensors`` (``"angles"`` default, ``"imu"``, ``"both"``), ``random`` (an integer seed, a
`np.random.RandomState`, or None), ``task_inputs`` (arm tasks only: ``"tip"`` default, ``"goal"``; see
`flexsuite.sensors.TASK_INPUTS`). `environment_kwargs` are passed to the composer Environment (see
`flexsuite.environment.ALLOWED_ENVIRONMENT_KWARGS`).
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping

from dm_control import composer

from flexsuite.levels import DEFAULT_LEVEL, get_level
from flexsuite.sensors import DEFAULT_SENSORS, check_task_inputs, groups_for
from flexsuite.tasks import ant, reacher, thrower

_DOMAINS = {
    "flex_reacher": reacher,
    "flex_thrower": thrower,
    "flex_ant": ant,
}
TASK_KWARGS = ("flex", "sensors", "random", "task_inputs")


def _tasks_with_tag(tag: str | None) -> tuple[tuple[str, str], ...]:
    return tuple(
        (domain_name, task_name)
        for domain_name, module in _DOMAINS.items()
        for task_name in (module.SUITE.tagged(tag) if tag else module.SUITE)
    )


ALL_TASKS: tuple[tuple[str, str], ...] = _tasks_with_tag(None)
BENCHMARKING: tuple[tuple[str, str], ...] = _tasks_with_tag("benchmarking")
TASKS_BY_DOMAIN: dict[str, tuple[str, ...]] = {
    domain_name: tuple(module.SUITE) for domain_name, module in _DOMAINS.items()
}


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: Mapping[str, object] | None = None,
    environment_kwargs: Mapping[str, object] | None = None,
) -> composer.Environment:
    """Returns a `dm_env.Environment` for a flexsuite task.

    Raises:
      ValueError: for an unknown domain, task, task_kwargs key, flexibility level, sensor set or task inputs
        (or task inputs for a task without the choice); the message names the valid choices.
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
    level = get_level(kwargs.get("flex", DEFAULT_LEVEL))
    sensors = kwargs.get("sensors", DEFAULT_SENSORS)
    groups_for(sensors)  # validates
    factory = _DOMAINS[domain_name].SUITE[task_name]
    extra = {}
    if "task_inputs" in kwargs:
        if "task_inputs" not in inspect.signature(factory).parameters:
            with_inputs = [f"{d}/{t}" for d, t in ALL_TASKS
                           if "task_inputs" in inspect.signature(_DOMAINS[d].SUITE[t]).parameters]
            raise ValueError(f"task_inputs does not apply to {domain_name}/{task_name}; it applies to {with_inputs}.")
        extra["task_inputs"] = check_task_inputs(kwargs["task_inputs"])
    return factory(level, sensors, random=kwargs.get("random"), environment_kwargs=environment_kwargs, **extra)


def describe(domain_name: str, task_name: str) -> str:
    """The docstring of a task factory: what the task asks of the robot."""
    load_check = TASKS_BY_DOMAIN.get(domain_name, ())
    if task_name not in load_check:
        raise ValueError(f"unknown task {domain_name}/{task_name}; valid tasks are {list(ALL_TASKS)}.")
    return inspect.getdoc(_DOMAINS[domain_name].SUITE[task_name]) or ""

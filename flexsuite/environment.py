"""How every flexsuite task becomes a `dm_env.Environment` (a composer Environment with fixed settings)."""

from __future__ import annotations

from collections.abc import Mapping

import dm_env
import numpy as np
from absl import logging
from dm_control import composer, mjcf
from dm_control.composer.observation import updater as observation_updater
from dm_control.rl import control

from flexsuite._gl import rendering_status
from flexsuite.seeding import check_random

# Settings we fix: all sensors describe the same instant (legacy_step=False), observation shapes without the
# singleton buffer axis, the MJCF compiled once (it does not change between episodes), and episodes ended by
# the task's own step count (no float time limit).
FIXED_ENVIRONMENT_KWARGS = {
    "legacy_step": False,
    "strip_singleton_obs_buffer_dim": True,
    "recompile_mjcf_every_episode": False,
    "time_limit": float("inf"),
}
ALLOWED_ENVIRONMENT_KWARGS = ("raise_exception_on_physics_error", "max_reset_attempts", "fixed_initial_state",
                              "strip_singleton_obs_buffer_dim", "stock_composer_stepping")


class FlexPhysics(mjcf.Physics):
    """dm_control's `mjcf.Physics` whose first rendering (``render``, a ``Camera``: anything that needs an OpenGL
    context) checks `flexsuite._gl.rendering_status` first: where this process cannot render, it raises
    RuntimeError saying why (rendering switched off, or glfw without a display) and how to switch it on,
    instead of dm_control's "No OpenGL rendering backend is available." or a GLFW crash."""

    def _make_rendering_contexts(self):
        rendering_status().require()
        super()._make_rendering_contexts()


UNPICKLABLE = ("{what} cannot be pickled or copied: it holds live MuJoCo state and dm_control's weak references. "
               "Pickle (or send to another process) how to make one instead: {factory}.")


class FlexEnvironment(composer.Environment):
    """A composer Environment that runs a control step's physics substeps in one ``mj_step(nstep)`` call, with
    `FlexPhysics`; ``copy.deepcopy`` and pickling raise TypeError naming what to pickle instead.

    composer steps the physics one substep at a time from Python, updating the observation buffers and
    calling substep hooks in between; that costs more than the physics of our small models. When no task or
    entity has a substep hook and every enabled observable has composer's default schedule (update interval 1,
    no delay, buffer size 1), nothing looks at the state between substeps and one ``mj_step(nstep)`` is
    bit-identical (tests/test_environment.py checks it against composer's own Environment). Otherwise this
    falls back to composer's loop.
    """

    def _recompile_physics(self) -> None:  # composer's, with FlexPhysics
        physics = getattr(self, "_physics", None)
        if physics:
            physics.free()
        self._physics = FlexPhysics.from_mjcf_model(self._task.root_entity.mjcf_model)
        self._physics.legacy_step = self._legacy_step

    def __reduce_ex__(self, protocol):
        raise TypeError(UNPICKLABLE.format(
            what=f"a flexsuite environment ({type(self._task).__name__} task)",
            factory="functools.partial(flexsuite.suite.load, domain_name, task_name, task_kwargs=...) or the "
                    "Gymnasium id and keywords"))

    def _substeps_can_be_fused(self) -> bool:
        for hook_name in ("before_substep", "after_substep"):
            hook = getattr(self._hooks, "_" + hook_name)
            if hook.entity_hooks or hook.extra_hooks:
                return False
            if getattr(type(self._task), hook_name) is not getattr(composer.Task, hook_name):
                return False
        return all(
            enabled.update_interval == observation_updater.DEFAULT_UPDATE_INTERVAL
            and enabled.delay == observation_updater.DEFAULT_DELAY
            and enabled.buffer_size == 1
            for enabled in self._observation_updater._enabled_list
        )

    def reset(self) -> dm_env.TimeStep:
        timestep = super().reset()
        self._fuse_substeps = self._substeps_can_be_fused()  # observables are fixed within an episode
        return timestep

    def reset_with_random_state(self, random_state: np.random.RandomState) -> dm_env.TimeStep:
        """`reset`, drawing the episode's start from `random_state` (used and advanced in place), which stays
        this environment's random state. An environment made with ``random=seed`` draws its episodes from
        ``np.random.RandomState(seed)``, so one environment can serve several seeds' episode streams, each as
        its own environment would draw it (`flexsuite.batched` resets its simulations so)."""
        self._random_state = random_state
        return self.reset()

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next_step or not self._fuse_substeps:
            return super().step(action)
        self._hooks.before_step(self._physics_proxy, action, self._random_state)
        updater = self._observation_updater
        updater.prepare_for_next_control_step()
        try:
            self._physics.step(self._n_sub_steps)
            physics_is_divergent = False
        except control.PhysicsError as error:
            if not self._raise_exception_on_physics_error:
                logging.warning(error)
                physics_is_divergent = True
            else:
                raise
        updater._step_counter += self._n_sub_steps - 1  # the substeps composer would have counted one by one
        self._hooks.after_step(self._physics_proxy, self._random_state)
        updater.update()
        if physics_is_divergent:
            reward, discount, terminating = 0.0, 0.0, True
        else:
            reward = self._task.get_reward(self._physics_proxy)
            discount, ends = self._task.episode_end(self._physics_proxy)  # one `terminal` call for both
            terminating = ends or self._physics.time() >= self._time_limit
        observation = updater.get_observation()
        if not terminating:
            return dm_env.TimeStep(dm_env.StepType.MID, reward, discount, observation)
        self._reset_next_step = True
        return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, observation)


def make_environment(
    task: composer.Task,
    random: int | np.random.RandomState | None,
    environment_kwargs: Mapping[str, object] | None = None,
) -> composer.Environment:
    """Wraps a flexsuite task in a composer Environment.

    Args:
      task: a `flexsuite.tasks.base.FlexTask`.
      random: an integer seed, a `np.random.RandomState`, or None (fresh entropy).
      environment_kwargs: optional overrides among `ALLOWED_ENVIRONMENT_KWARGS`; composer's own arguments,
        and ``stock_composer_stepping=True`` to step substeps one by one with composer's own loop.

    Raises:
      ValueError: for an environment_kwargs key outside `ALLOWED_ENVIRONMENT_KWARGS`, or a ``random`` that
        `check_random` refuses.
    """
    random = check_random(random)
    kwargs = dict(FIXED_ENVIRONMENT_KWARGS)
    for key, value in dict(environment_kwargs or {}).items():
        if key not in ALLOWED_ENVIRONMENT_KWARGS:
            raise ValueError(
                f"unknown environment_kwargs key {key!r}; valid keys are {list(ALLOWED_ENVIRONMENT_KWARGS)}."
            )
        kwargs[key] = value
    environment_class = composer.Environment if kwargs.pop("stock_composer_stepping", False) else FlexEnvironment
    task.raise_exception_on_physics_error = bool(kwargs.get("raise_exception_on_physics_error", True))
    environment = environment_class(task, random_state=random, **kwargs)
    task.random = environment.random_state  # until the first episode hands the task its random state
    return environment

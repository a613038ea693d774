"""Gymnasium (>= 1.0) environments for every flexsuite task; importing this module registers them.

    import gymnasium
    import flexsuite.gym  # registers flexsuite/FlexReacherReach-v0, ... (one id per `flexsuite.suite.ALL_TASKS`)

    env = gymnasium.make("flexsuite/FlexReacherStay-v0", flex=4, sensors="angles")
    observation, info = env.reset(seed=0)     # the first episode of suite.load(..., random=0)
    observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
    envs = gymnasium.make_vec("flexsuite/FlexReacherStay-v0", num_envs=8, vectorization_mode="vector_entry_point")

Ids: ``flexsuite/<Domain><Task>-v0``, the domain and task names of `flexsuite.suite.ALL_TASKS` in CamelCase
(`env_id`); `register_envs` registers any task added to the suite later. Keyword arguments of ``make`` are the
task's `flexsuite.suite.load` ``task_kwargs`` (``flex``, ``sensors``, ``task_inputs`` for the arm tasks,
``terminate_when_unhealthy`` for the ant; `flexsuite.suite.valid_task_kwargs`) except ``random`` (seed with
``reset(seed=...)``), plus ``render_mode``, ``width``, ``height`` and ``camera_id`` for rendering; anything
else raises ValueError naming the valid keys.

* Observations: the dm_env observation dict flattened, key by key in sorted (alphabetical) order, each entry
  raveled (C order), into one float32 vector: Gymnasium's own order for a dict of arrays
  (``gymnasium.spaces.flatten`` of the ``Dict`` space, which sorts its keys), so the vector equals shimmy's
  ``FlattenObservation(DmControlCompatibilityV0(suite.load(...)))`` cast to float32 and a policy moves between
  the two adapters unchanged. `FlexEnv.observation_keys` and `FlexEnv.observation_slices` name the parts
  (units: `FlexEnv.units`). The space is an unbounded float32 Box.
* Actions: a float32 Box of the dm_env action spec's bounds ([-1, 1] for every flexsuite actuator), as
  Gymnasium's MuJoCo environments have; actions are cast to the dm_env's float64 and clipped to the bounds, as
  the dm_env tasks do (the dm_env keeps its float64 spec).
* Episodes end as the dm_env's do (`end_flags`): ``terminated`` where the step is LAST with discount 0 (the
  reacher at its goal in ``reach``, the ant unhealthy in ``walk``), ``truncated`` where it is LAST with discount
  1. The time limit is registered with Gymnasium (``max_episode_steps=200``, `flexsuite.tasks.base.EPISODE_STEPS`,
  so ``env.spec.max_episode_steps`` is 200 and ``gymnasium.make`` wraps a ``TimeLimit``); it is also the task's
  own length (the thrower pays its distance reward at the 200th step), so the environment's own end coincides
  with the TimeLimit's. ``max_episode_steps=n`` shorter than 200 truncates at n; longer is an error where the
  value reaches flexsuite (the vector entry point; `check_episode_steps`), and Gymnasium's ``make`` never hands
  it to a single environment, which then still ends at the 200th step (see docs/gym.md). Rewards are the
  dm_env's.
* ``info``: the task's diagnostics of the current state (``task.diagnostics``, fresh arrays; units in
  `FlexEnv.units`: metres, radians, ...) and, for tasks with a notion of success (the reacher, the thrower),
  ``is_success``: the task's verdict on the current state (meaningful at the episode's last step).
* Seeding: ``reset(seed=s)`` starts the episode stream of ``suite.load(..., random=s)`` (a fresh
  ``np.random.RandomState(s)`` draws the start states); ``reset()`` continues the stream (the next episode of
  that environment), so the same seed and actions give the same episodes, bit for bit as the dm_env ones
  (observations up to the float32 cast). Before any seed the stream comes from fresh entropy. Seeds are
  integers in [0, 2**32 - 1] (`flexsuite.seeding.MAX_SEED`). ``self.np_random`` is seeded as Gymnasium
  prescribes (``super().reset(seed=seed)``) but nothing in the dynamics draws from it.
* Rendering: ``render_mode="rgb_array"`` renders ``(height, width, 3)`` uint8 frames through dm_control with
  its OpenGL backend (egl, osmesa, glfw; `flexsuite._gl`). As with Gymnasium's MuJoCo environments, making the
  environment always works; where this process cannot render (``MUJOCO_GL=disable``, flexsuite's choice on a
  machine without a display, or glfw without a display), ``render()`` raises RuntimeError naming
  ``MUJOCO_GL=egl`` / ``osmesa`` and whether their libraries are installed, and ``metadata["render_modes"]`` is
  empty, so Gymnasium's ``check_env``, Stable-Baselines3's ``make_vec_env`` and sbx's id-string path (which ask
  for ``render_mode="rgb_array"``) work on a machine without a display. ``render_mode=None`` (the default)
  does not render.
* Copies: `FlexEnv` and `FlexVectorEnv` refuse ``copy.deepcopy`` and pickling (TypeError naming the
  ``gymnasium.make`` / ``make_vec`` call to pickle instead).
* Vector environment: `FlexVectorEnv` (``make_vec(..., vectorization_mode="vector_entry_point")``), N
  simulations in one `flexsuite.batched.BatchedEnv`, with Gymnasium's NEXT_STEP autoreset (see its docstring).
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from typing import ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from flexsuite import suite
from flexsuite._gl import rendering_status
from flexsuite.batched import LAST, BatchedEnv
from flexsuite.environment import UNPICKLABLE
from flexsuite.levels import DEFAULT_LEVEL
from flexsuite.seeding import MAX_SEED
from flexsuite.sensors import DEFAULT_SENSORS
from flexsuite.tasks.base import CONTROL_TIMESTEP, EPISODE_STEPS

NAMESPACE = "flexsuite"
VERSION = 0
RENDER_KWARGS = ("render_mode", "width", "height", "camera_id")
RENDER_MODES = ("rgb_array",)
VECTOR_KWARGS = ("threads", "max_episode_steps")


def available_render_modes() -> list[str]:
    """The render modes this process can honour: ``["rgb_array"]`` where dm_control can render, else none
    (`flexsuite._gl.rendering_status`): what ``metadata["render_modes"]`` declares."""
    return list(RENDER_MODES) if rendering_status().available else []


def env_id(domain_name: str, task_name: str) -> str:
    """The Gymnasium id of a suite task: ``env_id("flex_reacher", "reach") == "flexsuite/FlexReacherReach-v0"``."""
    camel = "".join(part.capitalize() for name in (domain_name, task_name) for part in name.split("_"))
    return f"{NAMESPACE}/{camel}-v{VERSION}"


def register_envs() -> tuple[str, ...]:
    """Registers a Gymnasium id (`env_id`) for every task of `flexsuite.suite.ALL_TASKS` not registered yet
    (a domain added with `flexsuite.suite.register` gets its ids on the next call); returns every task's id."""
    ids = []
    for domain_name, task_name in suite.ALL_TASKS:
        name = env_id(domain_name, task_name)
        if name not in gymnasium.registry:
            gymnasium.register(name, entry_point=f"{__name__}:FlexEnv", vector_entry_point=f"{__name__}:FlexVectorEnv",
                               max_episode_steps=EPISODE_STEPS,
                               kwargs=dict(domain_name=domain_name, task_name=task_name))
        ids.append(name)
    return tuple(ids)


# --- pure pieces shared by the single and the vector environment -------------------------------------------
def observation_layout(observation_spec: Mapping) -> dict[str, slice]:
    """Where each observation key lies in the flat observation: key -> slice, keys sorted (Gymnasium's ``Dict``
    order, which shimmy's view flattens in)."""
    layout, start = {}, 0
    for key in sorted(observation_spec):
        size = int(np.prod(observation_spec[key].shape, dtype=int))
        layout[key] = slice(start, start + size)
        start += size
    return layout


def flatten_observation(observation: Mapping[str, np.ndarray], layout: Mapping[str, slice],
                        batch_shape: tuple[int, ...] = ()) -> np.ndarray:
    """The observation dict as one float32 array of shape (*batch_shape, D), keys in `layout`'s order, each
    entry raveled after the batch dims (C order)."""
    return np.concatenate([np.asarray(observation[key], dtype=np.float64).reshape(*batch_shape, -1)
                           for key in layout], axis=-1).astype(np.float32)


def end_flags(step_type: np.ndarray, discount: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(terminated, truncated) of dm_env step types and discounts (broadcasting): terminated where LAST with
    discount 0 (a terminal state), truncated where LAST otherwise (the time limit); both False elsewhere."""
    last = np.asarray(step_type) == LAST
    terminated = last & (np.asarray(discount) == 0.0)
    return terminated, last & ~terminated


def observation_space(size: int) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)


def action_space(spec) -> spaces.Box:
    """The dm_env BoundedArray action spec as a float32 Box of its bounds (Gymnasium's MuJoCo convention)."""
    return spaces.Box(np.broadcast_to(spec.minimum, spec.shape).astype(np.float32),
                      np.broadcast_to(spec.maximum, spec.shape).astype(np.float32), shape=spec.shape,
                      dtype=np.float32)


def check_episode_steps(max_episode_steps: object) -> None:
    """ValueError unless `max_episode_steps` is None or the task's `EPISODE_STEPS` (200 control steps, 4 s):
    the episode length is part of the task (the thrower pays its distance reward at the last step)."""
    if max_episode_steps is not None and max_episode_steps != EPISODE_STEPS:
        raise ValueError(
            f"max_episode_steps={max_episode_steps!r}: the flexsuite vector environment runs the tasks' "
            f"{EPISODE_STEPS}-step episodes (registered as max_episode_steps={EPISODE_STEPS}); a longer limit is "
            "not the task, and for a shorter one use gymnasium.make_vec(..., vectorization_mode='sync'), whose "
            "TimeLimit truncates each environment.")


def refuse_copy(env, maker: str) -> None:
    """TypeError for pickling or copying a Gymnasium environment of flexsuite, naming what to pickle instead:
    the `maker` call (``"gymnasium.make"``, ``"gymnasium.make_vec"``) with the environment's id and keywords."""
    spec = env.spec
    if spec is None:
        factory = f"functools.partial({maker}, id, **keywords)"
    else:
        keywords = ", ".join(f"{key}={value!r}" for key, value in spec.kwargs.items()
                             if key not in ("domain_name", "task_name"))
        factory = f"functools.partial({maker}, {', '.join([repr(spec.id), *filter(None, [keywords])])})"
    raise TypeError(UNPICKLABLE.format(what=f"a flexsuite Gymnasium environment ({type(env).__name__})",
                                       factory=factory))


def check_kwargs(domain_name: str, task_name: str, kwargs: Mapping[str, object],
                 extra: Sequence[str]) -> dict[str, object]:
    """The suite task_kwargs among `kwargs`; ValueError for ``random`` (seeding is ``reset(seed=...)``) or a key
    that is neither a task_kwarg of the task (`flexsuite.suite.valid_task_kwargs`, less ``random``) nor in
    `extra`, naming the valid keys."""
    if (domain_name, task_name) not in suite.ALL_TASKS:
        raise ValueError(f"unknown flexsuite task {domain_name}/{task_name}; valid tasks are "
                         f"{[f'{d}/{t}' for d, t in suite.ALL_TASKS]}.")
    task_keys = [key for key in suite.valid_task_kwargs(domain_name, task_name) if key != "random"]
    if "random" in kwargs:
        raise ValueError("random is not a keyword of flexsuite's Gymnasium environments: seed with "
                         "reset(seed=...), which starts the episode stream of suite.load(random=seed).")
    unknown = sorted(set(kwargs) - set(task_keys) - set(extra))
    if unknown:
        raise ValueError(f"unknown keyword(s) {unknown} for {env_id(domain_name, task_name)}; valid keywords are "
                         f"{[*task_keys, *extra]}.")
    return {key: value for key, value in kwargs.items() if key in task_keys}


def check_seed(seed: object) -> int:
    """`seed` as an int in [0, `MAX_SEED`]; ValueError otherwise."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, {MAX_SEED}] (a np.random.RandomState seed) or None, "
                         f"got {seed!r}.")
    return int(seed)


def check_options(options: Mapping | None) -> None:
    if options:
        raise ValueError(f"flexsuite environments take no reset options, got {dict(options)!r}; give None or {{}}.")


class FlexEnv(gymnasium.Env):
    """One flexsuite task as a `gymnasium.Env` over its `flexsuite.suite.load` environment (see the module
    docstring for spaces, seeding, ends, info and rendering).

    Attributes:
      dm_env: the underlying dm_env environment (``.task``, ``.physics``).
      observation_keys: the dm_env observation keys in flat order; observation_slices: key -> slice.
      units: the unit of every observation key and diagnostic (the task's ``units()``).

    Raises:
      ValueError: for an unknown task or keyword (naming the valid ones), bad task_kwargs values (the suite's
        messages), or a render mode other than None and "rgb_array".
    """

    metadata: ClassVar[dict] = {"render_modes": available_render_modes(), "render_fps": round(1 / CONTROL_TIMESTEP)}

    def __init__(self, domain_name: str, task_name: str, render_mode: str | None = None, width: int = 320,
                 height: int = 240, camera_id: int | str = -1, **task_kwargs) -> None:
        task_kwargs = check_kwargs(domain_name, task_name, task_kwargs, RENDER_KWARGS)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {[None, *RENDER_MODES]}, got {render_mode!r}.")
        self.render_mode = render_mode
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            # This process cannot render (the class's metadata says so, which is what gymnasium.make and
            # check_env read); the instance declares the mode it was made with, so that render() reaches this
            # environment and raises the reason, rather than Gymnasium's checker asserting first.
            gymnasium.logger.warn(f"render_mode={render_mode!r}: {rendering_status().problem} Until then render() "
                                  "raises RuntimeError.")
            self.metadata = {**self.metadata, "render_modes": [render_mode]}
        self._render_args = dict(height=int(height), width=int(width), camera_id=camera_id)
        self.dm_env = suite.load(domain_name, task_name, task_kwargs={**task_kwargs, "random": None})
        self.observation_slices = observation_layout(self.dm_env.observation_spec())
        self.observation_keys = tuple(self.observation_slices)
        self.units = self.dm_env.task.units()
        size = sum(s.stop - s.start for s in self.observation_slices.values())
        self.observation_space = observation_space(size)
        self.action_space = action_space(self.dm_env.action_spec())
        self._needs_reset = True
        self._closed = False

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Starts an episode: with ``seed``, the first of ``suite.load(random=seed)``'s stream; without, the
        stream's next episode (see the module docstring)."""
        check_options(options)
        if seed is not None:
            seed = check_seed(seed)
        super().reset(seed=seed)
        if seed is None:
            timestep = self.dm_env.reset()
        else:
            timestep = self.dm_env.reset_with_random_state(np.random.RandomState(seed))
        self._needs_reset = False
        return flatten_observation(timestep.observation, self.observation_slices), self._info()

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One control step (0.02 s). Raises `gymnasium.error.ResetNeeded` before a reset or after the end."""
        if self._needs_reset:
            raise ResetNeeded("call reset() before step(): the episode has not started or has ended "
                              "(terminated or truncated).")
        timestep = self.dm_env.step(np.asarray(action, dtype=np.float64))
        terminated, truncated = end_flags(timestep.step_type, timestep.discount)
        self._needs_reset = bool(timestep.last())
        return (flatten_observation(timestep.observation, self.observation_slices), float(timestep.reward),
                bool(terminated), bool(truncated), self._info())

    def _info(self) -> dict:
        task, physics = self.dm_env.task, self.dm_env.physics
        info = {key: np.array(value) for key, value in task.diagnostics(physics).items()}
        success = task.success(physics)
        if success is not None:
            info["is_success"] = bool(success)
        return info

    def render(self) -> np.ndarray | None:
        """A (height, width, 3) uint8 frame of the current state with ``render_mode="rgb_array"``; else None.

        Raises:
          RuntimeError: where this process cannot render (`flexsuite._gl.rendering_status`), saying why and
            how to switch rendering on.
        """
        if self.render_mode is None:
            return None
        return self.dm_env.physics.render(**self._render_args)

    def __reduce_ex__(self, protocol):
        refuse_copy(self, "gymnasium.make")

    def close(self) -> None:
        """Frees the dm_env environment; closing again does nothing."""
        if not self._closed:
            self.dm_env.close()
            self._closed = True


class FlexVectorEnv(VectorEnv):
    """``num_envs`` simulations of one flexsuite task in one `flexsuite.batched.BatchedEnv`, as a Gymnasium 1.x
    `VectorEnv` with NEXT_STEP autoreset (``metadata["autoreset_mode"]``), which is BatchedEnv's own: the step
    after a sub-environment's terminated or truncated step resets it, ignores its action row and returns the new
    episode's first observation with reward 0 and terminated = truncated = False.

    Sub-environment i is `FlexEnv` with the same keywords and seed: ``reset(seed=s)`` seeds sub-environment i
    with s + i (a list gives one seed per sub-environment), ``reset()`` continues every stream, and the
    auto-resets continue them too, as ``FlexEnv.reset()`` would; so row i equals a `FlexEnv` reset with its seed
    and stepped with row i's actions, bit for bit. Observations, terminated / truncated, and ``info`` as FlexEnv's,
    batched: ``info[key]`` (num_envs, ...) with its Gymnasium mask ``info["_" + key]`` (all True). ``flex`` may
    be one level or one per sub-environment; ``threads`` is the batch's MuJoCo threads (0: all CPUs). No
    rendering (``render_mode=None`` only). ``max_episode_steps`` (which ``make_vec`` passes from the
    registration) must be the tasks' 200 (`check_episode_steps`).

    Raises:
      ValueError: as `FlexEnv`, for num_envs < 1, a render mode, or another max_episode_steps.
    """

    metadata: ClassVar[dict] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, domain_name: str, task_name: str, num_envs: int, flex: int | Sequence[int] = DEFAULT_LEVEL,
                 sensors: str = DEFAULT_SENSORS, threads: int = 1, render_mode: str | None = None,
                 max_episode_steps: int | None = None, **task_kwargs) -> None:
        task_kwargs = check_kwargs(domain_name, task_name, task_kwargs, ("render_mode", *VECTOR_KWARGS))
        check_episode_steps(max_episode_steps)
        if render_mode is not None:
            raise ValueError(f"FlexVectorEnv does not render (got render_mode={render_mode!r}); render a FlexEnv "
                             "(gymnasium.make) instead.")
        if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}.")
        self.num_envs = int(num_envs)
        self._make = dict(domain=domain_name, task=task_name, flex=flex, sensors=sensors, threads=threads,
                          **task_kwargs)
        self._batched = BatchedEnv(**self._make, seeds=self._entropy_seeds(), n=self.num_envs)
        self.observation_slices = observation_layout(self._batched.observation_spec())
        self.observation_keys = tuple(self.observation_slices)
        self.units = self._batched.units()
        size = sum(s.stop - s.start for s in self.observation_slices.values())
        self.single_observation_space = observation_space(size)
        self.single_action_space = action_space(self._batched.action_spec())
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._started = False

    @property
    def seeds(self) -> tuple[int, ...]:
        """The seed each sub-environment's episode stream started from (entropy-drawn until a seeded reset)."""
        return self._batched.seeds

    def _entropy_seeds(self) -> list[int]:
        return np.random.SeedSequence().generate_state(self.num_envs).tolist()

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Starts every sub-environment's next episode; ``seed``: None (continue the streams), an int s (seeds
        s, s+1, ...) or one seed (or None: fresh entropy) per sub-environment."""
        check_options(options)
        if seed is None:
            seeds = None
        elif isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            seeds = [check_seed(seed) + i for i in range(self.num_envs)]
            check_seed(seeds[-1])
        else:
            if isinstance(seed, str | bytes) or not isinstance(seed, Sequence) or len(seed) != self.num_envs:
                raise ValueError(f"seed must be None, an integer or a list of {self.num_envs} seeds (one per "
                                 f"sub-environment), got {seed!r}.")
            entropy = self._entropy_seeds()
            seeds = [entropy[i] if s is None else check_seed(s) for i, s in enumerate(seed)]
        super().reset(seed=seed if isinstance(seed, numbers.Integral) else None)
        if seeds is not None:  # BatchedEnv takes its seeds when made: a seeded reset makes a new one
            self._batched.close()
            self._batched = BatchedEnv(**self._make, seeds=seeds)
        timestep = self._batched.reset()
        self._started = True
        return flatten_observation(timestep.observation, self.observation_slices, (self.num_envs,)), self._infos()

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """One control step of every sub-environment ((num_envs, *action shape) actions); NEXT_STEP autoreset.
        Raises `gymnasium.error.ResetNeeded` before the first reset."""
        if not self._started:
            raise ResetNeeded("call reset() before step().")
        timestep = self._batched.step(np.asarray(actions, dtype=np.float64))
        terminated, truncated = end_flags(timestep.step_type, timestep.discount)
        reward = np.where(timestep.first(), 0.0, timestep.reward)
        observation = flatten_observation(timestep.observation, self.observation_slices, (self.num_envs,))
        return observation, reward, terminated, truncated, self._infos()

    def _infos(self) -> dict:
        info = dict(self._batched.diagnostics())
        success = self._batched.success()
        if success is not None:
            info["is_success"] = success
        mask = np.ones(self.num_envs, dtype=bool)
        return {**info, **{"_" + key: mask.copy() for key in info}}

    def close_extras(self, **kwargs) -> None:
        self._batched.close()

    def __reduce_ex__(self, protocol):
        refuse_copy(self, "gymnasium.make_vec")


register_envs()

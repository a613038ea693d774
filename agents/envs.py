"""Making environments from a Config, and the small glue between any dm_env.Environment and the agent.

`make_env` is the one place agents turns a Config into an environment (flexsuite's `suite.load` or dm_control's).
"""

from __future__ import annotations

import numpy as np

from flexsuite._gl import configure_mujoco_gl

configure_mujoco_gl()  # before dm_control is imported


def make_env(cfg, seed: int, flex: int | None = None):
    """The dm_env.Environment a Config names, seeded with `seed`; ValueError naming the valid choices. `flex`
    (flexsuite) overrides the Config's training flexibility with one fixed level (`flexsuite_flex`)."""
    if cfg.suite == "dm_control":
        from dm_control import suite

        domains = sorted({d for d, _ in suite.ALL_TASKS})
        if cfg.domain not in domains:
            raise ValueError(f"unknown dm_control domain {cfg.domain!r}; valid: {', '.join(domains)}")
        tasks = sorted(t for d, t in suite.ALL_TASKS if d == cfg.domain)
        if cfg.task not in tasks:
            raise ValueError(f"unknown task {cfg.task!r} for dm_control domain {cfg.domain!r}; valid: "
                             f"{', '.join(tasks)}")
        return suite.load(cfg.domain, cfg.task, task_kwargs={"random": seed})
    if cfg.suite == "flexsuite":
        try:
            from flexsuite import suite
        except ImportError as e:  # a flexsuite install without its suite (dm_control still works)
            raise ValueError(f"flexsuite.suite is not available ({e}); use --suite dm_control") from e
        task_kwargs = {**flexsuite_flex(cfg, flex), "sensors": cfg.sensors, "random": seed,
                       **flexsuite_task_options(cfg)}
        return suite.load(cfg.domain, cfg.task, task_kwargs=task_kwargs)
    raise ValueError(f"unknown suite {cfg.suite!r}; valid: dm_control, flexsuite")


def flexsuite_flex(cfg, flex: int | None = None) -> dict:
    """The flexibility `suite.load` task_kwargs of a flexsuite Config: ``{"flex": flex}`` for a level given
    (an evaluation at a fixed level, whatever the run trained on), else the run's own: ``{"flex": cfg.flex}``,
    or ``{"flex_range": cfg.flex_range}`` for a run trained on a level drawn every episode."""
    if flex is not None:
        return {"flex": flex}
    return {"flex": cfg.flex} if cfg.flex_range is None else {"flex_range": tuple(cfg.flex_range)}


def flexsuite_task_options(cfg) -> dict:
    """The task-specific `suite.load` task_kwargs of a flexsuite Config (besides flex, sensors and random):
    the tasks ``version`` (the physics the run trained on) and ``task_inputs`` where it is not the default "tip"
    (which is also right for tasks without the choice). The flexibility is not among them (`flexsuite_flex`):
    runs of one task and version at any levels share these options, so `agents.batched_eval` evaluates them
    in one batch."""
    inputs = {} if cfg.task_inputs in (None, "tip") else {"task_inputs": cfg.task_inputs}
    return {"version": cfg.tasks_version, **inputs}


class ObsFlattener:
    """Concatenate a dm_env observation (dict of arrays, or one array) in spec order into float32."""

    def __init__(self, obs_spec):
        if isinstance(obs_spec, dict):
            self.keys = list(obs_spec.keys())
            sizes = [int(np.prod(obs_spec[k].shape)) for k in self.keys]
        else:
            self.keys = None
            sizes = [int(np.prod(obs_spec.shape))]
        self.slices = []
        start = 0
        for n in sizes:
            self.slices.append(slice(start, start + n))
            start += n
        self.dim = start

    def __call__(self, obs) -> np.ndarray:
        """One observation -> (dim,) float32."""
        out = np.empty(self.dim, np.float32)
        if self.keys is None:
            out[:] = np.ravel(obs)
        else:
            for k, s in zip(self.keys, self.slices, strict=True):
                out[s] = np.ravel(obs[k])
        return out

    def batch(self, obs) -> np.ndarray:
        """N observations (a dict of (N, *spec.shape) arrays, as `flexsuite.batched.BatchedTimeStep`'s, or one
        (N, *spec.shape) array) -> (N, dim) float32; row i equals ``self(observation i)`` bit for bit (the same
        float32 conversion of the same values)."""
        parts = [obs] if self.keys is None else [obs[k] for k in self.keys]
        n = len(parts[0])
        out = np.empty((n, self.dim), np.float32)
        for part, s in zip(parts, self.slices, strict=True):
            part = np.asarray(part)
            if part.shape[:1] != (n,) or int(np.prod(part.shape[1:])) != s.stop - s.start:
                raise ValueError(f"a batch of observations needs (N, ...) arrays of {s.stop - s.start} values per "
                                 f"row, one row per observation; got shape {part.shape} beside N = {n}")
            out[:, s] = part.reshape(n, -1)
        return out


def random_states(env) -> list[np.random.RandomState]:
    """The RandomState objects an environment draws from (composer: env.random_state; control: task.random)."""
    found = []
    for rs in (getattr(env, "random_state", None), getattr(getattr(env, "task", None), "random", None)):
        if isinstance(rs, np.random.RandomState) and all(rs is not f for f in found):
            found.append(rs)
    return found


def get_random_states(env) -> list:
    out = []
    for rs in random_states(env):
        name, keys, pos, has_gauss, cached = rs.get_state()
        out.append([name, keys.tolist(), int(pos), int(has_gauss), float(cached)])
    return out


def set_random_states(env, states) -> None:
    targets = random_states(env)
    if len(targets) != len(states):
        raise ValueError(f"environment has {len(targets)} random states, checkpoint {len(states)}")
    for rs, (name, keys, pos, has_gauss, cached) in zip(targets, states, strict=True):
        rs.set_state((name, np.asarray(keys, np.uint32), pos, has_gauss, cached))


"""Making environments from a Config, and the small glue between any dm_env.Environment and the agent.

`make_env` is the one place agents turns a Config into an environment (flexsuite's `suite.load` or dm_control's).
"""

from __future__ import annotations

import numpy as np

from flexsuite._gl import configure_mujoco_gl

configure_mujoco_gl()  # before dm_control is imported


def make_env(cfg, seed: int, flex: int | None = None):
    """The dm_env.Environment a Config names, seeded with `seed`; ValueError naming the valid choices."""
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
        level = cfg.flex if flex is None else flex
        task_kwargs = {"flex": level, "sensors": cfg.sensors, "random": seed}
        if cfg.task_inputs not in (None, "tip"):  # "tip", the default, is also right for tasks without the choice
            task_kwargs["task_inputs"] = cfg.task_inputs
        return suite.load(cfg.domain, cfg.task, task_kwargs=task_kwargs)
    raise ValueError(f"unknown suite {cfg.suite!r}; valid: dm_control, flexsuite")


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
        out = np.empty(self.dim, np.float32)
        if self.keys is None:
            out[:] = np.ravel(obs)
        else:
            for k, s in zip(self.keys, self.slices, strict=True):
                out[s] = np.ravel(obs[k])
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


def success(env, timestep=None):
    """Deprecated: `agents.policy.episode_success(env)` (the timestep was never used)."""
    import warnings

    from agents.policy import episode_success

    warnings.warn("agents.envs.success(env, timestep) is deprecated; use agents.policy.episode_success(env)",
                  DeprecationWarning, stacklevel=2)
    return episode_success(env)

"""Where a DDPG update and a training step spend their time: the parts of `ddpg.update` timed apart (each under
`lax.scan`, K per call, as the training loop runs them), the actor step with the critic's action join written
as a concatenation beside ours (the split `h1 @ w_h + a @ w_a`), in alternating rounds of one run, and the
per-step costs of the training loop's environment, acting and replay; and benchmarks/ddpg_update.py's
ours-vs-baseline ratio with each critic join (both sides traced with it), alternated in one run.

    .venv/bin/python -m benchmarks.ddpg_breakdown [--rounds 5] [--k 50]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import statistics
import time
import timeit

os.environ.setdefault("MUJOCO_GL", "disable")

import jax
import jax.numpy as jnp
import numpy as np
import optax

from agents import ddpg, envs, networks, noise
from agents.config import make_config
from agents.replay import Replay

hp_of = ddpg.DDPGHyperparams.from_config  # a Config's learner settings


def critic_forward_concatenated(params, obs, action):
    """The textbook critic (no batch norm): [h1, action] concatenated before the second layer."""
    layers = params["layers"]
    h = jnp.maximum(obs @ layers[0]["w"] + layers[0]["b"], 0.0)
    h = jnp.concatenate([h, action], axis=-1)
    for layer in layers[1:-1]:
        h = jnp.maximum(h @ layer["w"] + layer["b"], 0.0)
    return (h @ layers[-1]["w"] + layers[-1]["b"])[..., 0]


@contextlib.contextmanager
def concatenated_critic():
    """While tracing: `networks.critic_forward` is the textbook concatenated critic (no batch norm)."""
    original = networks.critic_forward
    networks.critic_forward = lambda params, obs, action, stats=(), **_: (
        critic_forward_concatenated(params, obs, action), [])
    try:
        yield
    finally:
        networks.critic_forward = original


def critic_forward_split(params, obs, action):
    """Ours: `networks.critic_forward` (the action joins as h1 @ w_h + a @ w_a)."""
    return networks.critic_forward(params, obs, action)[0]


def parts(cfg):
    """name -> one-update function (state, batch) -> (state, scalar), each a piece of `ddpg.update`."""
    actor_tx, critic_tx = ddpg.optimisers(hp_of(cfg))

    def target_forward(s, b):
        na, _ = networks.actor_forward(s.actor_target.params, b.next_obs)
        return s, networks.critic_forward(s.critic_target.params, b.next_obs, na)[0].sum()

    def critic_step(s, b):
        s, next_q = target_forward(s, b)
        tq = ddpg.td_target(b.reward, b.discount, next_q, cfg.discount)
        (loss, (stats, _)), g = jax.value_and_grad(ddpg.critic_loss, has_aux=True)(
            s.critic.params, s.critic.stats, tq, b, cfg.bn_momentum)
        u, o = critic_tx.update(g, s.critic_opt, s.critic.params)
        return s._replace(critic=ddpg.Nets(optax.apply_updates(s.critic.params, u), stats), critic_opt=o), loss

    def actor_step_with(q_fn):
        def step(s, b):
            def loss(p):
                return -jnp.mean(q_fn(s.critic.params, b.obs, networks.actor_forward(p, b.obs)[0]))

            value, g = jax.value_and_grad(loss)(s.actor.params)
            u, o = actor_tx.update(g, s.actor_opt, s.actor.params)
            return s._replace(actor=ddpg.Nets(optax.apply_updates(s.actor.params, u), []), actor_opt=o), value
        return step

    def soft_updates(s, b):
        return s._replace(actor_target=ddpg.soft_update(s.actor_target, s.actor, cfg.tau),
                          critic_target=ddpg.soft_update(s.critic_target, s.critic, cfg.tau)), b.reward.sum()

    def full(s, b):
        return ddpg.update(s, b, hp_of(cfg))

    def full_concatenated(s, b):  # its own function: lax.scan caches traced bodies by function identity
        return ddpg.update(s, b, hp_of(cfg))

    return {"full update (ours)": full,
            "full update, concatenated action join (textbook)": (full_concatenated, concatenated_critic),
            "target forward passes": target_forward,
            "critic step incl. target forward (loss, gradient, Adam)": critic_step,
            "actor step, split action join (ours)": actor_step_with(critic_forward_split),
            "actor step, concatenated action join (textbook)": actor_step_with(critic_forward_concatenated),
            "soft updates of both targets": soft_updates}


def time_parts(cfg, k, rounds, obs_dim=5, act_dim=1):
    rng = np.random.default_rng(0)
    replay = Replay(5000, obs_dim, act_dim)
    for _ in range(5000):
        replay.add(rng.standard_normal(obs_dim), rng.uniform(-1, 1, act_dim), rng.standard_normal(), 1.0,
                   rng.standard_normal(obs_dim))
    runners = {}
    for name, fn in parts(cfg).items():
        fn, tracing = fn if isinstance(fn, tuple) else (fn, contextlib.nullcontext)
        f = jax.jit(lambda s, b, fn=fn: jax.lax.scan(fn, s, b), donate_argnums=0)
        s = ddpg.init(jax.random.PRNGKey(0), obs_dim, act_dim, hp_of(cfg))
        with tracing():
            s, _ = f(s, ddpg.Batch(**replay.sample(rng, cfg.batch_size, k)))  # traced and compiled here
        runners[name] = [f, s]
    ms = {name: [] for name in runners}
    for _ in range(rounds):  # alternate the parts, so that load changes hit all alike
        for name, (f, s) in runners.items():
            t = time.perf_counter()
            for _ in range(6):
                s, m = f(s, ddpg.Batch(**replay.sample(rng, cfg.batch_size, k)))
                jax.device_get(m)
            jax.block_until_ready(s)
            ms[name].append((time.perf_counter() - t) / (6 * k) * 1e3)
            runners[name][1] = s
    out = {name: round(statistics.median(v), 3) for name, v in ms.items()}
    split, concat = "actor step, split action join (ours)", "actor step, concatenated action join (textbook)"
    for label, slow, fast in (("actor step", concat, split),
                              ("full update", "full update, concatenated action join (textbook)",
                               "full update (ours)")):
        out[f"{label}: concatenated / split (median of per-round ratios)"] = round(statistics.median(
            [c / s for c, s in zip(ms[slow], ms[fast], strict=True)]), 3)
    return out


def ratio_to_baseline_by_join(cfg, rounds, reps=2):
    """benchmarks/ddpg_update.py's ours-vs-baseline ratio (K = 50) with each critic join, alternated in one run."""
    from benchmarks import ddpg_update

    out = {"split (ours)": [], "concatenated (textbook)": []}
    for _ in range(reps):
        for label, tracing in (("split (ours)", contextlib.nullcontext), ("concatenated (textbook)",
                                                                         concatenated_critic)):
            with tracing():  # both sides are traced (and compiled) inside bench_updates
                r = ddpg_update.bench_updates(5, 1, [50], 300, rounds, cfg)
            out[label].append({"baseline_updates_per_s": round(r["baseline"]["median_updates_per_s"]),
                               "ours_updates_per_s": round(r["ours_k50"]["median_updates_per_s"]),
                               "ratio": round(r["ours_k50"]["ratio_to_baseline_median"], 3)})
    return out


def loop_step_costs(n=3000):
    """Microseconds per call of what the training loop does per environment step besides updating."""
    cfg = make_config("paper", suite="flexsuite", domain="flex_reacher", task="stay", flex=4, sensors="angles")
    env = envs.make_env(cfg, 0)
    flatten = envs.ObsFlattener(env.observation_spec())
    params, _ = networks.init_actor(jax.random.PRNGKey(0), flatten.dim, 1)
    act = networks.numpy_actor(networks.to_numpy(params))
    ou = noise.make_noise(cfg, 1, np.random.default_rng(0))
    replay = Replay(n, flatten.dim, 1)
    ts = env.reset()
    obs = flatten(ts.observation)
    a = act(obs)

    def env_step():
        return env.reset() if env._reset_next_step else env.step(a)

    calls = {"env.step (flex_reacher/stay, level 4)": env_step, "flatten observation": lambda: flatten(ts.observation),
             "NumPy actor + OU noise + clip": lambda: np.clip(act(obs) + ou(), -1.0, 1.0).astype(np.float32),
             "replay.add": lambda: replay.add(obs, a, ts.reward, ts.discount, obs)}
    return {name: round(min(timeit.repeat(f, number=n, repeat=3)) / n * 1e6, 1) for name, f in calls.items()}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--k", type=int, default=50, help="updates per scanned call")
    p.add_argument("--preset", default="paper")
    args = p.parse_args(argv)
    cfg = make_config(args.preset, suite="flexsuite", domain="flex_reacher", task="stay")
    print(json.dumps({"machine": f"{platform.node()} {os.cpu_count()} CPUs, {platform.machine()}",
                      "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "jax": jax.__version__,
                      "preset": args.preset, "k": args.k,
                      "ms_per_update": time_parts(cfg, args.k, args.rounds),
                      "ratio_to_baseline_by_critic_join": ratio_to_baseline_by_join(cfg, args.rounds),
                      "us_per_loop_step": loop_step_costs()}, indent=2))


if __name__ == "__main__":
    main()

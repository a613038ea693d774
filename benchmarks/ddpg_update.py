"""DDPG update speed: ours (one jitted critic+actor+target update, K per call under lax.scan, donated state)
against a baseline written the common way (separate jitted critic and actor updates called from Python every
step, as in single-file JAX DDPGs), same networks, batch and replay sampling, measured in alternating rounds in
the same process; then end-to-end `flexsuite-train` steps/s on flex_reacher/stay against the pure update rate.

    .venv/bin/python -m benchmarks.ddpg_update                       # both parts, prints a JSON report
    .venv/bin/python -m benchmarks.ddpg_update --skip-e2e --rounds 5
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import jax
import jax.numpy as jnp
import numpy as np
import optax

from agents import ddpg, networks
from agents.config import PRESETS, make_config
from agents.replay import Replay

hp_of = ddpg.DDPGHyperparams.from_config  # a Config's learner settings


# ---- the baseline: the usual single-file JAX DDPG structure ------------------------------------------------------
def make_baseline(cfg):
    actor_tx, critic_tx = optax.adam(cfg.actor_lr), optax.adam(cfg.critic_lr)

    @jax.jit
    def update_critic(actor_t, critic, critic_t, critic_opt, obs, action, reward, discount, next_obs):
        next_a, _ = networks.actor_forward(actor_t, next_obs)
        next_q, _ = networks.critic_forward(critic_t, next_obs, next_a)
        target = reward + cfg.discount * discount * next_q

        def loss(p):
            q, _ = networks.critic_forward(p, obs, action)
            return jnp.mean((q - target) ** 2)

        value, grads = jax.value_and_grad(loss)(critic)
        updates, critic_opt = critic_tx.update(grads, critic_opt, critic)
        return optax.apply_updates(critic, updates), critic_opt, value

    @jax.jit
    def update_actor(actor, critic, actor_opt, actor_t, critic_t, obs):
        def loss(p):
            a, _ = networks.actor_forward(p, obs)
            return -jnp.mean(networks.critic_forward(critic, obs, a)[0])

        value, grads = jax.value_and_grad(loss)(actor)
        updates, actor_opt = actor_tx.update(grads, actor_opt, actor)
        actor = optax.apply_updates(actor, updates)
        actor_t = optax.incremental_update(actor, actor_t, cfg.tau)
        critic_t = optax.incremental_update(critic, critic_t, cfg.tau)
        return actor, actor_opt, actor_t, critic_t, value

    def init(key, obs_dim, act_dim):
        s = ddpg.init(key, obs_dim, act_dim, hp_of(cfg))
        return [s.actor.params, s.critic.params, s.actor_target.params, s.critic_target.params,
                s.actor_opt, s.critic_opt]

    def step(st, replay, rng):
        actor, critic, actor_t, critic_t, actor_opt, critic_opt = st
        b = replay.sample(rng, cfg.batch_size, 1)
        b = {k: v[0] for k, v in b.items()}
        critic, critic_opt, _ = update_critic(actor_t, critic, critic_t, critic_opt, b["obs"], b["action"],
                                              b["reward"], b["discount"], b["next_obs"])
        actor, actor_opt, actor_t, critic_t, _ = update_actor(actor, critic, actor_opt, actor_t, critic_t,
                                                              b["obs"])
        return [actor, critic, actor_t, critic_t, actor_opt, critic_opt]

    return init, step


def filled_replay(obs_dim, act_dim, n=20_000, seed=0):
    rng = np.random.default_rng(seed)
    r = Replay(n, obs_dim, act_dim)
    for _ in range(n):
        r.add(rng.standard_normal(obs_dim), rng.uniform(-1, 1, act_dim), rng.standard_normal(), 1.0,
              rng.standard_normal(obs_dim))
    return r


def bench_updates(obs_dim, act_dim, ks, n_updates, rounds, cfg):
    replay = filled_replay(obs_dim, act_dim)
    rng = np.random.default_rng(1)
    b_init, b_step = make_baseline(cfg)
    b_state = b_init(jax.random.PRNGKey(0), obs_dim, act_dim)
    for _ in range(3):
        b_state = b_step(b_state, replay, rng)
    jax.block_until_ready(b_state)
    ours = {}
    for k in ks:
        f = ddpg.make_update_fn(hp_of(cfg))
        s = ddpg.init(jax.random.PRNGKey(0), obs_dim, act_dim, hp_of(cfg))
        s, _ = f(s, ddpg.Batch(**replay.sample(rng, cfg.batch_size, k)))
        jax.block_until_ready(s)
        ours[k] = [f, s]

    def run_ours(k):
        f, s = ours[k]
        for _ in range(max(1, n_updates // k)):
            s, m = f(s, ddpg.Batch(**replay.sample(rng, cfg.batch_size, k)))
            jax.device_get(m)  # the loop reads the losses and the actor after every call, so must we
        jax.block_until_ready(s)
        ours[k][1] = s
        return max(1, n_updates // k) * k

    res = {"baseline": [], **{f"ours_k{k}": [] for k in ks}}
    cpu = {name: [] for name in res}
    for _ in range(rounds):  # alternate, so that load from other users hits both alike
        t, c = time.perf_counter(), time.process_time()
        for _ in range(n_updates):
            b_state = b_step(b_state, replay, rng)
        jax.block_until_ready(b_state)
        res["baseline"].append(n_updates / (time.perf_counter() - t))
        cpu["baseline"].append(n_updates / (time.process_time() - c))
        for k in ks:
            t, c = time.perf_counter(), time.process_time()
            n = run_ours(k)
            res[f"ours_k{k}"].append(n / (time.perf_counter() - t))
            cpu[f"ours_k{k}"].append(n / (time.process_time() - c))
    out = {name: {"median_updates_per_s": statistics.median(v), "rounds": [round(x, 1) for x in v],
                  "median_updates_per_cpu_s": statistics.median(cpu[name])}
           for name, v in res.items()}
    for k in ks:
        ratios = [o / b for o, b in zip(res[f"ours_k{k}"], res["baseline"], strict=True)]
        out[f"ours_k{k}"]["ratio_to_baseline_median"] = statistics.median(ratios)
        out[f"ours_k{k}"]["cpu_ratio_to_baseline"] = (out[f"ours_k{k}"]["median_updates_per_cpu_s"]
                                                      / out["baseline"]["median_updates_per_cpu_s"])
    return out


def bench_end_to_end(steps, k, task="stay", overlap=False, preset="paper"):
    """flexsuite-train's training-phase steps/s after heat-up (no evaluation), and the pure update rate."""
    from agents import trainer

    cfg = make_config(preset, suite="flexsuite", domain="flex_reacher", task=task, flex=4, sensors="angles",
                      steps=steps, heatup_steps=1000, update_every=k, eval_episodes=0,
                      final_eval_episodes=1, checkpoint_every_steps=10 * steps, overlap_updates=overlap)
    with tempfile.TemporaryDirectory() as d:
        tr = trainer.Trainer(cfg, Path(d) / "run", progress=False)
        tr.train()
        rows = [json.loads(x) for x in (Path(d) / "run" / "metrics.jsonl").read_text().splitlines()]
    train_rows = [r for r in rows if r["kind"] == "train" and r["step"] - r["length"] >= 1000]
    # skip the first post-heat-up episode (it holds the jit compilation)
    sps = [r["steps_per_s"] for r in train_rows[1:]]
    cps = [r["cpu_steps_per_s"] for r in train_rows[1:]]
    return {"task": f"flex_reacher/{task}", "steps": steps, "update_every": k, "overlap_updates": overlap,
            "median_train_steps_per_s": statistics.median(sps), "episodes": [round(x, 1) for x in sps],
            "median_train_steps_per_cpu_s": statistics.median(cps)}


def env_only_rate(steps=2000, task="stay"):
    """Environment stepping + NumPy acting + replay add alone (no updates), steps/s."""
    from agents import envs

    cfg = make_config("paper", suite="flexsuite", domain="flex_reacher", task=task, flex=4, sensors="angles")
    env = envs.make_env(cfg, 0)
    flat = envs.ObsFlattener(env.observation_spec())
    params, _ = networks.init_actor(jax.random.PRNGKey(0), flat.dim, 1)
    act = networks.numpy_actor(networks.to_numpy(params))
    replay = Replay(steps, flat.dim, 1)
    ts = env.reset()
    obs = flat(ts.observation)
    t = time.perf_counter()
    for _ in range(steps):
        if ts.last():
            ts = env.reset()
            obs = flat(ts.observation)
        a = act(obs)
        ts = env.step(a)
        nxt = flat(ts.observation)
        replay.add(obs, a, ts.reward, ts.discount, nxt)
        obs = nxt
    return steps / (time.perf_counter() - t)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--obs-dim", type=int, default=5, help="5 = flex_reacher with angles")
    p.add_argument("--act-dim", type=int, default=1)
    p.add_argument("--ks", type=lambda s: [int(x) for x in s.split(",")], default=[1, 10, 50])
    p.add_argument("--updates", type=int, default=500, help="updates per round and variant")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--e2e-steps", type=int, default=5000)
    p.add_argument("--e2e-k", type=int, default=50)
    p.add_argument("--skip-e2e", action="store_true")
    p.add_argument("--preset", default="paper", choices=sorted(PRESETS),
                   help="our update's settings (paper: the actor steps against the critic before its update)")
    args = p.parse_args(argv)
    cfg = make_config(args.preset, suite="flexsuite", domain="flex_reacher", task="stay")
    report = {"preset": args.preset,
              "machine": f"{platform.node()} {os.cpu_count()} CPUs, {platform.processor() or platform.machine()}",
              "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "jax": jax.__version__,
              "load_avg_before": os.getloadavg(), "obs_dim": args.obs_dim, "act_dim": args.act_dim,
              "updates": bench_updates(args.obs_dim, args.act_dim, args.ks, args.updates, args.rounds, cfg)}
    if not args.skip_e2e:
        ours = report["updates"].get(f"ours_k{args.e2e_k}")  # None when --ks leaves out --e2e-k
        report["env_act_replay_only_steps_per_s"] = env_only_rate()
        for overlap in (False, True):
            e2e = bench_end_to_end(args.e2e_steps, args.e2e_k, overlap=overlap, preset=args.preset)
            if ours:
                e2e["ratio_to_pure_update_rate"] = e2e["median_train_steps_per_s"] / ours["median_updates_per_s"]
                e2e["cpu_ratio_to_pure_update_rate"] = (e2e["median_train_steps_per_cpu_s"]
                                                        / ours["median_updates_per_cpu_s"])
            report[f"end_to_end{'_overlap' if overlap else ''}"] = e2e
    report["load_avg_after"] = os.getloadavg()
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()

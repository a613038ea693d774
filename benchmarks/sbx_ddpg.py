"""flexsuite-train against sbx's DDPG (Stable-Baselines3 in JAX) on one task, with the same settings, on the same
machine, alternated in one run: training steps/s and the final policy's return.

Runs in an environment where sbx is installed (PyTorch comes with Stable-Baselines3, and stays out of every
extra of flexsuite), e.g.::

    python3.11 -m venv /tmp/sbxenv && /tmp/sbxenv/bin/pip install torch sbx-rl shimmy stable-baselines3 \\
        && /tmp/sbxenv/bin/pip install -e .
    nice /tmp/sbxenv/bin/python -m benchmarks.sbx_ddpg --steps 20000 --alternations 2 --out logs/sbx_ddpg.json

Each run is its own process (a fresh JAX), one after another in the order flexsuite-train, sbx with one update
per step, sbx with ``train_freq=gradient_steps=50`` (the update schedule of flexsuite-train's
``update_every=50``), repeated ``--alternations`` times, so the machine's load hits every variant alike.

Common settings: flex_reacher/reach at level 4 with the "angles" sensors; actor and critic 400-300; batch 64;
actor learning rate 1e-4, critic 1e-3 (Adam); discount 0.99; soft target rate 0.005; Gaussian exploration
noise of standard deviation 0.1; 1000 uniform random steps before learning; a 1e6 replay buffer; no
evaluation during training. flexsuite-train runs ``--preset modern`` (Gaussian noise, the actor's gradient
through the just-updated critic, as Stable-Baselines3 does). sbx builds its environment from the Gymnasium id
string (``sbx.DDPG("MlpPolicy", "flexsuite/FlexReacherReach-v0")``), the path that needs rendering errors at
``render()`` rather than at ``make()``. What still differs: flexsuite's critic takes the action at its second
layer (Lillicrap et al.), sbx's at its first; their initialisations differ.

Timing: flexsuite-train's ``train_time_s`` (its training episodes' wall time, no evaluation in it) and the wall
time of sbx's ``model.learn``; both include their JIT compilation. Also per CPU-second (the process's CPU time,
all threads: flexsuite-train's per-episode ``cpu_steps_per_s``, ``time.process_time`` around ``learn``), which
other jobs on shared cores disturb less than the wall time. Final return: the mean undiscounted return of
the final (noise-free) policy over ``--eval-episodes`` episodes on a separately seeded environment.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

from flexsuite import atomic

ENV_ID = "flexsuite/FlexReacherReach-v0"
TASK = dict(domain="flex_reacher", task="reach", flex=4, sensors="angles")
SETTINGS = dict(hidden=(400, 300), batch_size=64, actor_lr=1e-4, critic_lr=1e-3, discount=0.99, tau=0.005,
                noise_sigma=0.1, heatup_steps=1000, replay_size=1_000_000)
EVAL_SEED = 10_000
# variant name -> (train_freq, gradient_steps) for sbx; None for flexsuite-train
VARIANTS = {"flexsuite-train": None, "sbx 1/1": (1, 1), "sbx 50/50": (50, 50)}


def flexsuite_train(steps: int, seed: int, eval_episodes: int) -> dict:
    """One flexsuite-train run in a child process of this Python; its summary.json's speed and return."""
    s = SETTINGS
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        command = [sys.executable, "-c", "from agents.train import main; main()", "--preset", "modern",
                   "--run-dir", str(run_dir), "--no-progress", "--domain", TASK["domain"], "--task", TASK["task"],
                   "--flex", str(TASK["flex"]), "--sensors", TASK["sensors"], "--seed", str(seed),
                   "--steps", str(steps), "--actor-hidden", ",".join(map(str, s["hidden"])),
                   "--critic-hidden", ",".join(map(str, s["hidden"])), "--actor-lr", str(s["actor_lr"]),
                   "--critic-lr", str(s["critic_lr"]), "--batch-size", str(s["batch_size"]),
                   "--discount", str(s["discount"]), "--tau", str(s["tau"]), "--noise", "gaussian",
                   "--gaussian-sigma", str(s["noise_sigma"]), "--heatup-steps", str(s["heatup_steps"]),
                   "--replay-size", str(s["replay_size"]), "--eval-episodes", "0",
                   "--final-eval-episodes", str(eval_episodes), "--checkpoint-every-steps", str(10 * steps)]
        subprocess.run(command, check=True, capture_output=True, text=True)
        summary = json.loads((run_dir / "summary.json").read_text())
        rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    # CPU seconds of the training episodes (all threads), from each episode's length and CPU rate
    cpu_s = sum(row["length"] / row["cpu_steps_per_s"] for row in rows if row["kind"] == "train")
    cpu_steps = sum(row["length"] for row in rows if row["kind"] == "train")
    return {"train_s": summary["train_time_s"], "steps": summary["steps"], "updates": summary["updates"],
            "cpu_steps_per_s": round(cpu_steps / cpu_s, 1), "final_return": summary["final_eval_return"],
            "success": summary["final_success_rate"]}


def sbx_run(steps: int, seed: int, eval_episodes: int, train_freq: int, gradient_steps: int) -> dict:
    """One sbx DDPG run in this process (call it in a child process: `main` does)."""
    import gymnasium
    import numpy as np
    import sbx
    from stable_baselines3.common.noise import NormalActionNoise

    import flexsuite.gym  # noqa: F401  (registers the ids)

    s = SETTINGS
    model = sbx.DDPG("MlpPolicy", ENV_ID, learning_rate=s["actor_lr"], qf_learning_rate=s["critic_lr"],
                     buffer_size=s["replay_size"], learning_starts=s["heatup_steps"], batch_size=s["batch_size"],
                     tau=s["tau"], gamma=s["discount"], train_freq=train_freq, gradient_steps=gradient_steps,
                     action_noise=NormalActionNoise(np.zeros(1), s["noise_sigma"] * np.ones(1)),
                     policy_kwargs=dict(net_arch=list(s["hidden"])), seed=seed)
    start, cpu_start = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=steps)
    train_s, cpu_s = time.perf_counter() - start, time.process_time() - cpu_start
    env = gymnasium.make(ENV_ID)
    returns, successes = [], []
    for episode in range(eval_episodes):
        observation, _ = env.reset(seed=EVAL_SEED if episode == 0 else None)
        total, done, info = 0.0, False, {}
        while not done:
            action, _ = model.predict(observation, deterministic=True)
            observation, reward, terminated, truncated, info = env.step(action)
            total += reward
            done = terminated or truncated
        returns.append(total)
        successes.append(bool(info.get("is_success")))
    return {"train_s": round(train_s, 1), "steps": steps, "updates": int(model._n_updates),
            "cpu_steps_per_s": round(steps / cpu_s, 1), "final_return": float(np.mean(returns)),
            "success": float(np.mean(successes))}


def cpu_name() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo), else the platform's word for it."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def one(variant: str, steps: int, seed: int, eval_episodes: int) -> dict:
    """One run of `variant`, in a child process."""
    if VARIANTS[variant] is None:
        result = flexsuite_train(steps, seed, eval_episodes)
    else:
        command = [sys.executable, "-m", "benchmarks.sbx_ddpg", "--child", variant, "--steps", str(steps),
                   "--seed", str(seed), "--eval-episodes", str(eval_episodes)]
        done = subprocess.run(command, check=True, capture_output=True, text=True)
        result = json.loads(done.stdout.strip().splitlines()[-1])
    return {"variant": variant, "seed": seed, **result, "steps_per_s": round(result["steps"] / result["train_s"], 1)}


def table(runs: list[dict]) -> str:
    """The runs as a markdown table, each sbx run's speed also as a ratio to the flexsuite-train run of its
    alternation (measured minutes apart in the same run of this benchmark)."""
    lines = ["| alternation | variant | steps/s | flexsuite-train / this (speed) | steps per CPU-second | "
             "flexsuite-train / this (per CPU-second) | updates | final return | success |",
             "|---|---|---|---|---|---|---|---|---|"]
    for run in runs:
        base = next(r for r in runs if r["alternation"] == run["alternation"] and r["variant"] == "flexsuite-train")
        ratio = base["steps_per_s"] / run["steps_per_s"]
        cpu_ratio = base["cpu_steps_per_s"] / run["cpu_steps_per_s"]
        lines.append(f"| {run['alternation']} | {run['variant']} | {run['steps_per_s']:,.0f} | {ratio:.2f} | "
                     f"{run['cpu_steps_per_s']:,.0f} | {cpu_ratio:.2f} | {run['updates']:,} | "
                     f"{run['final_return']:.1f} | {run['success']:.0%} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="training steps per run (default 20000)")
    parser.add_argument("--alternations", type=int, default=2, help="rounds of the three variants (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first round; round i uses seed + i")
    parser.add_argument("--eval-episodes", type=int, default=10, help="episodes of the final evaluation")
    parser.add_argument("--out", type=Path, help="also write the runs as JSON here")
    parser.add_argument("--child", choices=[v for v, schedule in VARIANTS.items() if schedule], help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(sbx_run(args.steps, args.seed, args.eval_episodes, *VARIANTS[args.child])))
        return
    started = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    print(f"# {cpu_name()}, {os.cpu_count()} CPUs, {started}, steps={args.steps}, "
          f"alternations={args.alternations}", flush=True)
    runs = []
    for alternation in range(args.alternations):
        for variant in VARIANTS:
            run = {"alternation": alternation, **one(variant, args.steps, args.seed + alternation,
                                                      args.eval_episodes)}
            runs.append(run)
            print(json.dumps(run), flush=True)
    print(table(runs))
    if args.out:
        atomic.write_text(args.out, json.dumps({"started": started, "args": {k: str(v) for k, v in vars(args).items()},
                                                "runs": runs}, indent=1))


if __name__ == "__main__":
    main()

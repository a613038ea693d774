"""Makes the screenshots in docs/recording.md: records a short demo and photographs rerun's own viewer, run
headless (`rerun.experimental.ViewerClient.spawn(headless=True)` + `save_screenshot`).

Needs a Vulkan adapter; on a machine with no GPU, Mesa's software rasteriser lavapipe does
(`apt-get install -y mesa-vulkan-drivers`). Run from the repository root:

    MUJOCO_GL=disable .venv/bin/python docs/recording_screenshot.py [--out docs/images] [--port 9877]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np
from rerun.experimental import ViewerClient

from flexsuite import suite
from flexsuite.recording import record_episodes


def swing_to_goal(env, gain=4.0, damping=0.4):
    """A PD controller on the base angle towards the goal's bearing (uses diagnostics: a demo, not a learner)."""

    def policy(observation):
        d = env.task.diagnostics(env.physics)
        goal = d["goal_position"] - d["base_position"]
        cos, sin = observation["arm/base_angle"]
        error = math.remainder(math.atan2(goal[1], goal[0]) - math.atan2(sin, cos), 2 * math.pi)
        return np.clip([gain * error - damping * observation["arm/base_velocity"][0]], -1.0, 1.0)

    return policy


def shoot(rrd: Path, png: Path, step: int, port: int) -> None:
    """Opens `rrd` in a headless viewer at `step` and saves a 1920x1080 screenshot, shrunk to a 1440x810
    128-colour PNG (Pillow) so the docs stay small."""
    viewer = ViewerClient.spawn(headless=True, port=port, executable_path=str(Path(sys.executable).with_name("rerun")),
                                hide_welcome_screen=True)
    raw = rrd.with_suffix(".png")
    try:
        viewer.open(str(rrd))
        time.sleep(3)  # the software rasteriser is slow to paint the first frames
        viewer.set_time("step", sequence=step, play_state="paused")
        time.sleep(2)
        viewer.save_screenshot(str(raw.resolve()))
    finally:
        viewer.quit()
    from PIL import Image

    image = Image.open(raw).convert("RGB").resize((1440, 810), Image.LANCZOS)
    image.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("docs/images"))
    p.add_argument("--port", type=int, default=9877)
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        reacher = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=8, sensors="both", random=2))
        rrd = Path(tmp) / "stay.rrd"
        record_episodes(reacher, swing_to_goal(reacher), rrd, episodes=2,
                        metadata={"task": "flex_reacher/stay", "seed": 2, "policy": "PD demo", "checkpoint": "none"})
        shoot(rrd, args.out / "recording_stay_flex8.png", step=24, port=args.port)
        if suite.TASKS_BY_DOMAIN.get("flex_ant"):
            ant = suite.load("flex_ant", "walk", task_kwargs=dict(flex=6, sensors="angles", random=0))
            rrd = Path(tmp) / "ant.rrd"
            record_episodes(ant, None, rrd, episodes=1, metadata={"task": "flex_ant/walk", "seed": 0})
            shoot(rrd, args.out / "recording_ant_flex6.png", step=120, port=args.port)
    print(f"wrote screenshots to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

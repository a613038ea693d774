"""The task pictures (`flexsuite.measure.pictures`, Fig. 1 A-D): rendered where MuJoCo can render (a subprocess
with ``MUJOCO_GL=egl``; skipped with the reason where it cannot), refused with the reason where it cannot, and
the committed PNGs those of `PICTURES`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

from flexsuite.measure import pictures
from tests.helpers.rendering import run_with_egl

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "images" / "tasks"

# Renders the reach and throw pictures and counts the pixels of what they must show: the arm's orange and blue
# halves (`flexsuite.entities.arm.SEGMENT_COLOURS`), the reacher's green goal, the thrower's yellow puck.
RENDER_SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    from flexsuite._gl import rendering_status
    status = rendering_status()
    if not status.available:
        print(status.problem)
        sys.exit(77)  # tests.helpers.rendering.CANNOT_RENDER
    from flexsuite.measure import pictures
    out = {}
    for picture in (pictures.PICTURES[0], pictures.PICTURES[2]):
        frame = pictures.render(picture).astype(int)
        r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
        out[picture.task] = dict(
            shape=list(frame.shape), dtype=str(pictures.render(picture).dtype),
            orange=int(((r > g + 40) & (g > b + 30)).sum()), blue=int(((b > r + 80) & (g > r + 50)).sum()),
            green=int(((g > r + 30) & (g > b + 10)).sum()), yellow=int(((r > 200) & (g > 200) & (b < 80)).sum()),
            same=bool((pictures.render(picture) == frame).all()))
    print(json.dumps(out))
""")


def test_the_pictures_show_the_arm_the_goal_and_the_puck_where_rendering_works():
    found = json.loads(run_with_egl(RENDER_SCRIPT).stdout.splitlines()[-1])
    for task, counts in found.items():
        assert counts["shape"] == [pictures.HEIGHT, pictures.WIDTH, 3] and counts["dtype"] == "uint8", task
        assert counts["same"], f"{task}: a second render of the same picture differs"
        assert counts["orange"] > 200 and counts["blue"] > 200, (task, counts)  # both halves of the arm
    assert found["reach"]["green"] > 500 and found["reach"]["yellow"] == 0  # the goal, no puck
    assert found["throw"]["yellow"] > 100  # the puck


def test_without_a_renderer_the_command_says_why_and_writes_nothing(tmp_path):
    # a fresh process with MUJOCO_GL=disable, whatever this one was started with (a user's MUJOCO_GL=egl renders)
    env = {**os.environ, "MUJOCO_GL": "disable", "PYTHONPATH": str(ROOT)}
    script = ("from flexsuite.measure import pictures\n"
              "try:\n    pictures.render(pictures.PICTURES[0])\n"
              "except RuntimeError as e:\n    print('refused:', e)\n")
    refused = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, cwd=ROOT,
                             timeout=300)
    assert refused.returncode == 0 and "refused:" in refused.stdout and "MUJOCO_GL=egl" in refused.stdout
    done = subprocess.run([sys.executable, "-m", "flexsuite.measure.pictures", "--out", str(tmp_path / "out")],
                          env=env, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 2 and "MUJOCO_GL=egl" in done.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_the_committed_pictures_are_those_of_the_list_and_the_readme_shows_the_strip():
    import matplotlib.image

    names = sorted(p.name for p in IMAGES.glob("*.png"))
    assert names == sorted([p.file for p in pictures.PICTURES] + [pictures.STRIP])
    for picture in pictures.PICTURES:
        frame = matplotlib.image.imread(IMAGES / picture.file)
        assert frame.shape[:2] == (pictures.HEIGHT, pictures.WIDTH) and np.ptp(frame) > 0.3
    readme = (ROOT / "README.md").read_text()
    assert readme.index(f"docs/images/tasks/{pictures.STRIP}") < readme.index("```bash")

"""Pictures of the four tasks (the paper's Fig. 1 A-D): one rendered MuJoCo frame of each, mid-episode under its
scripted reference policy at the floppiest level, so the bend shows.

    MUJOCO_GL=egl python -m flexsuite.measure.pictures --out docs/images/tasks      # four PNGs and a strip

Needs a MuJoCo rendering backend (`flexsuite._gl.rendering_status`; ``MUJOCO_GL=egl`` renders without a
display); without one it stops with the reason and writes nothing. Each `Picture` says which task, level, seed,
policy and control step its frame shows and where the camera looks from (`Shot`: the task's own recording
camera, `FlexTask.camera`, as MuJoCo's free camera). The frames are deterministic for a given MuJoCo build and
renderer, not across renderers, so the test compares what a frame shows (the arm's, puck's and goal's colours
in it), never its pixels.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from flexsuite import atomic

HEIGHT, WIDTH = 360, 480  # pixels of each frame


@dataclasses.dataclass(frozen=True)
class Picture:
    """One task's frame: `policy` (a `flexsuite.measure.baselines` reference of the task) from `suite.load(domain,
    task, flex=level, random=seed)`'s first step to control step `step`, then rendered; `label` the panel's
    letter and title; `distance` scales the camera's distance from its target (1: the task's own camera)."""

    domain: str
    task: str
    level: int
    seed: int
    policy: str
    step: int
    label: str
    distance: float = 1.0

    @property
    def file(self) -> str:
        return f"{self.domain}-{self.task}.png"


PICTURES: tuple[Picture, ...] = (
    Picture("flex_reacher", "reach", 8, 1, "pd", 12, "A: flex_reacher/reach"),
    Picture("flex_reacher", "stay", 8, 2, "pd", 20, "B: flex_reacher/stay"),
    Picture("flex_thrower", "throw", 8, 0, "aimed_throw", 131, "C: flex_thrower/throw", distance=1.25),
    Picture("flex_ant", "walk", 8, 0, "trot", 60, "D: flex_ant/walk"),
)
STRIP = "tasks.png"  # the four frames side by side, with their labels


def free_camera(position: np.ndarray, target: np.ndarray, distance_scale: float = 1.0):
    """A `mujoco.MjvCamera` (free) at `position` looking at `target` (world metres), its distance scaled."""
    import mujoco

    offset = np.asarray(position, float) - np.asarray(target, float)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = target
    camera.distance = float(np.linalg.norm(offset)) * distance_scale
    camera.azimuth = math.degrees(math.atan2(offset[1], offset[0])) + 180.0
    camera.elevation = -math.degrees(math.atan2(offset[2], math.hypot(offset[0], offset[1])))
    return camera


def render(picture: Picture, height: int = HEIGHT, width: int = WIDTH) -> np.ndarray:
    """The frame of `picture`: uint8, shape (height, width, 3).

    Raises:
      RuntimeError: this process cannot render (`flexsuite._gl.rendering_status().problem` says why and how).
    """
    import mujoco

    from flexsuite import suite
    from flexsuite._gl import rendering_status
    from flexsuite.measure import baselines

    rendering_status().require()
    env = suite.load(picture.domain, picture.task, task_kwargs=dict(flex=picture.level, random=picture.seed))
    policy = baselines.registry()[picture.domain, picture.task].policies[picture.policy](env, picture.level,
                                                                                       picture.seed)
    timestep = env.reset()
    for _ in range(picture.step):
        timestep = env.step(policy(timestep))
    view = env.task.camera(env.physics)
    camera = free_camera(view.position, view.look_target, picture.distance)
    physics = env.physics
    with mujoco.Renderer(physics.model.ptr, height, width) as renderer:
        renderer.update_scene(physics.data.ptr, camera)
        return renderer.render().copy()


def write_pictures(folder: Path | str, pictures: Sequence[Picture] = PICTURES) -> list[Path]:
    """Renders `pictures` into `folder` (one PNG each, `Picture.file`) and the strip of them all (`STRIP`,
    labelled); the paths written, the strip last."""
    import matplotlib.image

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    frames, written = [], []
    for picture in pictures:
        frame = render(picture)
        frames.append(frame)
        with atomic.replacing(folder / picture.file) as f:
            matplotlib.image.imsave(f, frame, format="png")
        written.append(folder / picture.file)
    written.append(_strip(frames, [p.label for p in pictures], folder / STRIP))
    return written


def _strip(frames: Sequence[np.ndarray], labels: Sequence[str], path: Path) -> Path:
    """The frames side by side, each titled with its label (matplotlib, no axes), written to `path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(frames), figsize=(2.6 * len(frames), 2.3), squeeze=False)
    for ax, frame, label in zip(axes[0], frames, labels, strict=True):
        ax.imshow(frame)
        ax.set_title(label, fontsize=9, loc="left")
        ax.axis("off")
    fig.tight_layout(pad=0.3)
    atomic.savefig(fig, path, dpi=150)
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m flexsuite.measure.pictures", description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/images/tasks"), help="the folder of the PNGs")
    args = parser.parse_args(argv)
    try:
        for path in write_pictures(args.out):
            print(path)
    except RuntimeError as error:
        parser.error(str(error))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The paper's Fig. 4 layout from `analysis.mi_cli` rows.

Top row: information about the end-effector position, bottom row: about the reward, one column per robot
in the rows (in their order); x axis the flexibility level, one colour per sensor set. On the left axis
(solid, filled, with intervals): KSG corrected and ASH null-corrected estimates, the numbers to quote. On the
right axis (dotted, hollow): the raw paper-style ASH number, which in many dimensions is mostly bias and must
not be compared across sensor sets of different dimension.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from flexsuite import atomic
from flexsuite.sensors import SENSOR_SETS


def colour(sensors: str) -> str | None:
    """A sensor set's colour, the same in every figure: matplotlib's cycle colour of its place in
    `SENSOR_SETS` (angles C0 blue, imu C1 orange, both C2 green); None (the next in the cycle) for others."""
    return f"C{SENSOR_SETS.index(sensors)}" if sensors in SENSOR_SETS else None


def title(robot: str) -> str:
    """A robot's column title: its domain name without the ``flex_`` prefix, capitalised (flex_ant -> Ant)."""
    return robot.removeprefix("flex_").capitalize()


def _series(rows, robot, target, sensors, label, field):
    pts = sorted((r["level"], r[field], r["ci_low"], r["ci_high"]) for r in rows
                 if (r["robot"], r["target"], r["sensors"], r["label"]) == (robot, target, sensors, label))
    if not pts:
        return None
    a = np.array(pts, dtype=float)
    return a[:, 0], a[:, 1], a[:, 2], a[:, 3]


def plot_fig4(rows: Sequence[dict[str, object]], path: str | None = None):
    """Draws the figure and returns it (a `matplotlib.figure.Figure`); writes it to ``path`` if given (format
    from the extension).

    Layout: axes ``[row * n_robots + column]`` are the panels (row 0 end-effector, row 1 reward), each with
    its right-hand twin after them; per panel one errorbar series per sensor set and corrected estimator, one
    dotted raw-ASH line per sensor set on the twin; one figure legend with the first panel's series.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robots = list(dict.fromkeys(r["robot"] for r in rows))
    sensor_sets = list(dict.fromkeys(r["sensors"] for r in rows))
    labels = list(dict.fromkeys(r["label"] for r in rows))
    ksg = [lab for lab in labels if lab.startswith("ksg")]
    ash = [lab for lab in labels if lab.startswith("ash")]
    fig, axes = plt.subplots(2, len(robots), figsize=(max(6.0, 5.2 * len(robots)), 8.5), squeeze=False)
    handles, names = [], []
    letters = "ABCDEFGHIJ"
    for j, robot in enumerate(robots):
        for i, target in enumerate(("end_effector", "reward")):
            ax = axes[i, j]
            twin = ax.twinx()
            for s in sensor_sets:
                c = colour(s)
                for lab, style, marker in ((ksg[0] if ksg else None, "-", "o"), (ash[0] if ash else None, "--", "s")):
                    if lab is None:
                        continue
                    ser = _series(rows, robot, target, s, lab, "corrected")
                    if ser is None:
                        continue
                    lv, v, lo, hi = ser
                    err = np.vstack([v - lo, hi - v]) if np.all(np.isfinite(lo)) else None
                    ax.errorbar(lv, v, yerr=err, color=c, ls=style, marker=marker, capsize=3,
                                label=f"{s}: {lab} corrected")
                if ash:
                    ser = _series(rows, robot, target, s, ash[0], "estimate")
                    if ser is not None:
                        twin.plot(ser[0], ser[1], color=c, ls=":", marker="^", mfc="none", alpha=0.8,
                                  label=f"{s}: {ash[0]} raw (paper)")
            ax.axhline(0, color="0.7", lw=0.8)
            what = "end-effector position" if target == "end_effector" else "reward"
            ax.set_title(f"{letters[i * len(robots) + j]}  {title(robot)}: I(obs; {what})")
            ax.set_xlabel("flexibility level")
            ax.set_ylabel("corrected MI (bits)")
            twin.set_ylabel("raw binned MI (bits, paper-style)", color="0.4")
            levels = sorted({r["level"] for r in rows if r["robot"] == robot})
            ax.set_xticks(levels)
            if i == 0 and j == 0:
                h1, l1 = ax.get_legend_handles_labels()
                h2, l2 = twin.get_legend_handles_labels()
                handles, names = h1 + h2, l1 + l2
    fig.suptitle("Random-policy information by sensor set\nleft axis: KSG corrected (solid), ASH null-corrected "
                 "(dashed), 95% intervals\nright axis: raw ASH as in the paper (dotted)", fontsize=9)
    fig.legend(handles, names, loc="lower center", ncol=3, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 0.94))
    if path is not None:
        atomic.savefig(fig, path, dpi=110)
    plt.close(fig)  # out of pyplot's figure list; the returned Figure stays usable
    return fig

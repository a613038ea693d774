"""The Fig. 4 layout draws any robots x levels x sensor sets, with or without intervals."""

from __future__ import annotations

import math

from analysis.mi_figure import plot_fig4


def test_fig4_with_three_robots_and_missing_intervals(tmp_path):
    rows = []
    for robot in ("flex_reacher", "flex_thrower", "flex_ant"):
        for level in (0, 4, 8):
            for sensors in ("angles", "imu", "both"):
                for target in ("end_effector", "reward"):
                    for label, est in (("ash50x7", 7.0), ("ksg3", 0.5)):
                        ci = math.nan if robot == "flex_ant" else 0.1
                        rows.append(dict(robot=robot, level=level, sensors=sensors, target=target, label=label,
                                         estimate=est + level / 10, corrected=est / 10, ci_low=est / 10 - ci,
                                         ci_high=est / 10 + ci))
    path = tmp_path / "fig.png"
    plot_fig4(rows, str(path))
    assert path.stat().st_size > 20_000

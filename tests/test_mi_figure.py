"""The Fig. 4 layout draws any robots x levels x sensor sets, with or without intervals: the returned Figure's
panels, series, data, error bars, labels and legend are checked, and the file is written."""

from __future__ import annotations

import math

import numpy as np

from analysis.figure import plot_fig4

ROBOTS = ("flex_reacher", "flex_thrower", "flex_ant")
LEVELS = (0, 4, 8)
SENSORS = ("angles", "imu", "both")
LABELS = (("ash50x7", 7.0), ("ksg3", 0.5))


def _rows():
    rows = []
    for robot in ROBOTS:
        for level in LEVELS:
            for sensors in SENSORS:
                for target in ("end_effector", "reward"):
                    for label, est in LABELS:
                        ci = math.nan if robot == "flex_ant" else 0.1
                        rows.append(dict(robot=robot, level=level, sensors=sensors, target=target, label=label,
                                         estimate=est + level / 10, corrected=est / 10, ci_low=est / 10 - ci,
                                         ci_high=est / 10 + ci))
    return rows


def test_fig4_with_three_robots_and_missing_intervals(tmp_path):
    path = tmp_path / "fig.png"
    fig = plot_fig4(_rows(), str(path))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    panels, twins = fig.axes[:6], fig.axes[6:]
    assert len(fig.axes) == 12 and len(twins) == 6
    titles = [ax.get_title() for ax in panels]
    assert titles == ["A  Reacher: I(obs; end-effector position)", "B  Thrower: I(obs; end-effector position)",
                      "C  Ant: I(obs; end-effector position)", "D  Reacher: I(obs; reward)",
                      "E  Thrower: I(obs; reward)", "F  Ant: I(obs; reward)"]
    for k, (ax, twin) in enumerate(zip(panels, twins, strict=True)):
        assert ax.get_xlabel() == "flexibility level" and ax.get_ylabel() == "corrected MI (bits)"
        assert twin.get_ylabel() == "raw binned MI (bits, paper-style)"
        np.testing.assert_array_equal(ax.get_xticks(), LEVELS)
        # one errorbar series per sensor set and corrected estimator, in sensor-set order, ksg first
        series = ax.containers
        assert [c.get_label() for c in series] == [f"{s}: {lab} corrected" for s in SENSORS
                                                   for lab in ("ksg3", "ash50x7")]
        for c in series:
            x, y = c.lines[0].get_data()
            np.testing.assert_array_equal(x, LEVELS)
            np.testing.assert_allclose(y, 0.05 if "ksg3" in c.get_label() else 0.7)
            if k % 3 == 2:  # the ant's rows have no interval: no error bars
                assert not c.has_yerr
            else:
                low, high = (line.get_ydata() for line in c.lines[1])
                np.testing.assert_allclose(low, y - 0.1)
                np.testing.assert_allclose(high, y + 0.1)
        # the raw paper-style ASH number, dotted, on the right axis, one line per sensor set
        raw = twin.get_lines()
        assert [line.get_label() for line in raw] == [f"{s}: ash50x7 raw (paper)" for s in SENSORS]
        for line in raw:
            assert line.get_linestyle() == ":"
            np.testing.assert_allclose(line.get_ydata(), [7.0 + level / 10 for level in LEVELS])
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == (
        [f"{s}: {lab} corrected" for s in SENSORS for lab in ("ksg3", "ash50x7")]
        + [f"{s}: ash50x7 raw (paper)" for s in SENSORS])


def test_fig4_draws_one_column_per_robot_and_only_the_estimators_present():
    rows = [r for r in _rows() if r["robot"] == "flex_reacher" and r["label"] == "ksg3" and r["sensors"] != "imu"]
    fig = plot_fig4(rows)
    panels, twins = fig.axes[:2], fig.axes[2:]
    assert len(fig.axes) == 4
    assert [ax.get_title() for ax in panels] == ["A  Reacher: I(obs; end-effector position)",
                                                 "B  Reacher: I(obs; reward)"]
    for ax, twin in zip(panels, twins, strict=True):
        assert [c.get_label() for c in ax.containers] == ["angles: ksg3 corrected", "both: ksg3 corrected"]
        assert twin.get_lines() == []


def test_columns_titles_and_colours_come_from_the_rows():
    """Any robot in the rows gets a column titled by its domain name; a sensor set keeps its colour when the
    others are absent."""
    rows = [dict(r, robot="flex_newbot") for r in _rows() if r["robot"] == "flex_ant" and r["sensors"] != "angles"]
    fig = plot_fig4(rows)
    assert [ax.get_title() for ax in fig.axes[:2]] == ["A  Newbot: I(obs; end-effector position)",
                                                       "B  Newbot: I(obs; reward)"]
    imu, both = (c.lines[0].get_color() for c in fig.axes[0].containers[::2])
    assert (imu, both) == ("C1", "C2")  # imu orange and both green, as in the full figure


def test_fig4_draws_the_decoder_bound_beside_the_estimates_dash_dotted():
    rows = [r for r in _rows() if r["robot"] == "flex_reacher"]
    rows += [{**r, "label": "bound_mlp", "corrected": 0.3, "estimate": 0.3, "ci_low": 0.2, "ci_high": 0.4}
             for r in rows if r["label"] == "ksg3"]
    fig = plot_fig4(rows)
    for ax in fig.axes[:2]:
        labels = [c.get_label() for c in ax.containers]
        assert labels == [f"{s}: {lab} corrected" for s in SENSORS for lab in ("ksg3", "ash50x7", "bound_mlp")]
        bound = [c for c in ax.containers if "bound_mlp" in c.get_label()]
        assert all(c.lines[0].get_linestyle() == "-." for c in bound)
        np.testing.assert_allclose(bound[0].lines[0].get_ydata(), 0.3)

"""The information analysis as a library call: `analysis.mi.MISpec` (checked fields, errors naming the valid
choices), `analysis.mi.analyse`, and ``flexsuite-mi`` as a thin shell over them (the same files)."""

from __future__ import annotations

import csv

import pytest

from analysis import mi, mi_cli
from analysis.mi.spec import FIELDS, SpecError, plan
from flexsuite.tasks.base import EPISODE_STEPS

# a small analysis: two sensor sets, every estimator, few resamples
SMALL = dict(robots=("flex_reacher",), levels=(0, 3), sensors=("angles", "both"), samples=400, bins=(10,),
             nreps=(1,), null=2, boot=2, ksg_samples=300, ksg_null=1, ksg_boot=2, decoder="knn", decoder_folds=2,
             decoder_boot=2, envs=2)
SMALL_ARGV = ["--robot", "flex_reacher", "--flex", "0,3", "--sensors", "angles", "both", "--samples", "400",
              "--bins", "10", "--nreps", "1", "--null", "2", "--boot", "2", "--ksg-samples", "300", "--ksg-null", "1",
              "--ksg-boot", "2", "--decoder", "knn", "--decoder-folds", "2", "--decoder-boot", "2", "--envs", "2",
              "--quiet"]


def _spec_of(argv):
    return mi_cli.spec_from_args(mi_cli.build_parser().parse_args(argv))


def _rows(path) -> list[dict]:
    with open(path) as f:  # every column but the seconds each estimate took
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(f)]


def test_the_cli_and_the_library_call_write_the_same_files(tmp_path):
    assert _spec_of(SMALL_ARGV) == mi.MISpec(**SMALL)  # the flags make the spec of the same fields
    assert mi_cli.main([*SMALL_ARGV, "--out", str(tmp_path / "cli")]) == 0
    rows = mi.analyse(mi.MISpec(**SMALL))
    written = mi.write_outputs(rows, ("flex_reacher",), tmp_path / "library")
    assert [p.rsplit("/", 1)[1] for p in written] == ["mi_reacher.csv", "mi_reacher.md", "mi_reacher.png"]
    assert sorted(p.name for p in (tmp_path / "cli").iterdir()) == ["mi_reacher.csv", "mi_reacher.md",
                                                                    "mi_reacher.png"]
    assert len(rows) == 2 * 2 * 2 * 3  # levels x sensor sets x targets x (ash10x3, ksg3, bound_knn)
    assert _rows(tmp_path / "cli" / "mi_reacher.csv") == _rows(tmp_path / "library" / "mi_reacher.csv")
    for name in ("mi_reacher.md", "mi_reacher.png"):
        assert (tmp_path / "cli" / name).read_bytes() == (tmp_path / "library" / name).read_bytes()


def test_estimators_left_out_leave_their_rows_out():
    spec = mi.MISpec(**{**SMALL, "levels": (3,), "sensors": ("angles",), "estimators": ("ksg",)})
    rows = mi.analyse(spec)
    assert [(r["target"], r["label"]) for r in rows] == [("end_effector", "ksg3"), ("reward", "ksg3")]
    assert _spec_of(["--no-ksg", "--decoder", "none"]).estimators == ("ash",)


@pytest.mark.parametrize(("fields", "message"), [
    (dict(sensors=("angles", "gps")), "sensors: 'gps' is not valid; valid: angles, imu, both"),
    (dict(levels=(0, 9)), "levels: 9 is not valid; valid: 0, 1, 2, 3, 4, 5, 6, 7, 8"),
    (dict(levels=(4, 4)), "levels: [4, 4] names a choice twice"),
    (dict(robots=("flex_crane",)), "robots: 'flex_crane' is not valid; valid: flex_reacher, flex_thrower, flex_ant"),
    (dict(estimators=("ash", "forest")), "estimators: 'forest' is not valid; valid: ash, ksg, decoder"),
    (dict(estimators=()), "estimators: is empty; valid: ash, ksg, decoder"),
    (dict(decoder="forest"), "decoder: 'forest' is not valid; valid: mlp, knn"),
    (dict(collector="gym"), "collector: 'gym' is not valid; valid: batched, dm_env"),
    (dict(samples=0), "samples: must be an integer >= 1; got 0"),
    (dict(bins=(50, 1)), "bins: must be an integer >= 2; got 1"),
    (dict(seed=-1), "seed: must be an integer in [0, 4294967287]"),
    (dict(levels=4), "levels: must be a sequence (a tuple or list), got 4"),
])
def test_a_bad_field_is_refused_when_the_spec_is_made_naming_the_valid_choices(fields, message):
    with pytest.raises(SpecError) as e:
        mi.MISpec(**fields)
    assert message in str(e.value) and e.value.field == message.split(":")[0]


@pytest.mark.parametrize(("fields", "message"), [
    (dict(task="bogus"), "task: 'bogus' is not a task of flex_reacher; valid: reach, stay"),
    (dict(samples=EPISODE_STEPS), "null=20 boot=20 ksg_null=3 ksg_boot=6 need at least 2 episodes: give "
                                  "samples=201 or more, or null=0 boot=0 ksg_null=0 ksg_boot=0"),
    (dict(samples=600), "decoder_folds: 5 folds of whole episodes need at least as many episodes; samples gives 3: "
                        "give fewer folds, more samples or estimators without 'decoder'"),
    (dict(position="elbow"), "position: 'elbow' is not a position of flex_reacher; valid: base_position"),
    (dict(rollouts=("r.npz",), levels=(0,)), "rollouts: the files give the robots, tasks and levels; drop levels"),
])
def test_the_checks_between_fields_name_the_spec_fields(fields, message, monkeypatch):
    monkeypatch.setattr(mi.pipeline, "datasets", lambda *a, **k: pytest.fail("work started"))
    with pytest.raises(SpecError) as e:
        mi.analyse(mi.MISpec(**fields))
    assert message in str(e.value)


def test_a_plan_fills_in_the_default_robot_and_levels():
    checked = plan(mi.MISpec(), say=FIELDS)
    assert (checked.robots, checked.levels) == (("flex_reacher",), (0, 4, 8))
    assert plan(mi.MISpec(levels=(8, 2))).levels == (8, 2)  # the order given


def test_the_levels_flag_is_refused_naming_flex(capsys):
    with pytest.raises(SystemExit) as e:
        mi_cli.main(["--levels", "0", "4", "8"])
    err = capsys.readouterr().err.splitlines()[-1]
    assert e.value.code == 2 and "flexsuite-mi takes the levels as --flex" in err and "--flex 0,4,8" in err
    assert _spec_of(["--flex", "0-2,8"]).levels == (0, 1, 2, 8)  # flexsuite-train's syntax


def test_an_information_jobs_command_line_is_its_spec():
    """`analysis.experiments.information.mi_arguments` (the command in the report) parses into the very spec
    the job analyses (`information_spec`)."""
    from analysis.experiments.definitions import SCALES
    from analysis.experiments.information import information_spec, mi_arguments

    size = SCALES["laptop"].information
    for robot, task in (("flex_reacher", "stay"), ("flex_ant", "walk")):
        spec = information_spec(robot, task, 4, size, 7)
        assert _spec_of(mi_arguments(robot, task, 4, size, 7)) == spec
        assert spec.ksg_samples == size.for_robot(robot).ksg_samples and spec.levels == (4,)

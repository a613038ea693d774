"""flexsuite-mi and flexsuite-demo check every argument before any work: one ``prog: error: ...`` line naming
the problem and the valid choices, exit 2, no traceback, nothing written."""

from __future__ import annotations

import pytest

from analysis import mi_cli
from flexsuite import demo


def _no_work(*args, **kwargs):
    raise AssertionError("work started before the arguments were checked")


MI_CASES = [  # (arguments, what the error line must say)
    (["--flex", "9"], "argument --flex: unknown flex level 9 (in '9'); valid levels are the integers 0..8"),
    (["--flex", "4,-1"], "argument --flex: unknown flex level -1"),
    (["--flex", "4,4"], "argument --flex: level 4 is given twice"),
    (["--levels", "0", "4", "8"], "argument --levels: flexsuite-mi takes the levels as --flex, in flexsuite-train's "
                                  "syntax: --flex 0-8, --flex 0,4,8"),
    (["--task", "bogus"], "argument --task: 'bogus' is not a task of flex_reacher; valid: reach, stay"),
    (["--robot", "flex_ant", "--task", "stay"], "'stay' is not a task of flex_ant; valid: walk"),
    (["--sensors", "bogus"], "argument --sensors: invalid choice: 'bogus' (choose from 'angles', 'imu', 'both')"),
    (["--bins", "50", "0"], "argument --bins: must be an integer >= 2; got 0"),
    (["--nreps", "-1"], "argument --nreps: must be an integer >= 0"),
    (["--ksg-k", "0"], "argument --ksg-k: must be an integer >= 1; got 0"),
    (["--null", "-1"], "argument --null: must be an integer >= 0; got -1"),
    (["--boot", "x"], "argument --boot: must be an integer >= 0; got 'x'"),
    (["--samples", "0"], "argument --samples: must be an integer >= 1; got 0"),
    (["--samples", "200"], "--null 20 --boot 20 --ksg-null 3 --ksg-boot 6 need at least 2 episodes: give "
                           "--samples 201 or more, or --null 0 --boot 0 --ksg-null 0 --ksg-boot 0"),
    (["--samples", "200", "--null", "0", "--boot", "0", "--no-ksg", "--bins", "300"],
     "200 samples are fewer than --bins 300"),
    (["--samples", "1000000000000"], "1000000000000 samples would need about 4.8e+06 GB of memory (4800 bytes "
                                     "per sample); the limit is 1000000"),
    (["--samples", "400", "--ksg-samples", "3"], "KSG with --ksg-k 3 needs more than 4 samples"),
    (["--seed", "-1"], "argument --seed: must be an integer in [0, 4294967287]"),
    (["--position", "elbow"], "'elbow' is not a position of flex_reacher; valid: base_position, "
                              "pseudo_joint_position, tip_position, rigid_tip_position, goal_position"),
    (["--position", "tip_position[2:1]"], "give KEY or KEY[a:b] with integers 0 <= a < b"),
    (["--samples", "600"], "argument --decoder-folds: 5 folds of whole episodes need at least as many episodes; "
                           "--samples gives 3: give fewer folds, more samples or --decoder none"),
    (["--decoder-folds", "1"], "argument --decoder-folds: must be an integer >= 2; got 1"),
    (["--decoder", "forest"], "argument --decoder: invalid choice: 'forest'"),
]


@pytest.mark.parametrize(("argv", "message"), MI_CASES)
def test_flexsuite_mi_refuses_bad_arguments_before_any_work(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(mi_cli, "run", _no_work)
    monkeypatch.setattr(mi_cli, "datasets", _no_work)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        mi_cli.main([*argv, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert err.splitlines()[-1].startswith("flexsuite-mi: error: ") and message in err.splitlines()[-1]
    assert "Traceback" not in err
    assert not out.exists()


def test_flexsuite_mi_accepts_the_bounds(monkeypatch):
    """The smallest valid values pass the checks (and then the work starts); the largest seed of the dm_env
    collector (level L uses seed + L; the batched collector's bound: tests/test_mi_batched.py)."""
    monkeypatch.setattr(mi_cli, "run", _no_work)
    with pytest.raises(AssertionError, match="work started"):
        mi_cli.main(["--samples", "201", "--bins", "2", "--nreps", "0", "--ksg-k", "1", "--decoder-folds", "2",
                     "--seed",
                     str(2**32 - 1 - 8), "--flex", "0,8", "--robot", "flex_reacher", "--task", "reach",
                     "--collector", "dm_env"])


DEMO_CASES = [
    (["--seed", "-1"], "argument --seed: must be an integer in [0, 4294967295] (a numpy RandomState seed); got -1"),
    (["--seed", str(2**32)], "got 4294967296"),
    (["--episodes", "0"], "argument --episodes: must be an integer >= 1; got 0"),
    (["--flex", "9"], "argument --flex: invalid choice: 9 (choose from 0, 1, 2, 3, 4, 5, 6, 7, 8)"),
    (["--sensors", "gps"], "argument --sensors: invalid choice: 'gps' (choose from 'angles', 'imu', 'both', "
                           "'imu_orientation')"),
]


@pytest.mark.parametrize(("argv", "message"), DEMO_CASES)
def test_flexsuite_demo_refuses_bad_arguments_before_any_work(argv, message, monkeypatch, capsys):
    monkeypatch.setattr(demo.suite, "load", _no_work)
    with pytest.raises(SystemExit) as e:
        demo.main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert err.splitlines()[-1].startswith("flexsuite-demo: error: ") and message in err.splitlines()[-1]
    assert "Traceback" not in err


def test_a_command_whose_reader_goes_away_ends_quietly_as_a_unix_tool_does(tmp_path):
    """``flexsuite-experiment status ... | head -1``: the rest of the output has nowhere to go; the command ends
    with 141 (128 + SIGPIPE) and says nothing on stderr, where it used to print an error."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "talkative.py"
    script.write_text("import sys\nfrom agents.cli import run\n\n"
                      "def body():\n    for i in range(100000):\n        print('line', i)\n    return 0\n\n"
                      "sys.exit(run('prog', body))\n")
    shell = f'"{sys.executable}" "{script}" | head -1; echo "rc=${{PIPESTATUS[0]}}" >&2'
    repo = str(Path(__file__).resolve().parents[1])
    done = subprocess.run(["bash", "-c", shell], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": repo})
    assert done.stdout == "line 0\n"
    assert done.stderr.strip() == "rc=141", done.stderr

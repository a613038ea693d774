"""Sweeps that never hang or stall: damaged result files (read through one validating reader, listed, set
aside and redone), resources checked before any job is submitted, the lock wait as documented, SIGTERM, a
--root that is a file, and what an embedded Ray leaves behind."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from analysis.experiments import cli, layout, results, tables
from analysis.experiments.sweep import build_sweep

ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}


def _summary() -> dict:
    return {"best_eval_return": -10.0, "final_eval_return": -9.5, "final_success_rate": 0.5, "train_time_s": 3.0,
            "steps": 400, "episodes": 2, "run_dir": "x"}


SOUND = {
    "summary": _summary(),
    "robustness": {"levels": [0, 8], "best": [{"flex": 0, "return": -1.0, "success_rate": 0.5},
                                              {"flex": 8, "return": -2.0, "success_rate": None}],
                   "final": [{"flex": 0, "return": -1.5, "success_rate": 0.0},
                             {"flex": 8, "return": -2.5, "success_rate": 1.0}]},
    "reference": {"scores": {"zero": {"return": -3.0}, "random": {"return": -4.0}, "pd": {"return": -1.0}}},
    "information": {"rows": [{"robot": "flex_reacher", "level": 0, "sensors": "angles", "target": "reward",
                              "label": "ksg3"}]},
    "failure": {"key": "train-x", "error": "RuntimeError: boom"},
    "definition": {"experiment": {}, "scale": "ci", "runs": []},
}

# (kind, how the file is damaged, what the message says)
DAMAGE = [
    ("summary", lambda text: text[: len(text) // 2], "cut short"),
    ("summary", lambda text: "{}", "no 'best_eval_return' field"),
    ("summary", lambda text: "[1, 2]", "the file is a list, not an object"),
    ("summary", lambda text: text.replace("-9.5", "\"-9.5\""),
     "'final_eval_return' is \"-9.5\" (a string), not a number"),
    ("summary", lambda text: "", "the file is empty"),
    ("robustness", lambda text: text[:-7], "cut short"),
    ("robustness", lambda text: json.dumps({**json.loads(text), "final": []}), "'final' has 0 rows for 2 levels"),
    ("reference", lambda text: text[: len(text) - 3], "cut short"),
    ("reference", lambda text: json.dumps({"scores": {"zero": {"return": "x"}, "random": {"return": 1}}}),
     "scores.zero.'return' is \"x\" (a string), not a number"),
    ("information", lambda text: text[:20], "cut short"),
    ("information", lambda text: json.dumps({"rows": [{"robot": 1}]}),
     "rows[0].'robot' is 1 (a number), not a string"),
    ("failure", lambda text: "", "the file is empty"),
    ("failure", lambda text: "[]", "the file is a list, not an object"),
    ("definition", lambda text: "{\"experiment\": {\x00", "not JSON"),
    ("definition", lambda text: "\xff\xfe", "not UTF-8"),
]


@pytest.mark.parametrize("kind, damage, message", DAMAGE)
def test_the_reader_names_the_file_and_what_is_wrong(kind, damage, message, tmp_path):
    path = tmp_path / f"{kind}.json"
    path.write_text(json.dumps(SOUND[kind], indent=1))
    assert results.read(path, kind) == SOUND[kind]
    damaged = damage(path.read_text())
    path.write_bytes(damaged.encode("latin-1") if "\xff" in damaged else damaged.encode())
    with pytest.raises(results.DamagedResult) as error:
        results.read(path, kind)
    assert str(error.value).startswith(f"{path} is damaged: ")
    assert message in str(error.value), str(error.value)
    assert results.problem(path, kind) == error.value.problem
    assert results.read_if_sound(path, kind) is None
    assert results.problem(tmp_path / "absent.json", kind) is None  # absent is not damaged: not done yet


def test_a_damaged_file_is_set_aside_beside_itself_never_deleted(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text("{")
    first = results.set_aside(path)
    path.write_text("[")
    second = results.set_aside(path)
    assert not path.exists() and first != second
    assert first.read_text() == "{" and second.read_text() == "["
    assert first.name.startswith("summary.json.damaged-") and first.parent == tmp_path
    assert results.set_aside_files(tmp_path) == sorted([first, second])


# ---- a finished exp1 ci folder, damaged in every way, read by status, tables and report (no Ray) --------------

def _fake_finished_exp1(root: Path):
    """An exp1 ci results folder as a finished sweep leaves it (every result sound), written directly."""
    sweep = build_sweep("exp1", "ci")
    layout.prepare_folders(sweep, root)
    for job in layout.jobs(sweep, root):
        if job.kind == "train":
            job.run_dir.mkdir(parents=True)
            (job.run_dir / "config.json").write_text(job.run.cfg.to_json())
            layout.write_json_atomic(job.result, _summary())
        else:
            layout.write_json_atomic(job.result, SOUND["reference"])
    return sweep


def test_status_tables_and_report_name_each_damaged_file_and_leave_it_out(tmp_path, capsys):
    root = tmp_path / "r"
    sweep = _fake_finished_exp1(root)
    jobs = layout.jobs(sweep, root)
    train = [j for j in jobs if j.kind == "train"]
    ref = next(j for j in jobs if j.kind == "reference")
    train[0].result.write_text(train[0].result.read_text()[:30])  # truncated
    train[1].result.write_text("[1,2]")
    ref.result.write_text("{}")
    layout.write_json_atomic(train[2].failure, SOUND["failure"])
    train[2].result.unlink()
    train[2].failure.write_text("")
    damaged = {train[0].result, train[1].result, ref.result, train[2].failure}

    assert cli.main(["status", "exp1", "--scale", "ci", "--root", str(root)]) == 0
    out = capsys.readouterr().out
    for path in damaged:
        assert f"damaged: {path}: " in out
    assert "train: 1/4 done, 1 failed, 2 started, 0 pending" in out
    assert "(its failure report is damaged)" in out

    assert cli.main(["tables", "exp1", "--scale", "ci", "--root", str(root)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == len(damaged)
    for path in damaged:
        assert f"flexsuite-experiment: damaged: {path}: " in err
    rows = tables.read_csv(sweep.folder(root) / "exp1.csv")
    assert len(rows) == 1  # the one sound run; its reference cell is the damaged one or not
    assert cli.main(["report", "exp1", "--scale", "ci", "--root", str(root)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and all(f"damaged: {path}: " in err for path in damaged)
    assert (sweep.folder(root) / "report.md").exists()


def test_a_garbled_definition_is_named_by_status_and_tables(tmp_path, capsys):
    root = tmp_path / "r"
    sweep = _fake_finished_exp1(root)
    definition = sweep.folder(root) / "definition.json"
    definition.write_text('{"experiment": {"name": "ex')
    assert cli.main(["status", "exp1", "--scale", "ci", "--root", str(root)]) == 0
    assert f"damaged: {definition}: not JSON" in capsys.readouterr().out
    assert cli.main(["tables", "exp1", "--scale", "ci", "--root", str(root)]) == 1
    assert f"damaged: {definition}: not JSON" in capsys.readouterr().err


def test_status_on_a_root_that_is_a_file_is_one_line_and_exit_status_2(tmp_path, capsys):
    file = tmp_path / "results.txt"
    file.write_text("not a folder")
    for command in ("status", "tables", "run", "report"):
        assert cli.main([command, "exp1", "--scale", "ci", "--root", str(file)]) == 2
        err = capsys.readouterr().err
        assert err == (f"flexsuite-experiment: error: --root {file} is a file, not a folder: give the folder of "
                       "the results\n")
    assert cli.main(["status", "exp1", "--scale", "ci", "--root", str(file / "below")]) == 2
    assert "lies under" in capsys.readouterr().err
    assert file.read_text() == "not a folder"


def test_a_failed_job_line_gives_its_real_duration_or_says_its_worker_died():
    import io

    from analysis.experiments.progress import Progress

    stream = io.StringIO()
    progress = Progress("exp1 ci-x", {"train": 2}, 0, stream)
    progress.finished("train-a", "train", False, 61.2)
    progress.finished("train-b", "train", False, None)
    lines = stream.getvalue().splitlines()
    assert lines[0].endswith("(train-a FAILED after 1m01s)")
    assert lines[1].endswith("(train-b FAILED (its worker died))")

"""`flexsuite-experiment export`: a sweep's small results copied to a folder of the same layout (to commit),
which reports as the results root does and from which the sweep continues on another machine."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from agents import run_dir
from analysis.experiments import export, layout, report, runner
from analysis.experiments.sweep import build_sweep
from tests.helpers.experiments import experiment_main


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


def _copy_of_exp1(exp1_ci, tmp_path: Path):
    """exp1's ci sweep and a copy of its finished results root, to damage."""
    partial = tmp_path / "partial"
    shutil.copytree(exp1_ci[0], partial)
    return build_sweep("exp1", "ci"), partial


def test_an_export_holds_every_result_and_eval_row_and_no_checkpoint(exp1_ci, tmp_path):
    root, _ = exp1_ci
    sweep = build_sweep("exp1", "ci")
    to = tmp_path  # as deep as the root: the report's relative links are the same
    done = experiment_main("export", "exp1", "--scale", "ci", "--root", str(root), "--to", str(to))
    assert done.returncode == 0, done.stderr
    jobs = layout.jobs(sweep, root)
    n_runs = sum(job.kind == "train" for job in jobs)
    assert f"{n_runs} finished training runs and {len(jobs) - n_runs} other results copied; 0 jobs" in done.stdout
    files = _files(to)
    assert not any(part in run_dir.CHECKPOINTS or part.startswith(".") for f in files for part in Path(f).parts)
    for run in sweep.runs:
        source, copied = sweep.run_dir(root, run), sweep.run_dir(to, run)
        assert {p.name for p in copied.iterdir()} == {run_dir.CONFIG, run_dir.SUMMARY, run_dir.METRICS}
        assert (copied / run_dir.SUMMARY).read_bytes() == (source / run_dir.SUMMARY).read_bytes()
        rows = run_dir.read_rows(copied / run_dir.METRICS)
        evals = [r for r in run_dir.read_rows(source / run_dir.METRICS) if r["kind"] == "eval"]
        assert rows == evals and evals  # the eval rows, all of them, and only those
    # every job is done in the copy, and its report is the root's, byte for byte
    assert all(job.done for job in layout.jobs(sweep, to))
    mine, theirs = report.write_report(sweep, to), report.write_report(sweep, root)
    assert mine.read_text() == theirs.read_text()
    assert (sweep.folder(to) / "exp1.csv").read_bytes() == (sweep.folder(root) / "exp1.csv").read_bytes()
    # exporting again changes nothing
    before = {f: (to / f).read_bytes() for f in files}
    assert export.export(sweep, root, to) == export.Exported(n_runs, len(jobs) - n_runs, 0)
    assert all((to / f).read_bytes() == data for f, data in before.items())
    # exp2's sweep reads exp1's folder: only the folders that get a result are written (exp2 ran nothing, so
    # exp1's runs, which await exp2's robustness evaluations, are left out: their scores and references go)
    exp2 = build_sweep("exp2", "ci")
    other = tmp_path / "exp2-export"
    pending = [job for job in layout.jobs(exp2, root) if not job.done]
    assert {job.kind for job in pending} >= {"robustness"}
    assert export.export(exp2, root, other) == export.Exported(0, len(jobs) - n_runs, n_runs + len(pending))
    assert (exp2.folder(other, "exp1") / layout.DEFINITION).exists() and not exp2.folder(other).exists()


def test_a_sweep_continues_from_an_export_and_leaves_out_a_run_not_finished(exp1_ci, tmp_path):
    sweep, partial = _copy_of_exp1(exp1_ci, tmp_path)
    unfinished = sweep.runs[0]
    (sweep.run_dir(partial, unfinished) / run_dir.SUMMARY).unlink()  # a run started, not finished
    to = tmp_path / "committed"
    done = export.export(sweep, partial, to)
    assert done.left_out == 1 and not sweep.run_dir(to, unfinished).exists()
    # on another machine: the export copied under a fresh root; only the unfinished run is left to do
    fresh = tmp_path / "fresh"
    shutil.copytree(to, fresh)
    todo = [job.key for job in layout.jobs(sweep, fresh) if not job.done]
    assert todo == [f"train-{unfinished.name}"]
    calls = []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(runner, "run_job", lambda kind, job, *a, **k: calls.append(job.key) or
                      {"ok": True, "seconds": 0.0, "attempts": 1})
        runner.run_sweep(sweep, fresh, executor=runner.InProcessExecutor())
    assert calls == todo


def test_a_finished_run_not_yet_scored_is_left_out_so_the_continued_sweep_can_score_it(exp1_ci, tmp_path):
    # the copy holds no checkpoints: a run exported before its primary score was written could never be
    # scored from it, so it is left out whole and trained again there
    sweep, partial = _copy_of_exp1(exp1_ci, tmp_path)
    unscored = sweep.runs[0]
    (score,) = [job for job in layout.jobs(sweep, partial) if job.kind == "score" and job.run == unscored]
    score.result.unlink()  # finished training, its score job not yet run
    assert (sweep.run_dir(partial, unscored) / run_dir.SUMMARY).exists()
    to = tmp_path / "committed"
    done = export.export(sweep, partial, to)
    assert done.left_out == 2 and not sweep.run_dir(to, unscored).exists()
    others = [run for run in sweep.runs if run != unscored]
    assert all((sweep.run_dir(to, run) / run_dir.SUMMARY).exists() for run in others)
    todo = [job.key for job in layout.jobs(sweep, to) if not job.done]
    assert todo == [f"train-{unscored.name}", score.key]


def test_an_export_refuses_its_own_root_and_a_folder_of_another_definition(exp1_ci, tmp_path):
    root, _ = exp1_ci
    sweep = build_sweep("exp1", "ci")
    with pytest.raises(ValueError, match="is the results root itself"):
        export.export(sweep, root, root)
    other = tmp_path / "other"
    folder = sweep.folder(other)
    folder.mkdir(parents=True)
    (folder / layout.DEFINITION).write_text(json.dumps({"scale": "another"}))
    with pytest.raises(ValueError, match="describes another definition"):
        export.export(sweep, root, other)
    assert _files(other) == {str(folder.relative_to(other) / layout.DEFINITION)}  # nothing else written

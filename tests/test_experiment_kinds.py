"""Kinds of job as registered plug-ins (`analysis.experiments.registry`): a kind of one's own is listed, counted,
run, reported and refused like the built-in ones, and the runner and the report name none of them."""

from __future__ import annotations

import pytest

from analysis.experiments import kinds, layout, registry, report, results, runner, work
from analysis.experiments.layout import Job
from analysis.experiments.sweep import build_sweep


def _note_kind(calls: list) -> registry.JobKind:
    """A kind with one job per sweep, writing a JSON file (a "reference"-shaped result so `results` reads it),
    and a report section naming its jobs."""

    def jobs(sweep, root):
        folder = sweep.folder(root)
        return [Job("note", "note-only", folder / "notes" / "only.json", folder / "failures" / "note-only.json",
                    owner=sweep.experiment.name)]

    def run(job, sweep):
        calls.append(job.key)
        layout.write_json_atomic(job.result, {"scores": {"zero": {"return": 0.0}, "random": {"return": 1.0}}})

    def section(sweep, root):
        done = [job.key for job in jobs(sweep, root) if job.done]
        return ["## Notes", "", f"done: {', '.join(done) or 'none'}"]

    return registry.JobKind("note", "reference", jobs, run, section=section)


def test_a_registered_kind_is_listed_counted_run_and_reported_then_gone(tmp_path):
    calls: list[str] = []
    sweep = build_sweep("exp1", "ci")
    builtin = [job.key for job in layout.jobs(sweep, tmp_path)]
    with registry.registered(_note_kind(calls)) as note:
        jobs = layout.jobs(sweep, tmp_path)
        assert [job.key for job in jobs] == [*builtin, "note-only"]  # after the built-in kinds
        assert "note" in registry.independent_kinds()
        assert layout.status(sweep, tmp_path)["counts"]["note"] == {"done": 0, "failed": 0, "started": 0,
                                                                   "pending": 1}
        outcome = runner.run_job(note, jobs[-1], sweep)
        assert outcome["ok"] and calls == ["note-only"] and jobs[-1].done
        assert layout.status(sweep, tmp_path)["counts"]["note"]["done"] == 1
        text = report.write_report(sweep, tmp_path).read_text()
        assert "## Notes\n\ndone: note-only" in text
    assert "note" not in registry.KINDS and [job.key for job in layout.jobs(sweep, tmp_path)] == builtin
    assert "## Notes" not in report.write_report(sweep, tmp_path).read_text()


def test_a_job_that_raises_is_a_job_error_and_a_locked_run_a_failure_not_retried(tmp_path):
    sweep = build_sweep("exp1", "ci")
    job = kinds.train_jobs(sweep, tmp_path)[0]

    def raising(error):
        def run(job, sweep):
            raise error
        return registry.JobKind("train", "summary", kinds.train_jobs, run)

    with pytest.raises(runner.JobError, match=r"^ValueError: bad input$") as e:
        runner.run_job(raising(ValueError("bad\n  input")), job, sweep)
    assert e.value.seconds >= 0
    outcome = runner.run_job(raising(work.RunLocked("in use")), job, sweep)
    assert (outcome["ok"], outcome["error"], outcome["attempts"]) == (False, "RunLocked: in use", 1)


def test_a_kind_that_needs_its_training_run_cannot_run_alone_and_an_unknown_kind_names_the_registered():
    assert registry.independent_kinds() == ("reference", "train", "information")
    with pytest.raises(ValueError, match="unknown kind of job 'bogus'; registered: reference, train, score, "
                                         "robustness, information"):
        registry.get_kind("bogus")


def test_the_built_in_kinds_keep_the_job_order_and_the_result_kinds(tmp_path):
    sweep = build_sweep("exp3", "ci")
    jobs = layout.jobs(sweep, tmp_path)
    order = [job.kind for job in jobs]
    assert order == sorted(order, key=["reference", "train", "score", "robustness", "information"].index)
    assert {job.kind: job.result_kind for job in jobs} == {"reference": "reference", "train": "summary",
                                                          "score": "score", "information": "information"}
    assert [j.key for j in jobs if j.kind == "information"] == ["information-flex_reacher-flex0",
                                                                 "information-flex_reacher-flex8"]


def test_a_kind_whose_result_has_its_own_shape_adds_one_entry_to_the_readers_table(tmp_path, monkeypatch):
    """A result kind is declared once (`results.SCHEMAS`: what it is and its check): with that entry its jobs
    are done when the file reads back sound, and a damaged one is named in the entry's words."""
    def note(obj) -> None:
        results._field(obj, "text", lambda v: isinstance(v, str), "a string")

    monkeypatch.setitem(results.SCHEMAS, "note", results.Schema("a note", note))
    sweep = build_sweep("exp1", "ci")
    kind = registry.JobKind("note", "note", lambda sweep, root: [Job("note", "note-only", tmp_path / "n.json",
                                                                      tmp_path / "f.json")], lambda job, sweep: None)
    with registry.registered(kind):
        (job,) = kind.jobs(sweep, tmp_path)
        layout.write_json_atomic(job.result, {"text": 3})
        assert not job.done and job.damage == "not a note: 'text' is 3 (a number), not a string"
        layout.write_json_atomic(job.result, {"text": "written"})
        assert job.done and job.damage is None


def test_a_runs_score_and_robustness_are_submitted_right_after_it_or_first_when_it_is_done(tmp_path):
    """So a sweep stopped half-way leaves each finished run with its score and robustness evaluation, not all
    of its training and none of its scores."""
    sweep = build_sweep("exp2", "ci")
    jobs = layout.jobs(sweep, tmp_path)
    order = [job.key for job in runner.submission_order(jobs)]
    assert sorted(order) == sorted(job.key for job in jobs)
    for run in sweep.runs:
        at = order.index(f"train-{run.name}")
        assert order[at + 1:at + 3] == [f"score-{run.name}", f"robustness-{run.name}"]
    # the other jobs keep their order (the references first, as listed)
    independent = [job.key for job in jobs if not registry.get_kind(job.kind).after_training]
    assert [key for key in order if key in independent] == independent
    # a run already trained: its jobs come first, since they can start at once
    first = sweep.runs[1]
    todo = [job for job in jobs if job.key != f"train-{first.name}"]
    assert [job.key for job in runner.submission_order(todo)][:2] == [f"score-{first.name}",
                                                                       f"robustness-{first.name}"]


class _FakeRay:
    """What `runner.RayExecutor` asks of Ray, in this process: tasks end in the order they were submitted."""

    def __init__(self, cpus: int):
        self.cpus, self.submitted, self.in_flight, self.most = cpus, [], [], 0

    def put(self, value):
        return value

    def cluster_resources(self):
        return {"CPU": self.cpus}

    def remote(self, **options):
        fake = self

        class Task:
            def options(self, **named):
                return self

            def remote(self, kind, job, shared, after, lock_wait_s, domains):
                ref = ("ref", job.key)
                fake.submitted.append((job.key, after))
                fake.in_flight.append(ref)
                fake.most = max(fake.most, len(fake.in_flight))
                return ref

        return lambda function: Task()

    def wait(self, refs, num_returns=1):
        first = next(r for r in self.in_flight if r in refs)
        self.in_flight.remove(first)
        return [first], [r for r in refs if r != first]

    def get(self, ref):
        return {"ok": True, "seconds": 0.0}


def test_ray_gets_the_jobs_as_slots_free_up_so_a_runs_score_follows_it(tmp_path):
    """Ray queues a task whose argument is pending behind every task already queued: handed all at once, every
    training run would run before any score. As slots free up, each run's score and robustness evaluation
    start right after it, with its training run's result as their argument."""
    sweep = build_sweep("exp2", "ci")
    todo = runner.submission_order(layout.jobs(sweep, tmp_path))
    executor = runner.RayExecutor()
    executor._ray, executor.slots = _FakeRay(cpus=2), 2
    executor.submit(sweep, todo, retries=0, lock_wait_s=1.0)
    ended = [job.key for job, _ in executor.outcomes()]
    fake = executor._ray
    assert sorted(ended) == sorted(job.key for job in todo) and fake.most == 2  # never more than the slots
    order = [key for key, _ in fake.submitted]
    after = dict(fake.submitted)
    for i, run in enumerate(sweep.runs):
        train = order.index(f"train-{run.name}")
        for kind in ("score", "robustness"):
            key = f"{kind}-{run.name}"
            assert after[key] == ("ref", f"train-{run.name}")  # its training run's result handed on
            assert train < order.index(key)
            if i + 2 < len(sweep.runs):  # before the runs queued after the next one
                assert order.index(key) < order.index(f"train-{sweep.runs[i + 2].name}")

"""The sweep's progress line: counts, and a time left that weighs each kind of job by its own measured length."""

import io

import pytest

from analysis.experiments.progress import Progress, format_seconds, run_time_text, time_left


def test_time_left_weighs_each_kind_by_its_own_mean():
    # 10 training runs of ~300 s and 40 evaluations of ~5 s on 2 slots: (10*300 + 40*5) / 2 = 1600 s. A mean
    # over all jobs finished (mostly evaluations) would say about a tenth of that.
    seconds = {"train": [280.0, 320.0], "robustness": [4.0, 6.0, 5.0]}
    assert time_left({"train": 10, "robustness": 40}, seconds, slots=2) == pytest.approx(1600.0)
    assert time_left({"train": 0, "robustness": 2}, seconds, slots=1) == pytest.approx(10.0)
    assert time_left({}, {}, slots=4) == 0.0


def test_time_left_unknown_until_every_kind_left_has_a_measurement():
    assert time_left({"train": 3, "reference": 5}, {"reference": [2.0]}, slots=2) is None
    assert time_left({"train": 0, "reference": 5}, {"reference": [2.0]}, slots=2) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="slots"):
        time_left({"train": 1}, {"train": [1.0]}, slots=0)


def test_progress_line_counts_and_estimates_per_kind():
    out = io.StringIO()
    progress = Progress("exp1 laptop-abc", {"train": 3, "reference": 4}, already_done=2, stream=out, slots=2)
    progress.running = 7
    assert progress.total == 9 and progress.eta() is None
    progress.finished("reference-a", "reference", True, 2.0)
    assert "3/9 done, 0 failed, 6 in flight, ETA ?" in out.getvalue().splitlines()[-1]  # no training run yet
    progress.finished("train-a", "train", True, 600.0)
    # left: 2 training runs at 600 s and 3 references at 2 s, on 2 slots
    assert progress.eta() == pytest.approx((2 * 600 + 3 * 2) / 2)
    assert out.getvalue().splitlines()[-1] == ("exp1 laptop-abc: 4/9 done, 0 failed, 5 in flight, ETA 10m03s "
                                               "(train-a finished after 10m00s)")


def test_a_failed_job_counts_but_gives_no_length():
    out = io.StringIO()
    progress = Progress("exp2 smoke-x", {"train": 2}, already_done=0, stream=out)
    progress.finished("train-a", "train", False, 0.0)
    assert progress.failed == 1 and progress.done == 0 and progress.eta() is None
    assert "train-a FAILED after 0s" in out.getvalue()
    progress.finished("train-b", "train", True, 90.0)
    assert progress.eta() == 0.0 and progress.done == 1


@pytest.mark.parametrize("seconds, text", [(0, "0s"), (44.6, "45s"), (130, "2m10s"), (3 * 3600 + 300, "3h05m")])
def test_format_seconds(seconds, text):
    assert format_seconds(seconds) == text


def test_run_time_text_gives_the_count_median_range_and_sum_of_the_runs_times():
    assert run_time_text([]) == "0 runs"
    assert run_time_text([300.0, 120.0, 1500.0, 150.0]) == "4 runs, 3m45s each (median; 2m00s to 25m00s), 34m30s in all"
    assert run_time_text([61.0]) == "1 run, 1m01s each (median; 1m01s to 1m01s), 1m01s in all"

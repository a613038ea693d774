"""`flexsuite-train --record eval`: recordings of evaluations, and recording never changes learning."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from agents import checkpoint, train
from agents.config import make_config
from agents.run_dir import RunDirError, prepare_run_dir
from tests.test_recording import SCALARS, read_recording
from tests.test_train_cli import TINY


def _train(run_dir: Path, *extra: str) -> None:
    assert train.main([*TINY, "--run-dir", str(run_dir), *extra]) == 0


def _eval_rows(run_dir: Path) -> list[dict]:
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [row for row in rows if row["kind"] == "eval"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("record")
    plain, recorded = root / "plain", root / "recorded"
    _train(plain)
    _train(recorded, "--record", "eval", "--record-every", "2")
    return plain, recorded


def test_recording_does_not_change_the_learned_parameters(runs):
    plain, recorded = runs
    a, _ = checkpoint.read(plain, "latest")
    b, _ = checkpoint.read(recorded, "latest")
    assert a["agent"].keys() == b["agent"].keys()
    for key in a["agent"]:
        np.testing.assert_array_equal(a["agent"][key], b["agent"][key], err_msg=key)
    assert not (plain / "recordings").exists()


def test_every_second_evaluation_is_recorded_with_its_return(runs):
    _, recorded = runs
    evals = _eval_rows(recorded)
    files = sorted((recorded / "recordings").glob("*.rrd"))
    expected = [i for i in range(len(evals)) if i % 2 == 0]
    assert [int(f.name.split("-")[1]) for f in files] == expected
    for index, path in zip(expected, files, strict=True):
        assert f"step{evals[index]['step']:08d}" in path.name
        temporal, _, _ = read_recording(path)
        assert temporal["/reward/return"][SCALARS][-1][0] == pytest.approx(evals[index]["return"])
        assert len(temporal["/reward/step"]["step"]) == 200  # one evaluation episode of 200 steps


def test_an_unknown_record_mode_is_refused_naming_the_valid_ones(tmp_path, capsys):
    assert train.main([*TINY, "--run-dir", str(tmp_path / "run"), "--record", "always"]) == 2
    assert "none, eval" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_a_run_can_be_resumed_with_recording_switched_on(tmp_path):
    """`record`/`record_every` say what is written beside a run, not how it learns: a resume may change them,
    while a learning setting still may not."""
    base = make_config("paper", steps=400)
    run_dir = tmp_path / "run"
    assert prepare_run_dir(run_dir, base, resume=False) is False
    recording_on = dataclasses.replace(base, record="eval", record_every=1)
    assert prepare_run_dir(run_dir, recording_on, resume=True) is False  # accepted (no checkpoint yet)
    with pytest.raises(RunDirError, match="other settings"):
        prepare_run_dir(run_dir, dataclasses.replace(base, tau=0.005), resume=True)

"""`python -m analysis.experiments.redraw`: the committed experiments' figures redrawn from their tables alone."""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib.image

from analysis.experiments import redraw, report
from tests.helpers.cli import in_process

DOCS = Path(__file__).resolve().parents[1] / "docs" / "experiments"


def test_each_committed_table_redraws_its_experiments_figures(tmp_path):
    for name in ("exp1", "exp4"):
        shutil.copytree(DOCS / name, tmp_path / name)
    for png in tmp_path.rglob("*.png"):
        png.unlink()
    written = redraw.redraw(tmp_path)
    names = sorted(p.name for p in written)
    folders = [p for p in (DOCS / "exp1").iterdir() if p.is_dir()]  # tasks version 1's and version 2's
    expected = [figure.file for figure in report.report_of("exp1").figures] * len(folders) + ["randomised.png"]
    assert names == sorted(expected)
    for png in written:
        assert png.is_file() and matplotlib.image.imread(png).ndim == 3


def test_a_folder_without_tables_is_refused_in_one_line(tmp_path):
    (tmp_path / "exp1" / "laptop-x").mkdir(parents=True)
    done = in_process(redraw.main, [str(tmp_path)], "redraw")
    assert done.returncode == 2 and "no <experiment>/<scale>-<version>/ folder with an aggregate table" in done.stderr
    done = in_process(redraw.main, [str(tmp_path / "missing")], "redraw")
    assert done.returncode == 2 and "is not a folder" in done.stderr

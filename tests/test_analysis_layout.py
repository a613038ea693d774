"""The layout of analysis/ and benchmarks/: one job per module, the estimators below the front door."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Every name other modules, tests and docs import from analysis.mi (its __all__ and the helpers they use).
MI_NAMES = ("MIResult", "SparseCellsWarning", "ash_counts", "ash_entropy", "ash_grids", "ash_mutual_information",
            "bin_indices", "equal_interval_boundaries", "mutual_information", "plugin_entropy_bits", "SPARSE_RATIO",
            "as_samples", "check_pair", "check_episodes", "data_ranges", "combine_keys", "episode_blocks",
            "episode_permutation", "is_permutation", "block_bootstrap", "block_halfsample")


def _imported_modules(path: Path) -> set[str]:
    """Every module a file imports (top level or inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


@pytest.mark.parametrize("module", ["analysis.mi.ksg", "analysis.mi.ash", "analysis.mi"])
def test_each_module_imports_alone_in_a_fresh_interpreter(module):
    proc = subprocess.run([sys.executable, "-c", f"import {module}"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_binned_estimator_needs_no_scipy():
    code = "import sys, analysis.mi; analysis.mi.mutual_information([0, 1, 2, 3], [1, 0, 3, 2], bins=2, " \
           "n_null=0, n_boot=0); print('scipy' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "False"


@pytest.mark.parametrize("name", ["ash", "ksg", "checks", "resampling", "decoder", "consistency", "synthetic"])
def test_estimators_and_helpers_never_import_the_front_door(name):
    imported = {m for m in _imported_modules(ROOT / "analysis" / "mi" / f"{name}.py") if m.startswith("analysis")}
    allowed = {"analysis.mi.checks", "analysis.mi.resampling"} - {f"analysis.mi.{name}"}
    if name == "decoder":  # h(Y) of two or more columns: their total correlation by KSG
        allowed.add("analysis.mi.ksg")
    assert imported <= allowed, imported - allowed


def test_the_front_door_reexports_the_estimators_own_objects():
    from analysis import mi
    from analysis.mi import api, ash, checks, resampling

    assert mi.__all__ == ["MIResult", "SparseCellsWarning", "ash_counts", "ash_entropy", "ash_grids",
                          "ash_mutual_information", "bin_indices", "equal_interval_boundaries",
                          "mutual_information", "plugin_entropy_bits"]
    homes = (api, ash, checks, resampling)
    for name in MI_NAMES:
        assert any(getattr(m, name, None) is getattr(mi, name) for m in homes), name


@pytest.mark.parametrize("path", sorted((ROOT / "benchmarks").glob("*.py")), ids=lambda p: p.name)
def test_benchmarks_are_modules_that_never_edit_sys_path_or_import_tests(path):
    """Benchmarks run as ``python -m benchmarks.<name>``: imports resolve from the repository root, and code
    both they and the tests use lives in benchmarks/ or analysis/, never in tests/."""
    text = path.read_text()
    assert "sys.path" not in text
    assert not {m for m in _imported_modules(path) if m == "tests" or m.startswith("tests.")}

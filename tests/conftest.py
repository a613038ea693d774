"""Shared pytest set-up: no display on CI machines, so MuJoCo rendering is disabled before dm_control loads."""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "disable")


def finished_cli_run(tmp_path_factory, name: str, *extra: str):
    """A finished `flexsuite-train` run of tests/test_train_cli.py's TINY settings plus `extra` flags, in a new
    temporary directory `name`/run."""
    from tests.test_train_cli import _cli

    run_dir = tmp_path_factory.mktemp(name) / "run"
    r = _cli(run_dir, *extra)
    assert r.returncode == 0, r.stderr
    return run_dir


@pytest.fixture(scope="session")
def reference(tmp_path_factory):
    """A finished `flexsuite-train` run of tests/test_train_cli.py's TINY settings; tests only read it (or copy it)."""
    return finished_cli_run(tmp_path_factory, "ref")


@pytest.fixture(scope="session")
def cli_reference(tmp_path_factory):
    """The CLI's multi-seed run of tests/test_multiseed.py's MEMBERS (default seed_parallel "vmap"), never
    killed; tests only read it (or copy it)."""
    from tests.test_multiseed import MEMBERS

    return finished_cli_run(tmp_path_factory, "cli", *MEMBERS)

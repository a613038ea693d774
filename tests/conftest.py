"""Shared pytest set-up: no display on CI machines, so MuJoCo rendering is disabled before dm_control loads; one
JAX compilation cache for the session's processes; the session's shared runs and its one embedded Ray (the
helpers are in `tests/helpers`)."""

import atexit
import os
import shutil
import tempfile

import pytest

from tests.helpers.ray_session import SessionRay  # imports neither JAX nor dm_control

os.environ.setdefault("MUJOCO_GL", "disable")


def _compilation_cache() -> None:
    """JAX's persistent compilation cache in a folder of the session's own, removed at its end, set in the
    environment before JAX is imported: the processes the tests start (a `flexsuite-train` to be SIGKILLed, a
    sweep to be stopped, the Ray workers) load what this process or an earlier one compiled instead of compiling
    it again. A compiled program is the same program, so every result is the same bit for bit. A cache set by the
    caller is kept."""
    if "JAX_COMPILATION_CACHE_DIR" in os.environ:
        return
    folder = tempfile.mkdtemp(prefix="flexsuite-tests-jax-cache-")
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    os.environ.update(JAX_COMPILATION_CACHE_DIR=folder, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
                      JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0")


_compilation_cache()


# The test modules that start a Ray (the session's, a sweep's own embedded one, a test cluster) or look for
# one on the machine (a sweep leaves no Ray session behind): under pytest-xdist (setup.cfg's ``-n 2 --dist
# loadgroup``) they all run in one worker, in order, so no other worker's Ray is seen or shares its session.
RAY_MODULES = frozenset({"test_atomic_writes", "test_cluster", "test_experiment_export", "test_experiment_report",
                         "test_experiments", "test_new_task", "test_sweep_reliability"})
RAY_FIXTURES = frozenset({"ray_session", "local_ray", "no_local_ray", "exp1_ci"})


def pytest_collection_modifyitems(items):
    """The tests that start or look for a Ray share one xdist group ("ray": `RAY_MODULES`, and any test using
    a Ray fixture), and those of the robots' measured dynamics another ("measurements": the session's memo is
    one worker's). Those that need this process free of Ray (`no_local_ray`) run first, in their order,
    before the session's Ray is started: else each would shut it down and the next test would start it again
    (its processes, and its workers' imports of JAX and dm_control, each time)."""
    for item in items:
        if item.module.__name__.rpartition(".")[2] in RAY_MODULES or RAY_FIXTURES & set(item.fixturenames):
            item.add_marker(pytest.mark.xdist_group("ray"))
        elif "shared_measurements" in item.fixturenames:  # one worker's memo: each measured once, not twice
            item.add_marker(pytest.mark.xdist_group("measurements"))
    items.sort(key=lambda item: "no_local_ray" not in getattr(item, "fixturenames", ()))


@pytest.fixture(scope="session")
def reference(tmp_path_factory):
    """A finished `flexsuite-train` run of `tests.helpers.train_cli.TINY`; tests only read it (or copy it)."""
    from tests.helpers.train_cli import finished_cli_run

    return finished_cli_run(tmp_path_factory, "ref")


@pytest.fixture(scope="session")
def cli_reference(tmp_path_factory):
    """The CLI's multi-seed run of `tests.helpers.multiseed.MEMBERS` (default seed_parallel "vmap"), never
    killed; tests only read it (or copy it)."""
    from tests.helpers.multiseed import MEMBERS
    from tests.helpers.train_cli import finished_cli_run

    return finished_cli_run(tmp_path_factory, "cli", *MEMBERS)


@pytest.fixture(scope="session")
def ray_session():
    """The session's embedded Ray (`tests.helpers.ray_session.SessionRay`), shut down at the end."""
    session = SessionRay()
    yield session
    session.down()


@pytest.fixture
def local_ray(ray_session):
    """This process connected to the session's embedded Ray: `run_sweep` (and `flexsuite-experiment run` called
    in this process) runs its jobs there instead of starting a Ray of its own."""
    return ray_session.up()


@pytest.fixture
def no_local_ray(ray_session):
    """This process not connected to any Ray (the session's is shut down; a later test starts it again)."""
    ray_session.down()


@pytest.fixture(scope="session")
def exp1_ci(ray_session, tmp_path_factory):
    """exp1 at scale ci, swept once on the session's Ray: (its results root, `run_sweep`'s result). Tests copy
    the root before they change anything in it."""
    ray_session.up()
    from analysis.experiments.runner import run_sweep
    from analysis.experiments.sweep import build_sweep
    from tests.helpers.ray_session import SESSION_CPUS

    root = tmp_path_factory.mktemp("exp1-ci")
    return root, run_sweep(build_sweep("exp1", "ci"), root, num_cpus=SESSION_CPUS)


@pytest.fixture(scope="session")
def _measurements_memo():
    return {}


@pytest.fixture
def shared_measurements(_measurements_memo, monkeypatch):
    """Within the test, the robots' measured dynamics are computed once per session
    (`tests.helpers.shared_measurements`: the tests of `flexsuite.measure.dynamics` and
    `flexsuite.measure.ant_dynamics` and the check of docs/tasks.md ask for the same ones)."""
    from tests.helpers.shared_measurements import share

    share(monkeypatch, _measurements_memo)

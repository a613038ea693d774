"""One embedded Ray for the test session: started on first use, shared by every sweep the tests run in this
process (`analysis.experiments.runner.run_sweep` uses a Ray this process is already connected to), stopped at the
end. Each start spawns workers that import JAX and dm_control and jit again, so one start for the session,
instead of one per sweep, saves minutes. A test that needs this process free of Ray (a cluster of its own,
Ray's own "auto" discovery) stops it with `down`; the next test that needs it starts it again."""

from __future__ import annotations

import sys

import pytest

SESSION_CPUS = 2  # the CPUs the sweeps of the tests ask for (`run_sweep(..., num_cpus=2)`)


class SessionRay:
    """The test session's embedded Ray: `up` connects (once), `down` shuts it down and removes its session
    folder; a watchdog (`analysis.experiments.sessions.Watchdog`) stops its processes should pytest be killed."""

    def __init__(self):
        self._watchdog = None
        self._session = None

    def up(self):
        """The `ray` module, connected to the session's embedded Ray (skips the test where Ray is missing)."""
        ray = pytest.importorskip("ray")
        if not ray.is_initialized():
            from analysis.experiments import runner, sessions

            runner.connect(None, SESSION_CPUS)
            self._session = sessions.session_dir(ray)
            self._watchdog = sessions.Watchdog(self._session)
        return ray

    def down(self) -> None:
        """Shut the session's Ray down if it is up (nothing to do otherwise)."""
        if "ray" not in sys.modules or not sys.modules["ray"].is_initialized():
            return
        from analysis.experiments import sessions

        sys.modules["ray"].shutdown()
        if self._watchdog is not None:
            self._watchdog.close()
        sessions.clean_up(self._session, keep=False, stream=sys.stderr)
        self._watchdog = self._session = None

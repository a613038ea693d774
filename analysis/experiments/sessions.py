"""The embedded Ray's session on this machine: its folder cleaned up after the sweep, its processes stopped
when the sweep's process dies without shutting Ray down (SIGKILL).

* **The folder.** Every ``ray.init`` of an embedded Ray writes a session folder (``/tmp/ray/session_<time>_<pid>``:
  its logs and sockets, about 200 KB). `clean_up` removes it after ``ray.shutdown()`` when no job failed; with
  failures it is kept (the workers' logs are there) and its path printed. A cluster's session (``--address``)
  belongs to the cluster and is never touched.
* **A killed driver.** Ray starts its GCS and raylet fate-sharing with the driver (the kernel kills them with
  it), and the workers die with the raylet; but the raylet's dashboard and runtime-environment agents, on
  seeing the raylet gone, first try to report its death to the (dead) GCS, with a 60 s timeout (Ray's
  ``publish_error_to_driver``), so they outlived a SIGKILLed sweep by 60-70 s (about 200 MB). `Watchdog`
  is a small process started beside the embedded Ray: every half second it records the session's processes
  (`session_processes`: those naming the session's folder, and their descendants), and when the driver ends
  (its stdin pipe closes) it kills by pid those still running: at once if the driver died, after `GRACE_S`
  if the driver shut Ray down. Only the session's own processes, checked by their start time (a reused pid is
  left alone); the folder is left for its logs.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import TextIO

CLEAN = b"clean\n"


def session_dir(ray) -> Path | None:
    """The connected Ray's session folder (None where Ray does not say)."""
    try:
        return Path(ray._private.worker._global_node.get_session_dir_path())
    except AttributeError:
        return None


def clean_up(session: Path | None, keep: bool, stream: TextIO) -> None:
    """Remove the embedded Ray's session folder `session` (after ``ray.shutdown()``), or with `keep` print
    where it is (the logs of failed jobs' workers)."""
    if session is None or not session.is_dir():
        return
    if keep:
        print(f"Ray's logs of this sweep (kept, as some job failed): {session}", file=stream, flush=True)
        return
    shutil.rmtree(session, ignore_errors=True)


def processes_naming(text: str) -> list[int]:
    """The pids of this user's processes (not this one) whose command line contains `text`. Ray retitles its
    workers and agents (``ray::_train_task``, ``ray::DashboardAgent``), so only its GCS, raylet and the other
    programs that keep their arguments name their session's folder: `session_processes` adds the rest."""
    found = []
    needle = text.encode()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if entry.stat().st_uid == os.getuid() and needle in (entry / "cmdline").read_bytes():
                found.append(int(entry.name))
        except OSError:
            continue
    return found


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time in clock ticks) of a live process, None for a gone one (or a zombie: dead,
    waiting for its parent to reap it)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return None if fields[0] == "Z" else (int(fields[1]), int(fields[19]))


def session_processes(text: str) -> dict[int, int]:
    """{pid: start time} of the processes naming `text` (a Ray session's or temp folder) and all their
    descendants (Ray's agents and workers), found from /proc now."""
    parents: dict[int, list[int]] = {}
    starts: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (stat := _stat(int(entry.name))) is not None:
            parents.setdefault(stat[0], []).append(int(entry.name))
            starts[int(entry.name)] = stat[1]
    found, frontier = {}, [p for p in processes_naming(text) if p in starts]
    while frontier:
        pid = frontier.pop()
        if pid not in found and pid != os.getpid():
            found[pid] = starts[pid]
            frontier += parents.get(pid, [])
    return found


def alive(processes: dict[int, int]) -> list[int]:
    """The pids of `processes` ({pid: start time}) still running as the same processes (not a reused pid)."""
    return [pid for pid, start in processes.items() if (stat := _stat(pid)) is not None and stat[1] == start]


def kill(processes: dict[int, int]) -> None:
    """SIGKILL each of `processes` ({pid: start time}) still running as itself."""
    for pid in alive(processes):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


class Watchdog:
    """A process that stops the embedded Ray session's processes if this process dies without `close`, and
    after `close` those that have not ended within `GRACE_S`."""

    def __init__(self, session: Path | None):
        self.process = None
        if session is None or not Path("/proc").is_dir():
            return
        self.process = subprocess.Popen([sys.executable, "-m", "analysis.experiments.sessions", str(session)],
                                        stdin=subprocess.PIPE, start_new_session=True,
                                        cwd=Path(__file__).resolve().parents[2])

    def close(self) -> None:
        """Ray was shut down: the watchdog lets its processes end (killing stragglers after `GRACE_S`)."""
        if self.process is None:
            return
        try:
            self.process.stdin.write(CLEAN)
            self.process.stdin.close()
        except OSError:
            pass
        self.process = None  # it ends on its own, within GRACE_S


GRACE_S = 10.0  # after a clean ray.shutdown(), how long Ray's agents get to end by themselves
POLL_S = 0.5


def _watch(session: str) -> None:
    """Record the session's processes every `POLL_S` until stdin closes; then kill those still running: at once
    if the driver died, after `GRACE_S` if it said it shut Ray down."""
    import select

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C in the terminal is the driver's to handle
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    seen: dict[int, int] = {}
    said = b""
    while True:
        seen.update(session_processes(session))
        ready, _, _ = select.select([sys.stdin.buffer], [], [], POLL_S)
        if ready:
            chunk = os.read(sys.stdin.fileno(), 64)
            if not chunk:
                break
            said += chunk
    if said == CLEAN:
        end = time.monotonic() + GRACE_S
        while alive(seen) and time.monotonic() < end:
            time.sleep(POLL_S)
    kill(seen)


if __name__ == "__main__":
    _watch(sys.argv[1])

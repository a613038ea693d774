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
  is a small process started beside the embedded Ray: it waits for the driver's end (its stdin pipe closing)
  and, unless the driver said it shut Ray down, kills by pid every process of this user whose command line
  names the session's folder (the session's own processes, nothing else); the folder is left for its logs.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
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
    """The pids of this user's processes (not this one) whose command line contains `text`."""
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


class Watchdog:
    """A process that stops the embedded Ray session's processes if this process dies without `close`."""

    def __init__(self, session: Path | None):
        self.process = None
        if session is None or not Path("/proc").is_dir():
            return
        self.process = subprocess.Popen([sys.executable, "-m", "analysis.experiments.sessions", str(session)],
                                        stdin=subprocess.PIPE, start_new_session=True,
                                        cwd=Path(__file__).resolve().parents[2])

    def close(self) -> None:
        """Ray was shut down: the watchdog ends without killing anything."""
        if self.process is None:
            return
        try:
            self.process.stdin.write(CLEAN)
            self.process.stdin.close()
        except OSError:
            pass
        self.process.wait()
        self.process = None


def _watch(session: str) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C in the terminal is the driver's to handle
    said = sys.stdin.buffer.read()  # returns when the driver closes the pipe or dies
    if said == CLEAN:
        return
    for pid in processes_naming(session):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


if __name__ == "__main__":
    _watch(sys.argv[1])

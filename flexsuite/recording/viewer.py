"""Where a recording goes: the `.rrd` file, a live rerun viewer process (found or spawned), or both."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import rerun as rr

from flexsuite import atomic
from flexsuite.recording.errors import RecordingError, ViewerFallbackWarning, ViewerUnavailableError

VIEWER_PORT = 9876  # rerun's default: where spawn=True starts (or finds) a live viewer


def viewer_unavailable_reason() -> str | None:
    """Why a live rerun viewer cannot be spawned here (None if it can): no `rerun` executable, or no display."""
    if _rerun_executable() is None:
        return "the `rerun` viewer executable is not on PATH nor next to this Python"
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "there is no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def _rerun_executable() -> str | None:
    beside = Path(sys.executable).with_name("rerun")
    if beside.exists():
        return str(beside)
    return shutil.which("rerun")


def _port_open(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.settimeout(0.2)
        return sock.connect_ex(("127.0.0.1", port)) == 0


def _start_viewer(port: int, timeout: float = 15.0, grace: float = 1.5) -> str | None:
    """Starts a rerun viewer listening on `port` (or finds one already there); None once it is up and still
    alive `grace` seconds later, else why not (a viewer that cannot open a window exits soon after start)."""
    if _port_open(port):
        return None
    with tempfile.TemporaryFile() as stderr:
        proc = subprocess.Popen([_rerun_executable(), "--port", str(port), "--hide-welcome-screen"],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=stderr,
                                start_new_session=True)
        deadline = time.monotonic() + timeout
        up_since = None
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                stderr.seek(0)
                lines = [ln for ln in stderr.read().decode(errors="replace").splitlines() if ln.strip()]
                last = f": {lines[-1].strip()[-200:]}" if lines else ""
                return f"it exited with status {proc.returncode}{last}"
            if up_since is None and _port_open(port):
                up_since = time.monotonic()
            if up_since is not None and time.monotonic() - up_since >= grace:
                return None
            time.sleep(0.1)
        proc.terminate()
        return f"it did not listen on port {port} within {timeout:.0f} s"


def check_writable(path: str | os.PathLike) -> Path:
    """Creates `path`'s folder if needed and checks the file can be written; returns it as a Path.

    Raises:
      RecordingError: naming the path and the reason, if it cannot be written.
    """
    path = Path(path)
    if path.is_dir():
        raise RecordingError(f"cannot write a recording to {path}: it is a directory (give a file name, *.rrd)")
    if path.is_symlink():
        raise RecordingError(f"cannot write a recording to {path}: it is a symbolic link (a recording is never "
                             "written through a link; give the file's own path)")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic.open_append(path).close()  # O_NOFOLLOW: a link planted since is refused too
    except OSError as e:
        raise RecordingError(f"cannot write a recording to {path}: {e.strerror or e}") from e
    return path


def connect(rec: rr.RecordingStream, path: Path | None, spawn: bool) -> str | None:
    """Points `rec` at `path` and, with `spawn`, at a live viewer on `VIEWER_PORT` (started if none is up).

    Returns None when the live viewer takes the recording (or none was asked for), else why the recording
    goes to `path` only (also warned as `ViewerFallbackWarning`).

    Raises:
      ViewerUnavailableError: `spawn` without a path where no viewer can be shown or started.
    """
    if not spawn:
        rec.save(path)
        return None
    reason = viewer_unavailable_reason()
    if reason is not None:
        failure = f"no live viewer can be shown ({reason})"
        if path is None:
            raise ViewerUnavailableError(f"--spawn: no live viewer can be shown: {reason}. Record to a file "
                                         "instead and open it later with `rerun FILE.rrd`.")
    else:
        port = VIEWER_PORT
        started = _start_viewer(port)
        if started is None:
            sinks = [rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy")]
            if path is not None:
                sinks.append(rr.FileSink(path))
            rec.set_sinks(*sinks)
            return None
        failure = f"the rerun viewer did not start ({started})"
        if path is None:
            raise ViewerUnavailableError(f"--spawn: the rerun viewer did not start: {started}")
    message = f"{failure}; writing {path} instead (open it with `rerun {path}`)"
    warnings.warn(message, ViewerFallbackWarning, stacklevel=3)  # at the recorder's caller
    rec.save(path)
    return message

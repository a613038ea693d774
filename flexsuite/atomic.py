"""Writing a file safely: atomically, and never through a link someone planted at a predictable name.

Every file the toolkit writes (run directories, checkpoints' small files, result tables, reports, figures,
rollouts) is written by `replacing`: the bytes go to a new temporary file that `tempfile.mkstemp` creates in the
destination's folder (``O_CREAT | O_EXCL``, a random name, so it never opens an existing file or link, and two
writers never share one), which is fsynced and then renamed onto the destination with `os.replace`. The rename
replaces whatever is at the destination, a symlink included, instead of writing into its target, and a reader,
or a writer killed at any moment, sees the old file or the new one, never a part. Files that grow (a metrics
log) are opened by `open_append`, which refuses a link (``O_NOFOLLOW``); `read_text_no_follow` reads without
following one.

On a results folder shared by several users (a cluster's root), this is what keeps anyone who can write the
folder from making another user's process overwrite a file of theirs: a link at `x.csv` or at a fixed
temporary name `.x.csv.tmp` is replaced, or ignored, never followed.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

TEMP_SUFFIX = ".tmp"


def umask() -> int:
    """The process's umask (read without changing it for longer than the call)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def fsync_dir(folder: Path | str) -> None:
    """Make a rename in `folder` durable (POSIX: fsync the directory)."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def replacing(path: Path | str, mode: str = "wb", **open_kwargs) -> Iterator[IO]:
    """A new file object (opened with `mode`, "wb" or "w") whose contents replace `path` when the block ends
    without an exception; on an exception the temporary file is removed and `path` is as it was.

    The temporary file is `.<name>.<random>.tmp` beside `path`; its permissions are those a plain `open` would
    give (0o666 less the umask). Raises OSError as the write or the rename does."""
    if mode not in ("w", "wb"):
        raise ValueError(f"replacing writes a whole file: mode 'w' or 'wb', not {mode!r}")
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMP_SUFFIX)
    try:
        os.fchmod(fd, 0o666 & ~umask())
        with open(tmp, mode, opener=lambda *_: fd, **open_kwargs) as f:  # mkstemp's descriptor; f.name is tmp
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    fsync_dir(path.parent)


def write_bytes(path: Path | str, data: bytes) -> None:
    """Replace `path` with `data` (`replacing`)."""
    with replacing(path) as f:
        f.write(data)


def write_text(path: Path | str, text: str) -> None:
    """Replace `path` with `text`, UTF-8 (`replacing`)."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: Path | str, obj, **dump_kwargs) -> None:
    """Replace `path` with `obj` as JSON and a final newline (`json.dumps` with `dump_kwargs`)."""
    write_text(path, json.dumps(obj, **dump_kwargs) + "\n")


def savefig(fig, path: Path | str, **savefig_kwargs) -> None:
    """`fig.savefig` into a temporary file renamed onto `path` (the format from `path`'s suffix, as matplotlib
    infers it for a file name)."""
    path = Path(path)
    fmt = savefig_kwargs.pop("format", None) or path.suffix.lstrip(".") or None
    with replacing(path) as f:
        fig.savefig(f, format=fmt, **savefig_kwargs)


def _opener(extra: int):
    """An `open` opener adding `extra` flags (the file object keeps the path as its name)."""
    return lambda path, flags: os.open(path, flags | extra, 0o666)


def new_file(path: Path | str) -> IO[bytes]:
    """A file that did not exist, opened for writing bytes (``O_CREAT | O_EXCL | O_NOFOLLOW``); OSError
    (EEXIST) where anything, a link included, is at `path`."""
    return open(path, "wb", opener=_opener(os.O_EXCL | os.O_NOFOLLOW))


def open_append(path: Path | str) -> IO[bytes]:
    """`path` opened for appending bytes, created if missing (0o666 less the umask); OSError (ELOOP) where
    `path` is a symlink: a log is never extended through a link."""
    return open(path, "ab", opener=_opener(os.O_NOFOLLOW))


def read_text_no_follow(path: Path | str) -> str:
    """The text of `path`; OSError (ELOOP) where it is a symlink."""
    with open(path, "rb", opener=_opener(os.O_NOFOLLOW)) as f:
        return f.read().decode("utf-8", errors="replace")


def is_temporary(name: str) -> bool:
    """True for the name of a temporary file `replacing` makes (`.<name>.<random>.tmp`), left by a writer
    killed before its rename."""
    return name.startswith(".") and name.endswith(TEMP_SUFFIX)

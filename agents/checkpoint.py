"""Atomic checkpoints: write everything into a fresh directory, fsync, then swap a symlink onto it.

A checkpoint `run_dir/latest` (or `best`) is a symlink to a hidden directory `run_dir/.latest-<n>` holding
`arrays.npz` files and a `meta.json` with their SHA-256 digests. The new directory is complete and fsynced
before `os.replace` swaps the link (atomic on POSIX), so a reader, or a run killed with SIGKILL at any moment,
sees either the old checkpoint or the new one, never a mix. Leftovers of a killed write are removed on the next
write. A checkpoint whose files are missing or do not match their digests raises `CheckpointError`.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
from pathlib import Path

import jax
import numpy as np

META = "meta.json"
# Tests set this to "<name>:<k>" to SIGKILL the process in the middle of writing the k-th `name` checkpoint
# (after its first file is written, before the link is swapped).
CRASH_ENV = "FLEXSUITE_CRASH_IN_CHECKPOINT"
_writes: dict[str, int] = {}


class CheckpointError(ValueError):
    """A checkpoint that is missing, incomplete, corrupt or from another run."""


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def tree_to_arrays(tree, prefix: str) -> dict[str, np.ndarray]:
    """Flatten a pytree into {prefix + keypath: array} (keypaths are stable for the same structure)."""
    leaves = jax.tree_util.tree_flatten_with_path(jax.device_get(tree))[0]
    return {prefix + jax.tree_util.keystr(path): np.asarray(leaf) for path, leaf in leaves}


def arrays_to_tree(arrays, template, prefix: str):
    """Rebuild a pytree shaped like `template` from `tree_to_arrays` output, checking keys, shapes, dtypes."""
    leaves = jax.tree_util.tree_flatten_with_path(template)[0]
    out = []
    for path, leaf in leaves:
        key = prefix + jax.tree_util.keystr(path)
        if key not in arrays:
            raise CheckpointError(f"checkpoint lacks array {key!r} (saved with another network configuration?)")
        arr = arrays[key]
        want = np.asarray(leaf)
        if arr.shape != want.shape or arr.dtype != want.dtype:
            raise CheckpointError(f"checkpoint array {key!r} is {arr.dtype}{arr.shape}, expected "
                                  f"{want.dtype}{want.shape} (saved with another task or network size?)")
        out.append(arr)
    return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(template), out)


def write(run_dir: Path, name: str, arrays: dict[str, dict[str, np.ndarray]], meta: dict) -> Path:
    """Atomically replace `run_dir/name` with a checkpoint of `arrays` ({file stem: {key: array}}) + `meta`."""
    run_dir = Path(run_dir)
    for stale in run_dir.glob(f".{name}.tmp-*"):  # left by a killed writer: a directory or a link
        if stale.is_symlink():
            stale.unlink()
        else:
            shutil.rmtree(stale, ignore_errors=True)
    link = run_dir / name
    old_target = Path(os.readlink(link)).name if link.is_symlink() else None
    n = 0 if old_target is None else int(old_target.rsplit("-", 1)[1]) + 1
    tmp = run_dir / f".{name}.tmp-{os.getpid()}"
    tmp.mkdir()
    digests = {}
    crash = os.environ.get(CRASH_ENV, "")
    _writes[name] = _writes.get(name, 0) + 1
    for i, (stem, arrs) in enumerate(arrays.items()):
        path = tmp / f"{stem}.npz"
        with open(path, "wb") as f:
            np.savez(f, **arrs)
            f.flush()
            os.fsync(f.fileno())
        digests[path.name] = _sha256(path)
        if i == 0 and crash == f"{name}:{_writes[name]}":
            os.kill(os.getpid(), signal.SIGKILL)
    meta = {**meta, "files": digests}
    with open(tmp / META, "w") as f:
        json.dump(meta, f, indent=1, sort_keys=True)
        f.flush()
        os.fsync(f.fileno())
    _fsync_path(tmp)
    final = run_dir / f".{name}-{n:06d}"
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    tmp_link = run_dir / f".{name}.tmp-link-{os.getpid()}"
    if tmp_link.is_symlink() or tmp_link.exists():
        tmp_link.unlink()
    os.symlink(final.name, tmp_link)
    os.replace(tmp_link, link)
    _fsync_path(run_dir)
    for old in run_dir.glob(f".{name}-*"):
        if old.name != final.name:
            shutil.rmtree(old, ignore_errors=True)
    return final


def exists(run_dir: Path, name: str) -> bool:
    return (Path(run_dir) / name).exists()


def read(run_dir: Path, name: str) -> tuple[dict[str, dict[str, np.ndarray]], dict]:
    """({file stem: {key: array}}, meta) of `run_dir/name`; CheckpointError if missing or corrupt."""
    path = Path(run_dir) / name
    if not path.exists():
        raise CheckpointError(f"no checkpoint {name!r} in {run_dir} (missing {path})")
    try:
        with open(path / META) as f:
            meta = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        raise CheckpointError(f"checkpoint {path} is corrupt: cannot read {META} ({e})") from e
    arrays = {}
    for fname, digest in meta.get("files", {}).items():
        fpath = path / fname
        try:
            actual = _sha256(fpath)
        except OSError as e:
            raise CheckpointError(f"checkpoint {path} is incomplete: {fname} is missing ({e})") from e
        if actual != digest:
            raise CheckpointError(f"checkpoint {path} is corrupt: {fname} does not match its SHA-256 digest")
        try:
            with np.load(fpath, allow_pickle=False) as z:
                arrays[fpath.stem] = {k: z[k] for k in z.files}
        except Exception as e:
            raise CheckpointError(f"checkpoint {path} is corrupt: cannot load {fname} ({e})") from e
    return arrays, meta

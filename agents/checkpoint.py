"""Atomic checkpoints: write everything into a fresh directory, fsync, then swap a symlink onto it.

A checkpoint `run_dir/latest` (or `best`) is a symlink to a hidden directory `run_dir/.latest-<n>` holding
`arrays.npz` files, a `meta.json` with their SHA-256 digests and `meta.json.sha256`, the digest of `meta.json`'s
bytes (so an edited counter or metrics offset is caught too). `meta.json` says `"format": 2` since the digest
was added; a checkpoint without the digest is accepted only where its `meta.json` has no `format` (written
before), and refused where it has one (the digest was removed). The new directory is complete and fsynced
before `os.replace` swaps the link (atomic on POSIX), so a reader, or a run killed with SIGKILL at any moment,
sees either the old checkpoint or the new one, never a mix. Leftovers of a killed write are removed on the next
write. The temporary directory and link get random names (`tempfile.mkdtemp`), the files in it are created
with `O_EXCL | O_NOFOLLOW` (`flexsuite.atomic.new_file`), and a link planted at the next `.<name>-<n>` is
removed, never followed. A checkpoint whose files are missing or do not match their digests raises
`CheckpointError`; so does a write that fails (a full disk), after removing its partial directory: the previous
checkpoint stays intact.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import secrets
import shutil
import tempfile
from pathlib import Path

import jax
import numpy as np

from agents.faults import NO_FAULTS, Faults
from flexsuite import atomic

META = "meta.json"
META_DIGEST = "meta.json.sha256"
FORMAT = 2  # meta.json's "format": 2 since META_DIGEST exists; older checkpoints have no "format"


class CheckpointError(ValueError):
    """A checkpoint that is missing, incomplete, corrupt or from another run."""


class CheckpointWriteError(CheckpointError):
    """A checkpoint that could not be written (a full disk, say); the previous one is intact."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _write_synced(path: Path, data: bytes) -> None:
    with atomic.new_file(path) as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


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


def write(run_dir: Path, name: str, arrays: dict[str, dict[str, np.ndarray]], meta: dict,
          faults: Faults = NO_FAULTS, keep_previous: bool = False) -> Path:
    """Atomically replace `run_dir/name` with a checkpoint of `arrays` ({file stem: {key: array}}) + `meta`.
    `faults.point("checkpoint_file_written", ...)` is called after each array file (`agents.faults`).
    `keep_previous` keeps the checkpoint it replaces (the directory `previous` names) until `drop_previous`, so
    that several run directories checkpointed together can all go back to one step (`rollback`)."""
    run_dir = Path(run_dir)
    for stale in run_dir.glob(f".{name}.tmp-*"):  # left by a killed writer: a directory or a link
        if stale.is_symlink():
            stale.unlink()
        else:
            shutil.rmtree(stale, ignore_errors=True)
    link = run_dir / name
    old_target = Path(os.readlink(link)).name if link.is_symlink() else None
    n = 0 if old_target is None else int(old_target.rsplit("-", 1)[1]) + 1
    tmp = tmp_link = None
    final = run_dir / f".{name}-{n:06d}"
    try:
        # New names no one can have planted anything at (mkdtemp: O_EXCL semantics, a random suffix).
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}.tmp-", dir=run_dir))
        tmp_link = run_dir / f".{name}.tmp-link-{secrets.token_hex(8)}"
        digests = {}
        for i, (stem, arrs) in enumerate(arrays.items()):
            path = tmp / f"{stem}.npz"
            with atomic.new_file(path) as f:
                np.savez(f, **arrs)
                f.flush()
                os.fsync(f.fileno())
            digests[path.name] = _sha256(path)
            faults.point("checkpoint_file_written", checkpoint=name, index=i)
        meta_bytes = json.dumps({**meta, "files": digests, "format": FORMAT}, indent=1, sort_keys=True).encode()
        _write_synced(tmp / META, meta_bytes)
        _write_synced(tmp / META_DIGEST, (hashlib.sha256(meta_bytes).hexdigest() + "\n").encode())
        os.chmod(tmp, 0o777 & ~atomic.umask())  # mkdtemp's 0o700 while it was written
        atomic.fsync_dir(tmp)
        if final.is_symlink():  # planted: removed, never followed
            final.unlink()
        elif final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        _point(link, final.name, tmp_link)
    except OSError as e:
        for leftover in (tmp, tmp_link):
            if leftover is None:
                continue
            if leftover.is_symlink():
                leftover.unlink()
            elif leftover.exists():
                shutil.rmtree(leftover, ignore_errors=True)
        if final.exists() and not (link.is_symlink() and os.readlink(link) == final.name):
            shutil.rmtree(final, ignore_errors=True)
        hint = " (the disk is full)" if e.errno == errno.ENOSPC else ""
        raise CheckpointWriteError(f"cannot write checkpoint {link}: {e.strerror or e}{hint}; the previous {name}/ "
                              "is intact") from e
    atomic.fsync_dir(run_dir)
    keep = {final.name, old_target} if keep_previous else {final.name}
    for old in run_dir.glob(f".{name}-*"):
        if old.name not in keep:
            shutil.rmtree(old, ignore_errors=True)
    return final


def _point(link: Path, target: str, tmp_link: Path) -> None:
    """Atomically make the symlink `link` point at `target` (a sibling's name): a new link at `tmp_link`, then
    `os.replace` onto `link`, so a reader sees the old target or the new one, never neither."""
    if os.path.lexists(tmp_link):
        tmp_link.unlink()
    os.symlink(target, tmp_link)
    os.replace(tmp_link, link)


def _generations(run_dir: Path, name: str) -> list[Path]:
    """The hidden directories of checkpoint `name`, oldest first."""
    return sorted(p for p in Path(run_dir).glob(f".{name}-*") if p.is_dir() and p.name.rsplit("-", 1)[1].isdigit())


def previous(run_dir: Path, name: str) -> Path | None:
    """The checkpoint directory `write(..., keep_previous=True)` kept beside `run_dir/name`, or None."""
    link = Path(run_dir) / name
    current = os.readlink(link) if link.is_symlink() else None
    older = [p for p in _generations(run_dir, name) if p.name != current]
    return older[-1] if older else None


def drop_previous(run_dir: Path, name: str) -> None:
    """Remove the checkpoints kept beside `run_dir/name` (all but the one it points to)."""
    link = Path(run_dir) / name
    current = os.readlink(link) if link.is_symlink() else None
    for old in _generations(run_dir, name):
        if old.name != current:
            shutil.rmtree(old, ignore_errors=True)
    atomic.fsync_dir(run_dir)


def rollback(run_dir: Path, name: str, keep_in: Path | None = None) -> None:
    """Point `run_dir/name` back at the checkpoint `write(..., keep_previous=True)` kept (atomically, as `write`
    swaps), then remove the newer one, or move it into the directory `keep_in` (made if missing) where given;
    CheckpointError where none was kept."""
    run_dir = Path(run_dir)
    older = previous(run_dir, name)
    if older is None:
        raise CheckpointError(f"{run_dir / name} has no earlier checkpoint to go back to")
    link = run_dir / name
    newer = os.readlink(link) if link.is_symlink() else None
    _point(link, older.name, run_dir / f".{name}.tmp-link-{secrets.token_hex(8)}")
    atomic.fsync_dir(run_dir)
    if newer is None:
        return
    if keep_in is None:
        shutil.rmtree(run_dir / newer, ignore_errors=True)
    else:
        Path(keep_in).mkdir(exist_ok=True)
        os.replace(run_dir / newer, Path(keep_in) / newer)


def exists(run_dir: Path, name: str) -> bool:
    return (Path(run_dir) / name).exists()


def read_meta(run_dir: Path, name: str, target: Path | None = None) -> dict:
    """The meta.json of checkpoint `run_dir/name` (or of its hidden directory `target`), its digest checked,
    without reading the arrays; CheckpointError if missing or corrupt."""
    path = target if target is not None else Path(run_dir) / name
    if path.is_symlink() and not path.exists():
        raise CheckpointError(f"no checkpoint {name!r} in {run_dir}: {path} points to a missing directory "
                              f"({os.readlink(path)}); nothing was changed")
    if not path.exists():
        raise CheckpointError(f"no checkpoint {name!r} in {run_dir} (missing {path})")
    try:
        meta_bytes = (path / META).read_bytes()
    except OSError as e:
        raise CheckpointError(f"checkpoint {path} is corrupt: cannot read {META} ({e})") from e
    digest_path = path / META_DIGEST
    has_digest = digest_path.exists()
    if has_digest and digest_path.read_text().strip() != hashlib.sha256(meta_bytes).hexdigest():
        raise CheckpointError(f"checkpoint {path} is corrupt: {path / META} does not match its SHA-256 digest "
                              f"({META_DIGEST}): it was edited or damaged")
    try:
        meta = json.loads(meta_bytes)
    except ValueError as e:
        raise CheckpointError(f"checkpoint {path} is corrupt: cannot read {META} ({e})") from e
    if not isinstance(meta, dict):
        raise CheckpointError(f"checkpoint {path} is corrupt: {META} is not a JSON object")
    if not has_digest and "format" in meta:  # written with a digest, which is gone
        raise CheckpointError(f"checkpoint {path} is incomplete: {META_DIGEST} is missing")
    return meta


def read(run_dir: Path, name: str, target: Path | None = None,
         load: bool = True) -> tuple[dict[str, dict[str, np.ndarray]], dict]:
    """({file stem: {key: array}}, meta) of `run_dir/name` (or of its hidden directory `target`, a kept
    previous one, say); CheckpointError if missing or corrupt. `load` False checks every file's digest
    without loading the arrays (the dict is then empty)."""
    path = target if target is not None else Path(run_dir) / name
    meta = read_meta(run_dir, name, target)
    arrays = {}
    for fname, digest in meta.get("files", {}).items():
        fpath = path / fname
        try:
            actual = _sha256(fpath)
        except OSError as e:
            raise CheckpointError(f"checkpoint {path} is incomplete: {fname} is missing ({e})") from e
        if actual != digest:
            raise CheckpointError(f"checkpoint {path} is corrupt: {fname} does not match its SHA-256 digest")
        if not load:
            continue
        try:
            with np.load(fpath, allow_pickle=False) as z:
                arrays[fpath.stem] = {k: z[k] for k in z.files}
        except Exception as e:
            raise CheckpointError(f"checkpoint {path} is corrupt: cannot load {fname} ({e})") from e
    return arrays, meta

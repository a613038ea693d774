"""`Rollouts` as ``.npz`` files: `save_rollouts` and `load_rollouts`.

    save_rollouts(data, "rollouts_flex_reacher_flex4.npz")
    data = load_rollouts("rollouts_flex_reacher_flex4.npz")   # equal arrays (dtypes included), equal meta

Layout (``np.savez_compressed``, no pickles): ``header``, a JSON string with ``format`` (`FORMAT`),
``version`` (`VERSION`), ``samples`` (N), the observation and position keys in order, ``meta`` and
``constant``; the arrays ``observation_<i>`` and ``position_<i>`` (i-th key of the header, (N, width)),
``reward`` (N,), ``episode`` and ``step`` (N,) int64. Keys are stored by index because observation keys hold
"/" ("flex_arm/base_angle").
"""

from __future__ import annotations

import json
import os
import zipfile

import numpy as np

from analysis.rollouts import Rollouts
from flexsuite import atomic

FORMAT = "flexsuite.rollouts"
VERSION = 1


def save_rollouts(data: Rollouts, path: str | os.PathLike, overwrite: bool = False) -> str:
    """Writes ``data`` to ``path`` (``np.savez_compressed``; ".npz" is appended where it is missing, as numpy
    does); returns the path written.

    Raises:
      ValueError: the file exists and ``overwrite`` is False, or a meta value JSON cannot hold (meta holds
        strings and numbers).
    """
    path = os.fspath(path)
    path = path if path.endswith(".npz") else path + ".npz"
    if os.path.exists(path) and not overwrite:
        raise ValueError(f"{path!r} exists; remove it, choose another path, or pass overwrite=True.")
    try:
        header = json.dumps(dict(format=FORMAT, version=VERSION, samples=len(data),
                                 observations=list(data.observations), positions=list(data.positions), meta=data.meta,
                                 constant={k: list(v) for k, v in data.constant.items()}))
    except TypeError as error:
        raise ValueError(f"rollouts meta must be JSON values (strings, numbers): {error}") from error
    arrays = {f"observation_{i}": v for i, v in enumerate(data.observations.values())}
    arrays |= {f"position_{i}": v for i, v in enumerate(data.positions.values())}
    with atomic.replacing(path) as f:  # a file object: numpy appends no suffix
        np.savez_compressed(f, header=np.array(header), reward=data.reward, episode=data.episode, step=data.step,
                            **arrays)
    return path


def read_header(path: str | os.PathLike) -> dict:
    """The header of a rollouts file (`save_rollouts`) without its arrays.

    Raises:
      ValueError: ``path`` does not exist or is not a rollouts file of this `VERSION`.
    """
    if not os.path.isfile(path):
        raise ValueError(f"{os.fspath(path)!r} does not exist (or is not a file).")
    try:
        with np.load(path, allow_pickle=False) as f:
            header = json.loads(str(f["header"]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as error:
        raise ValueError(f"{os.fspath(path)!r} is not a rollouts file (save_rollouts writes them): "
                         f"{type(error).__name__}: {error}") from error
    if not isinstance(header, dict) or header.get("format") != FORMAT or header.get("version") != VERSION:
        raise ValueError(f"{os.fspath(path)!r} is not a {FORMAT} file of version {VERSION}.")
    return header


def load_rollouts(path: str | os.PathLike) -> Rollouts:
    """The `Rollouts` `save_rollouts` wrote to ``path``.

    Raises:
      ValueError: ``path`` does not exist, is not a rollouts file, or its arrays do not match its header.
    """
    header = read_header(path)
    try:
        with np.load(path, allow_pickle=False) as f:
            observations = {k: f[f"observation_{i}"] for i, k in enumerate(header["observations"])}
            positions = {k: f[f"position_{i}"] for i, k in enumerate(header["positions"])}
            reward, episode, step = f["reward"], f["episode"], f["step"]
    except (KeyError, ValueError) as error:
        raise ValueError(f"{os.fspath(path)!r} is a damaged rollouts file: {error}") from error
    n = reward.shape[0]
    if any(a.shape[0] != n for a in (*observations.values(), *positions.values(), episode, step)):
        raise ValueError(f"{os.fspath(path)!r} is a damaged rollouts file: its arrays have different lengths.")
    return Rollouts(observations, positions, reward, episode, step, dict(header["meta"]),
                    {k: tuple(v) for k, v in header["constant"].items()})

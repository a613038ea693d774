"""Resampling by whole episodes: the shuffle null, the episode-block bootstrap and half-samples.

Rollouts are autocorrelated in time, so every resample moves whole episodes: a shuffle re-pairs one episode's
X with another episode's Y (`episode_permutation`), a bootstrap resample draws episodes with replacement
(`block_bootstrap`), a half-sample draws half of them without (`block_halfsample`). `null_and_interval` runs
an estimator over them and returns the null, the null-corrected estimate and its interval.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np


def episode_blocks(episodes: np.ndarray) -> list[np.ndarray]:
    """Sample indices of each episode, in order of first appearance."""
    _, first, inv = np.unique(episodes, return_index=True, return_inverse=True)
    order = np.argsort(first)
    groups = np.argsort(inv, kind="stable")
    bounds = np.cumsum(np.bincount(inv))
    blocks = np.split(groups, bounds[:-1])
    return [blocks[i] for i in order]


def episode_permutation(blocks: Sequence[np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """Sample indices that re-pair every episode's X with the Y of another whole episode.

    Sample t of episode i is paired with sample t of episode pi(i), pi a random derangement within each group
    of equal-length episodes, so the within-episode autocorrelation of each variable is kept and only the
    pairing between X and Y is destroyed. A derangement, because with few episodes a plain permutation leaves
    some paired with themselves and their real dependence leaks into the null. Episodes whose length no
    other episode shares are deranged among themselves (or, if only one, paired with a random other
    episode), taking sample ``t mod L`` of an episode of length L: then the result is not a permutation
    and Y's marginal changes slightly (callers recount it; see `is_permutation`).
    """
    n = sum(len(b) for b in blocks)
    perm = np.empty(n, dtype=np.int64)
    by_len: dict[int, list[int]] = {}
    for i, b in enumerate(blocks):
        by_len.setdefault(len(b), []).append(i)
    odd = [m[0] for m in by_len.values() if len(m) == 1]
    for members in by_len.values():
        if len(members) > 1:
            table = np.stack([blocks[i] for i in members])  # (episodes, length) sample indices
            order = _derangement(np.arange(len(members)), rng)
            perm[table] = table[order]
    if len(odd) == 1 and len(blocks) > 1:
        others = [i for i in range(len(blocks)) if i != odd[0]]
        sources = [others[int(rng.integers(len(others)))]]
    else:
        sources = list(_derangement(np.asarray(odd, dtype=np.int64), rng))
    for dst, src in zip(odd, sources, strict=True):
        b_dst, b_src = blocks[dst], blocks[src]
        perm[b_dst] = b_src[np.arange(len(b_dst)) % len(b_src)]
    return perm


def is_permutation(index: np.ndarray) -> bool:
    """Whether an index array of length n uses each of 0..n-1 exactly once."""
    return bool(np.all(np.bincount(index, minlength=index.size) == 1))


def _derangement(members: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random permutation of ``members`` without fixed points (rejection; ~e tries)."""
    if members.size < 2:
        return members
    while True:
        shuffled = rng.permutation(members)
        if not np.any(shuffled == members):
            return shuffled


def block_bootstrap(blocks: Sequence[np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """Sample indices of a bootstrap resample: episodes drawn with replacement, kept whole."""
    pick = rng.integers(0, len(blocks), size=len(blocks))
    return np.concatenate([blocks[i] for i in pick])


def block_halfsample(blocks: Sequence[np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """Sample indices of a half-sample: half of the episodes drawn without replacement, kept whole.

    For estimators that duplicated samples would break (nearest-neighbour distances of zero): the spread of
    half-sample estimates around their mean estimates the full sample's standard error (half-sampling,
    McCarthy 1969; the finite-population factor 1 - 1/2 cancels the halved sample size).
    """
    pick = rng.choice(len(blocks), size=max(1, len(blocks) // 2), replace=False)
    return np.concatenate([blocks[i] for i in np.sort(pick)])


def interval(point: float, replicates: np.ndarray, confidence: float) -> tuple[float, float]:
    """Basic-bootstrap style interval: the replicates' spread about their mean, reflected onto ``point``."""
    if replicates.size == 0:
        return math.nan, math.nan
    a = (1 - confidence) / 2
    lo_q, hi_q = np.quantile(replicates, [a, 1 - a])
    centre = float(np.mean(replicates))
    return point - (hi_q - centre), point + (centre - lo_q)


def null_and_interval(
    stat: Callable[[np.ndarray | None, np.ndarray | None], float],
    permuted: Callable[[np.ndarray], float],
    estimate: float,
    blocks: list[np.ndarray],
    n_null: int,
    n_boot: int,
    ci_method: str,
    confidence: float,
    rng: np.random.Generator,
) -> tuple[float, float, float, float, float]:
    """(null_mean, null_std, corrected, ci_low, ci_high) in the units of ``stat`` (bits).

    ``permuted(perm)`` is the estimate with Y re-indexed by an episode shuffle, run ``n_null`` times;
    ``stat(ix, iy)`` the estimate on resampled indices, run ``n_boot`` times on episode-block resamples
    (``ci_method`` "bootstrap" or "halfsample"); the interval is `interval` about ``corrected``.
    """
    nulls = np.array([permuted(episode_permutation(blocks, rng)) for _ in range(n_null)])
    null_mean = float(nulls.mean()) if n_null else math.nan
    null_std = float(nulls.std(ddof=1)) if n_null > 1 else math.nan
    corrected = estimate - null_mean if n_null else estimate
    resample = block_bootstrap if ci_method == "bootstrap" else block_halfsample
    reps = []
    for _ in range(n_boot):
        idx = resample(blocks, rng)
        reps.append(stat(idx, idx))
    lo, hi = interval(corrected, np.asarray(reps), confidence)
    return null_mean, null_std, corrected, lo, hi


def resampling_warnings(blocks: list[np.ndarray], n_null: int, n_boot: int) -> list[str]:
    """Messages about a coarse null or interval: few episodes, or many samples in episodes of a unique length."""
    out = []
    if (n_null or n_boot) and len(blocks) < 10:
        out.append(f"only {len(blocks)} episodes: the shuffle null and the interval are coarse")
    if n_null:
        lengths = np.array([len(b) for b in blocks])
        _, inv, cnt = np.unique(lengths, return_inverse=True, return_counts=True)
        alone = int(lengths[cnt[inv] == 1].sum())
        if alone > lengths.sum() / 10:
            out.append(
                f"{alone} of {int(lengths.sum())} samples are in episodes of a unique length: the shuffle pairs "
                "them with other episodes' Y wrapped around in time"
            )
    return out

"""The Kraskov-Stoegbauer-Grassberger k-nearest-neighbour mutual information estimator (KSG, algorithm 1).

Kraskov, Stoegbauer & Grassberger, "Estimating mutual information", Phys. Rev. E 69, 066138 (2004), eq. 8:

    I(X; Y) = psi(k) + psi(N) - < psi(n_x + 1) + psi(n_y + 1) >

where, for each sample i, eps_i is the max-norm distance to its k-th neighbour in the joint space (X, Y) and
n_x(i), n_y(i) count the other samples strictly closer than eps_i in X and in Y alone. It needs no bins, its
bias for independent variables is close to 0 and small for smooth densities, and it handles continuous
multivariate X and Y: the headline number for sensor data. Results are in bits.

Before the search each column is transformed. The default, ``transform="gauss"``, replaces a column by the
standard-normal quantiles of its ranks (a Gaussian copula transform): the estimate becomes exactly invariant
to strictly monotone maps of any column, heavy-tailed signals such as contact spikes in accelerometers stop
dominating the max-norm, and Gaussian data keep their shape (on 4-D x 2-D Gaussians it is as accurate as
standardising). ``"rank"`` (centred ranks over N, the empirical copula; invariant too, but biased low by
about 0.02-0.03 bits there), ``"standardize"`` (divide by the standard deviation) and ``"none"`` are
available. Columns holding repeated values (a sparse reward, a saturated sensor) then get a jitter of 1e-10
(standard deviation, after the transform) that breaks the ties Kraskov et al. assume absent (they would give
zero distances); continuous columns get none. Equal distances between distinct points (the Gaussianised
ranks of a column lie on a fixed lattice) need no jitter: eps and the strict counts are well defined.
Needs scipy (``scipy.spatial.cKDTree``).

`mixed_ksg_mutual_information` is the estimator of Gao, Kannan, Oh & Viswanath, "Estimating mutual information
for discrete-continuous mixtures" (NeurIPS 2017, algorithm 1), for variables with atoms (a reward that is often
exactly 0, a saturated sensor): where the k-th neighbour distance is 0 (ties), k is replaced by the number of
samples tied with sample i, and the counts include the samples at distance eps. It takes no jitter: ties are
what it is built for. On continuous data it is KSG up to ``log`` for ``digamma`` and ``<=`` for ``<``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import digamma, ndtri
from scipy.stats import rankdata

from analysis.mi.checks import as_samples, check_pair

__all__ = ["ksg_mutual_information", "mixed_ksg_mutual_information", "prepare"]


def _transform(a: np.ndarray, transform: str) -> np.ndarray:
    if transform in ("gauss", "rank"):
        # Centred average ranks are exact multiples of 1/2 and flip sign exactly when a column is reversed, so
        # both transforms are exactly invariant to strictly increasing and decreasing maps.
        n = a.shape[0]
        c = rankdata(a, axis=0, method="average") - (n + 1) / 2
        if transform == "rank":
            return c / n
        return np.sign(c) * ndtri((np.abs(c) + n / 2) / n)
    if transform == "standardize":
        return (a - a.mean(axis=0)) / a.std(axis=0)
    if transform == "none":
        return a
    raise ValueError(f"transform must be 'gauss', 'rank', 'standardize' or 'none'; got {transform!r}.")


def prepare(
    x: object, y: object, *, transform: str = "gauss", jitter: float = 1e-10, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Validated, transformed copies of x and y, ready for ``ksg_mutual_information(..., transform="none")``.

    Columns with repeated values get the tie-breaking jitter; the others none, so that for continuous data the
    estimate is a deterministic function of the sample set (exactly symmetric, independent of sample order).
    """
    x, y = check_pair(x, y)
    rng = np.random.default_rng(seed)
    out = []
    for a in (x, y):
        tied = [j for j in range(a.shape[1]) if np.unique(a[:, j]).size < a.shape[0]]
        a = _transform(a, transform)
        if jitter and tied:
            a[:, tied] += jitter * rng.standard_normal((a.shape[0], len(tied)))
        out.append(np.ascontiguousarray(a))
    return out[0], out[1]


def _inputs(x: object, y: object, k: int, transform: str, jitter: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ValueError(f"k must be an integer >= 1; got {k!r}.")
    if transform == "none" and jitter == 0.0:
        x, y = as_samples(x, "x"), as_samples(y, "y")
        if x.shape[0] != y.shape[0]:
            raise ValueError(f"x and y must have the same number of samples; got {x.shape[0]} and {y.shape[0]}.")
    else:
        x, y = prepare(x, y, transform=transform, jitter=jitter, seed=seed)
    if x.shape[0] <= k + 1:
        raise ValueError(f"too few samples for KSG with k={k}: got {x.shape[0]}, need more than {k + 1}.")
    return x, y


def _count_within(a: np.ndarray, r: np.ndarray, workers: int) -> np.ndarray:
    """Per sample, the other samples of ``a`` within max-norm distance <= r (a sorted search for one column)."""
    if a.shape[1] == 1:
        s = np.sort(a[:, 0])
        return np.searchsorted(s, a[:, 0] + r, "right") - np.searchsorted(s, a[:, 0] - r, "left") - 1
    return cKDTree(a).query_ball_point(a, r, p=math.inf, return_length=True, workers=workers) - 1


def mixed_ksg_mutual_information(
    x: object,
    y: object,
    k: int = 3,
    *,
    transform: str = "gauss",
    workers: int = 1,
) -> float:
    """I(X; Y) in bits by the mixed discrete-continuous estimator of Gao et al. (NeurIPS 2017, algorithm 1):

        I = < psi(k_i) + log N - log(n_x(i) + 1) - log(n_y(i) + 1) >

    with rho_i the max-norm distance to the k-th neighbour in (X, Y), k_i = k where rho_i > 0 and the number
    of samples at distance 0 where rho_i = 0, and n_x(i), n_y(i) the other samples within distance <= rho_i in
    X and in Y alone. Consistent where X, Y or both have atoms. No jitter; ``transform`` as in
    `ksg_mutual_information` (average ranks keep ties tied).

    Raises:
      ValueError: bad input (see `analysis.mi.checks.check_pair`), k < 1 or N <= k + 1.
    """
    x, y = _inputs(x, y, k, transform, 0.0, 0)
    n = x.shape[0]
    z = np.concatenate([x, y], axis=1)
    tree = cKDTree(z)
    dist, _ = tree.query(z, k=k + 1, p=math.inf, workers=workers)
    rho = dist[:, k]
    k_i = np.full(n, float(k))
    tied = rho == 0
    if tied.any():
        k_i[tied] = tree.query_ball_point(z[tied], 0.0, p=math.inf, return_length=True, workers=workers) - 1
    nx = _count_within(x, rho, workers)
    ny = _count_within(y, rho, workers)
    nats = np.mean(digamma(k_i) + math.log(n) - np.log(nx + 1.0) - np.log(ny + 1.0))
    return float(nats / math.log(2))


def ksg_mutual_information(
    x: object,
    y: object,
    k: int = 3,
    *,
    transform: str = "gauss",
    jitter: float = 1e-10,
    seed: int = 0,
    workers: int = 1,
) -> float:
    """I(X; Y) in bits by KSG algorithm 1 with max-norm neighbourhoods.

    Args:
      x, y: samples, shape (N,) or (N, d).
      k: neighbours (Kraskov et al. recommend 2-4; larger k lowers variance and raises bias).
      transform: "gauss" (default), "rank", "standardize" or "none" (see the module docstring).
      jitter: standard deviation of the tie-breaking noise added, after the transform, to columns with
        repeated values (0: none).
      seed: seeds the jitter.
      workers: threads for the neighbour searches (scipy's ``workers``; -1 for all cores).

    Raises:
      ValueError: bad input (see `analysis.mi.checks.check_pair`), k < 1 or N <= k + 1.
    """
    x, y = _inputs(x, y, k, transform, jitter, seed)
    n = x.shape[0]
    z = np.concatenate([x, y], axis=1)
    dist, _ = cKDTree(z).query(z, k=k + 1, p=math.inf, workers=workers)
    eps = dist[:, k]
    # Strictly closer than eps: shrink the radius by one ulp (query_ball_point counts distance <= r).
    r = np.nextafter(eps, 0)
    nx = cKDTree(x).query_ball_point(x, r, p=math.inf, return_length=True, workers=workers) - 1
    ny = cKDTree(y).query_ball_point(y, r, p=math.inf, return_length=True, workers=workers) - 1
    nats = digamma(np.array(k)) + digamma(np.array(n)) - np.mean(digamma(nx + 1.0) + digamma(ny + 1.0))
    return float(nats / math.log(2))

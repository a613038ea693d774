"""A cross-validated decoder lower bound on I(X; Y): predict Y from X on held-out episodes, bound with the error.

Derivation (docs/mutual_information.md, "The decoder bound"). Let Yg be Y with each column replaced by the
standard-normal quantiles of its ranks, ties broken at random (`gaussianize`): a per-column strictly
increasing map, plus, where Y has ties, noise independent of X, so I(X; Yg) <= I(X; Y) (data processing), and
each column of Yg is N(0, 1). Let g be a decoder fitted on other episodes than the ones it is evaluated on
(so g is a fixed function there) and E = Yg - g(X) its held-out error, of covariance S. Then

    I(X; Yg) >= I(g(X); Yg)                          data processing
             = h(Yg) - h(Yg | g(X))
             >= h(Yg) - h(E)                           conditioning reduces entropy; h(Yg - g | g) = h(Yg | g)
             >= h(Yg) - (1/2) log((2 pi e)^d det S)    the Gaussian has the most entropy for a covariance

and h(Yg) = (d / 2) log(2 pi e) - TC(Yg), TC the total correlation of Yg's columns (0 for one column, so the
bound is then exact in its terms; for d = 2, TC = I(Yg_1; Yg_2), estimated by KSG in two dimensions). h(Yg) is
the same for every observation of one Y, so the bound ranks sensor sets by det S alone: by how well each
set's decoder predicts. Where Y's columns are nearly dependent (the rigid arm's tip lies on a circle, so
TC is infinite and its estimate is large), the joint bound is useless; each column alone gives
I(X; Y) >= I(X; Yg_j) >= -(1/2) log2 var(E_j), exact, and the reported bound is the largest of the joint bound
and the column bounds (a maximum of lower bounds is a lower bound). A superset's bound is computed on the
superset, so it is at least the subset's where
its decoder is at least as good (an MLP can ignore inputs it does not need).

Decoders (pure functions of training and test arrays): `fit_predict_mlp`, a small JAX + optax MLP (two
hidden layers, Adam, early stopping on a tenth of the training episodes), and `fit_predict_knn`, k-nearest-
neighbour regression (scipy's cKDTree on standardised inputs). `decoder_bound` runs the cross-validation
by episode and returns a `DecoderBound`, with an episode-block bootstrap interval of the held-out errors.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from analysis.mi.checks import check_count, check_episodes, check_pair
from analysis.mi.resampling import block_bootstrap, episode_blocks, interval

__all__ = ["DECODERS", "DecoderBound", "decoder_bound", "fit_predict_knn", "fit_predict_mlp", "gaussian_error_bound",
           "gaussianize"]

LN2 = math.log(2.0)
DECODERS = ("mlp", "knn")


def gaussianize(y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Each column of y (N, d) replaced by the standard-normal quantiles ``ndtri((rank - 1/2) / N)`` of its ranks,
    ties broken in random order (so a column with atoms becomes continuous and exactly N(0, 1) in law)."""
    from scipy.special import ndtri

    n = y.shape[0]
    out = np.empty_like(y, dtype=np.float64)
    for j in range(y.shape[1]):
        order = np.lexsort((rng.random(n), y[:, j]))  # by value, ties in random order
        ranks = np.empty(n)
        ranks[order] = np.arange(n)
        out[:, j] = ndtri((ranks + 0.5) / n)
    return out


def gaussian_error_bound(y: np.ndarray, y_hat: np.ndarray, h_y: float) -> float:
    """``(h_y - (1/2) log((2 pi e)^d det S)) / ln 2`` bits, S the covariance of the errors ``y - y_hat`` (N, d)
    and h_y the differential entropy of y in nats."""
    err = y - y_hat
    d = err.shape[1]
    cov = np.atleast_2d(np.cov(err, rowvar=False))
    sign, logdet = np.linalg.slogdet(cov)
    if sign <= 0:
        return math.inf
    return float((h_y - 0.5 * (d * math.log(2 * math.pi * math.e) + logdet)) / LN2)


def gaussian_entropy(yg: np.ndarray) -> float:
    """h(Yg) in nats for Gaussianised columns: (d / 2) log(2 pi e) less their total correlation, exact for one
    column, for two I(Yg_1; Yg_2) by KSG (k = 3) and for more the sum of its chain I(Yg_j; Yg_<j)."""
    from analysis.mi.ksg import ksg_mutual_information

    d = yg.shape[1]
    tc_bits = sum(ksg_mutual_information(yg[:, :j], yg[:, j], 3, transform="none", jitter=0.0)
                  for j in range(1, d))
    return 0.5 * d * math.log(2 * math.pi * math.e) - tc_bits * LN2


def _standardise(train: np.ndarray, test: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean, std = train.mean(axis=0), train.std(axis=0)
    std = np.where(std > 0, std, 1.0)
    return (train - mean) / std, (test - mean) / std


def fit_predict_knn(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, *, k: int = 20,
                    seed: int = 0) -> np.ndarray:
    """Mean of y over the k nearest training samples (Euclidean, standardised x) of each test sample."""
    from scipy.spatial import cKDTree

    del seed  # deterministic
    a, b = _standardise(x_train, x_test)
    _, idx = cKDTree(a).query(b, k=min(k, a.shape[0]))
    idx = idx.reshape(b.shape[0], -1)
    return y_train[idx].mean(axis=1)


def _forward(params, x):
    import jax

    for w, c in params[:-1]:
        x = jax.nn.relu(x @ w + c)
    w, c = params[-1]
    return x @ w + c


def _mse(params, x, y, weight):
    import jax.numpy as jnp

    return jnp.sum(weight[:, None] * (_forward(params, x) - y) ** 2) / (jnp.sum(weight) * y.shape[1])


def _train_chunk(params, state, key, x, y, n_fit, xv, yv, wv, *, batch: int, steps: int, learning_rate: float):
    """``steps`` Adam steps on minibatches drawn from the first ``n_fit`` rows of (x, y) (the rest is padding,
    so that folds of nearly equal size share one compiled function); returns (params, state, validation MSE)."""
    import jax
    import jax.numpy as jnp
    import optax

    opt = optax.adam(learning_rate)
    ones = jnp.ones(batch)

    def step(carry, key):
        p, s = carry
        i = jax.random.randint(key, (batch,), 0, n_fit)
        g = jax.grad(_mse)(p, x[i], y[i], ones)
        updates, s = opt.update(g, s, p)
        return (optax.apply_updates(p, updates), s), None

    (params, state), _ = jax.lax.scan(step, (params, state), jax.random.split(key, steps))
    return params, state, _mse(params, xv, yv, wv)


_JITTED: dict = {}


def _padded(a: np.ndarray, rows: int) -> np.ndarray:
    out = np.zeros((rows, a.shape[1]), np.float32)
    out[: a.shape[0]] = a
    return out


def fit_predict_mlp(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, *, hidden: tuple[int, ...] = (64, 64),
                    steps: int = 3000, batch: int = 256, learning_rate: float = 2e-3, check_every: int = 250,
                    seed: int = 0) -> np.ndarray:
    """An MLP (ReLU, ``hidden`` units) fitted to y by mean squared error with Adam on a random 90% of the
    training rows, the parameters kept at the best of the checks on the other 10% (every ``check_every``
    steps), then applied to x_test. Inputs standardised by the training rows; deterministic given ``seed``."""
    import functools

    import jax
    import jax.numpy as jnp
    import optax

    a, b = _standardise(x_train, x_test)
    rng = np.random.default_rng(seed)
    order = rng.permutation(a.shape[0])
    n_val = max(1, a.shape[0] // 10)
    val, fit = order[:n_val], order[n_val:]
    bucket = 4096  # padding granularity: folds of one data set compile once
    rows = -(-len(fit) // bucket) * bucket
    vrows = -(-n_val // bucket) * bucket
    xf, yf = jnp.asarray(_padded(a[fit], rows)), jnp.asarray(_padded(y_train[fit], rows))
    xv, yv = jnp.asarray(_padded(a[val], vrows)), jnp.asarray(_padded(y_train[val], vrows))
    wv = jnp.asarray(np.arange(vrows) < n_val, jnp.float32)
    sizes = (a.shape[1], *hidden, y_train.shape[1])
    key = jax.random.PRNGKey(seed)
    params = []
    for m, k in itertools.pairwise(sizes):
        key, sub = jax.random.split(key)
        params.append((jax.random.normal(sub, (m, k)) * math.sqrt(2.0 / m), jnp.zeros(k)))
    check_every = min(check_every, steps)
    static = (batch, check_every, learning_rate)
    if static not in _JITTED:
        _JITTED[static] = jax.jit(functools.partial(_train_chunk, batch=batch, steps=check_every,
                                                    learning_rate=learning_rate))
    chunk = _JITTED[static]
    state = optax.adam(learning_rate).init(params)
    best, best_loss = params, float(_mse(params, xv, yv, wv))
    for _ in range(max(1, steps // check_every)):
        key, sub = jax.random.split(key)
        params, state, v = chunk(params, state, sub, xf, yf, len(fit), xv, yv, wv)
        if float(v) < best_loss:
            best, best_loss = params, float(v)
    return np.asarray(_forward(best, jnp.asarray(b, jnp.float32)), dtype=np.float64)


@dataclasses.dataclass(frozen=True)
class DecoderBound:
    """A cross-validated decoder lower bound on I(X; Y), bits.

    Attributes:
      bound: the largest of `joint` and `columns`, bits (each is a lower bound, so their maximum is one).
      joint: ``h(Yg) - (1/2) log((2 pi e)^d det S)`` over the held-out errors of every fold, bits (for d >= 2 a
        bound up to the estimate of Yg's total correlation in h(Yg)).
      columns: per column j, ``-(1/2) log2 var(E_j)``: the bound on I(X; Yg_j) <= I(X; Y), exact in its terms.
      ci_low, ci_high: ``confidence`` interval from an episode-block bootstrap of the held-out errors (the
        decoders are not refitted: the interval covers the evaluation's sampling, not the fit's).
      h_y: h(Yg) in bits (``d / 2 log2(2 pi e)`` less the total correlation of Y's Gaussianised columns).
      r2: per Y column, 1 - var(error) / var(Yg) on held-out episodes.
      decoder, folds, n, n_episodes, x_dims, y_dims, n_boot, confidence: how it was computed.
    """

    bound: float
    ci_low: float
    ci_high: float
    h_y: float
    r2: tuple[float, ...]
    decoder: str
    folds: int
    n: int
    n_episodes: int
    x_dims: int
    y_dims: int
    n_boot: int = 0
    confidence: float = 0.95
    joint: float = math.nan
    columns: tuple[float, ...] = ()


def decoder_bound(x: object, y: object, *, episodes: object = None, decoder: str = "mlp", folds: int = 5,
                  n_boot: int = 50, confidence: float = 0.95, seed: int = 0, **decoder_options) -> DecoderBound:
    """The cross-validated Gaussian-error lower bound on I(X; Y) in bits (see the module docstring).

    Args:
      x, y: samples (N,) or (N, d).
      episodes: an integer episode label per sample (None: each sample its own); folds hold whole episodes,
        so no decoder is evaluated on an episode it was fitted on.
      decoder: "mlp" (`fit_predict_mlp`) or "knn" (`fit_predict_knn`); ``decoder_options`` go to it.
      folds: cross-validation folds (>= 2), episodes dealt at random.
      n_boot: episode-block bootstrap resamples of the held-out errors for the interval (0: none).
      seed: seeds the tie-breaking, the folds, the decoders and the bootstrap.

    Raises:
      ValueError: bad input, an unknown decoder, folds < 2 or more folds than episodes.
    """
    if decoder not in DECODERS:
        raise ValueError(f"decoder must be one of {', '.join(DECODERS)}; got {decoder!r}.")
    n_boot = check_count("n_boot", n_boot)
    x, y = check_pair(x, y)
    n = x.shape[0]
    blocks = episode_blocks(check_episodes(episodes, n))
    if isinstance(folds, bool) or not isinstance(folds, int) or not 2 <= folds <= len(blocks):
        raise ValueError(f"folds must be an integer in 2..{len(blocks)} (the episodes); got {folds!r}.")
    rng = np.random.default_rng(seed)
    yg = gaussianize(y, rng)
    fit = fit_predict_mlp if decoder == "mlp" else fit_predict_knn
    fold_of = rng.permutation(len(blocks)) % folds
    y_hat = np.empty_like(yg)
    for f in range(folds):
        test = np.concatenate([blocks[i] for i in np.flatnonzero(fold_of == f)])
        train = np.concatenate([blocks[i] for i in np.flatnonzero(fold_of != f)])
        y_hat[test] = fit(x[train], yg[train], x[test], seed=seed + f, **decoder_options)
    h_y = gaussian_entropy(yg)
    joint, columns = _bounds(yg, y_hat, h_y)
    reps = np.array([max(_bounds(yg[i], y_hat[i], h_y)[0], *_bounds(yg[i], y_hat[i], h_y)[1])
                     for i in (block_bootstrap(blocks, rng) for _ in range(n_boot))])
    bound = max(joint, *columns)
    lo, hi = interval(bound, reps, confidence)
    r2 = tuple(float(1 - np.var(yg[:, j] - y_hat[:, j]) / np.var(yg[:, j])) for j in range(yg.shape[1]))
    return DecoderBound(bound, float(lo), float(hi), h_y / LN2, r2, decoder, folds, n, len(blocks), x.shape[1],
                        y.shape[1], n_boot, confidence, joint, columns)


def _bounds(yg: np.ndarray, y_hat: np.ndarray, h_y: float) -> tuple[float, tuple[float, ...]]:
    """(the joint bound with h(Yg) = h_y, the exact one-column bounds of each column), bits."""
    h1 = 0.5 * math.log(2 * math.pi * math.e)
    columns = tuple(gaussian_error_bound(yg[:, [j]], y_hat[:, [j]], h1) for j in range(yg.shape[1]))
    joint = gaussian_error_bound(yg, y_hat, h_y) if yg.shape[1] > 1 else columns[0]
    return joint, columns

"""Synthetic data of known mutual information, for validating the estimators at the sizes the analysis uses.

Three families, each a pure function of (n, dims, true bits, seed) returning ``(x, y, true_bits)``:

- `gaussian_pair`: jointly Gaussian X (d_x) and Y (d_y) with d_y equal canonical correlations rho, so
  I(X; Y) = -(d_y / 2) log2(1 - rho^2) exactly; X and Y are then mixed by random invertible matrices (MI
  unchanged; no column of X alone carries the signal, as in a sensor vector, and Y's columns are dependent,
  as a tip's x and y are);
- `nonlinear_pair`: the same, then X -> B sinh(X) and Y -> Y + Y^3 / 3 per column (invertible maps: MI unchanged), B
  another random invertible matrix, so the dependence is no longer Gaussian after any per-column transform
  (the KSG's Gaussian-copula step cannot undo it) and X has heavy tails (like accelerometer spikes);
- `mixed_pair`: a reward-like Y of one column with an atom: Y = 0 with probability 1/2 (D = 0) and
  Y = 1 + tanh(Y_c) / 2 otherwise (D = 1), where D = 1[Z_1 > 0] is a function of the latent X and Y_c a
  Gaussian correlated with it. Since D is a function of X and Y determines (D, D Y_c),
  I(X; Y) = H(D) + P(D = 1) [h(Y_c | D = 1) - h(Y_c | X)], with h(Y_c | X) Gaussian and Y_c | D = 1 a
  skew-normal law whose entropy is one numerical integral (scipy.integrate.quad, 1e-12 relative).

All results in bits. See docs/mutual_information.md (validation).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FAMILIES", "gaussian_mi_bits", "gaussian_pair", "mixed_pair", "nonlinear_pair", "skew_normal_entropy",
           "synthetic"]

LN2 = math.log(2.0)


def _mixing(d: int, rng: np.random.Generator) -> np.ndarray:
    """A random d x d matrix with singular values in [0.5, 2] (well conditioned, invertible)."""
    q1, _ = np.linalg.qr(rng.standard_normal((d, d)))
    q2, _ = np.linalg.qr(rng.standard_normal((d, d)))
    return q1 @ np.diag(np.geomspace(0.5, 2.0, d)) @ q2


def _check(n: int, x_dims: int, y_dims: int, bits: float) -> None:
    if n < 2 or x_dims < 1 or y_dims < 1 or y_dims > x_dims:
        raise ValueError(f"need n >= 2 and 1 <= y_dims <= x_dims; got n={n}, x_dims={x_dims}, y_dims={y_dims}.")
    if not bits > 0:
        raise ValueError(f"true MI must be > 0 bits; got {bits!r}.")


def _latent_gaussian(n: int, x_dims: int, y_dims: int, bits: float, rng: np.random.Generator):
    """Latent Z (n, x_dims) standard normal and Y (n, y_dims), Y_j = rho Z_j + sqrt(1 - rho^2) E_j."""
    rho2 = 1.0 - 2.0 ** (-2.0 * bits / y_dims)
    z = rng.standard_normal((n, x_dims))
    y = math.sqrt(rho2) * z[:, :y_dims] + math.sqrt(1.0 - rho2) * rng.standard_normal((n, y_dims))
    return z, y


def gaussian_pair(n: int, x_dims: int, y_dims: int, bits: float, seed: int = 0):
    """(x (n, x_dims), y (n, y_dims), bits): jointly Gaussian with I(X; Y) = ``bits`` exactly."""
    _check(n, x_dims, y_dims, bits)
    rng = np.random.default_rng(seed)
    a, b = _mixing(x_dims, rng), _mixing(y_dims, rng)  # first, so that they do not depend on n
    z, y = _latent_gaussian(n, x_dims, y_dims, bits, rng)
    return z @ a.T, y @ b.T, float(bits)


def nonlinear_pair(n: int, x_dims: int, y_dims: int, bits: float, seed: int = 0):
    """(x, y, bits): `gaussian_pair`'s data through invertible non-linear maps, X -> B sinh(A Z), Y -> Y + Y^3/3
    (strictly increasing), so I(X; Y) is still ``bits`` exactly."""
    _check(n, x_dims, y_dims, bits)
    rng = np.random.default_rng(seed)
    a, b, c = _mixing(x_dims, rng), _mixing(x_dims, rng), _mixing(y_dims, rng)
    z, y = _latent_gaussian(n, x_dims, y_dims, bits, rng)
    y = y @ c.T
    return np.sinh(z @ a.T) @ b.T, y + y**3 / 3.0, float(bits)


def skew_normal_entropy(delta: float) -> float:
    """Differential entropy (nats) of the skew-normal law of density 2 phi(y) Phi(alpha y),
    alpha = delta / sqrt(1 - delta^2) (the law of delta |Z_1| + sqrt(1 - delta^2) W), by quadrature."""
    from scipy import integrate
    from scipy.special import log_ndtr

    alpha = delta / math.sqrt(1.0 - delta * delta)

    def integrand(t: float) -> float:
        log_p = math.log(2.0) - 0.5 * t * t - 0.5 * math.log(2 * math.pi) + float(log_ndtr(alpha * t))
        return -math.exp(log_p) * log_p if log_p > -745 else 0.0

    total = 0.0
    for a, b in ((-math.inf, -8.0), (-8.0, 0.0), (0.0, 8.0), (8.0, math.inf)):
        total += integrate.quad(integrand, a, b, epsabs=1e-14, epsrel=1e-12, limit=200)[0]
    return total


def mixed_pair(n: int, x_dims: int, bits: float, seed: int = 0, *, delta: float = 0.6):
    """(x (n, x_dims), y (n, 1), bits): a discrete-continuous Y (an atom at 0, probability 1/2) of known MI.

    Latent Z ~ N(0, I); D = 1[Z_1 > 0]; Y_c = delta Z_1 + c Z_2 + sqrt(1 - delta^2 - c^2) E, c chosen so that
    I(X; Y) = 1 + (1/2) [h_skew(delta) - (1/2) ln(2 pi e (1 - delta^2 - c^2))] / ln 2 = ``bits``, which must
    exceed 1 + (1/2) [h_skew(delta) - h(N(0, 1 - delta^2))] / ln 2 (c = 0). X = A Z, A random invertible.
    """
    _check(n, x_dims, 1, bits)
    if x_dims < 2:
        raise ValueError("mixed_pair needs x_dims >= 2.")
    h_skew = skew_normal_entropy(delta)
    # bits = 1 + 0.5 * (h_skew - 0.5 ln(2 pi e s2)) / ln2  ->  s2 (residual variance of Y_c given X)
    s2 = math.exp(2.0 * (h_skew - 2.0 * (bits - 1.0) * LN2)) / (2 * math.pi * math.e)
    c2 = 1.0 - delta * delta - s2
    if not 0.0 <= c2 < 1.0 - delta * delta:
        lowest = 1.0 + 0.5 * (h_skew - 0.5 * math.log(2 * math.pi * math.e * (1 - delta * delta))) / LN2
        raise ValueError(f"mixed_pair with delta={delta} reaches {lowest:.3f} bits and more; got {bits!r}.")
    rng = np.random.default_rng(seed)
    a = _mixing(x_dims, rng)
    z = rng.standard_normal((n, x_dims))
    yc = delta * z[:, 0] + math.sqrt(c2) * z[:, 1] + math.sqrt(s2) * rng.standard_normal(n)
    y = np.where(z[:, 0] > 0, 1.0 + 0.5 * np.tanh(yc), 0.0)
    return z @ a.T, y[:, None], float(bits)


def gaussian_mi_bits(cov: np.ndarray, x_columns, y_columns) -> float:
    """I(X; Y) in bits of jointly Gaussian columns of covariance ``cov``: (1/2) log2(det S_xx det S_yy / det S)."""
    cov = np.asarray(cov, dtype=np.float64)
    ix, iy = list(x_columns), list(y_columns)
    ld = [np.linalg.slogdet(cov[np.ix_(i, i)])[1] for i in (ix, iy, ix + iy)]
    return float(0.5 * (ld[0] + ld[1] - ld[2]) / LN2)


FAMILIES = ("gaussian", "nonlinear", "mixed")


def synthetic(family: str, n: int, x_dims: int, y_dims: int, bits: float, seed: int = 0):
    """`gaussian_pair`, `nonlinear_pair` or `mixed_pair` (``y_dims`` must be 1) by name."""
    if family == "gaussian":
        return gaussian_pair(n, x_dims, y_dims, bits, seed)
    if family == "nonlinear":
        return nonlinear_pair(n, x_dims, y_dims, bits, seed)
    if family == "mixed":
        if y_dims != 1:
            raise ValueError(f"the mixed family has y_dims 1; got {y_dims}.")
        return mixed_pair(n, x_dims, bits, seed)
    raise ValueError(f"unknown family {family!r}; valid: {', '.join(FAMILIES)}.")

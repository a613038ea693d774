"""Actor and critic as plain pytrees of arrays, and one forward pass per network that runs on JAX or NumPy.

Actor: obs -> 400 -> 300 -> act_dim, tanh (normalised action in [-1, 1]; `scale_action` maps it to the spec).
Critic: obs -> 400, the action joins at the second layer: [h1, action] -> 300 -> Q.
Hidden layers: uniform +-1/sqrt(fan_in); output layers uniform +-final_init (Lillicrap et al. 2015).

The same forward code runs with `xp=jax.numpy` (inside the jitted update) and `xp=numpy` (acting on the CPU,
one observation at a time, where a NumPy pass is several times cheaper than dispatching a jitted call, or on a
batch of N observations, `numpy_actor_batch`, row for row the same numbers).

Optional batch norm (Coach had it on): after every hidden layer's affine map, before the ReLU; `train=True`
normalises with the batch's statistics and returns updated running statistics, `train=False` uses the running
statistics (acting, evaluation, target networks).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

BN_EPS = 1e-3


def _uniform(key, shape, bound):
    return jax.random.uniform(key, shape, jnp.float32, -bound, bound)


def _layer(key, fan_in, fan_out, bound=None):
    kw, kb = jax.random.split(key)
    bound = 1.0 / np.sqrt(fan_in) if bound is None else bound
    return {"w": _uniform(kw, (fan_in, fan_out), bound), "b": _uniform(kb, (fan_out,), bound)}


def _bn_init(hidden):
    params = [{"scale": jnp.ones((h,), jnp.float32), "offset": jnp.zeros((h,), jnp.float32)} for h in hidden]
    stats = [{"mean": jnp.zeros((h,), jnp.float32), "var": jnp.ones((h,), jnp.float32)} for h in hidden]
    return params, stats


def init_actor(key, obs_dim: int, act_dim: int, hidden=(400, 300), final_init=3e-3, batch_norm=False):
    """(params, bn_stats); bn_stats is an empty list without batch norm."""
    sizes = (obs_dim, *hidden)
    keys = jax.random.split(key, len(hidden) + 1)
    layers = [_layer(keys[i], sizes[i], sizes[i + 1]) for i in range(len(hidden))]
    layers.append(_layer(keys[-1], sizes[-1], act_dim, final_init))
    params = {"layers": layers}
    stats = []
    if batch_norm:
        params["bn"], stats = _bn_init(hidden)
    return params, stats


def init_critic(key, obs_dim: int, act_dim: int, hidden=(400, 300), final_init=3e-3, batch_norm=False):
    """(params, bn_stats). The action is concatenated to the first hidden layer's output."""
    keys = jax.random.split(key, len(hidden) + 1)
    fan_ins = [obs_dim, hidden[0] + act_dim, *hidden[1:-1]]
    layers = [_layer(keys[i], fan_ins[i], hidden[i]) for i in range(len(hidden))]
    layers.append(_layer(keys[-1], hidden[-1], 1, final_init))
    params = {"layers": layers}
    stats = []
    if batch_norm:
        params["bn"], stats = _bn_init(hidden)
    return params, stats


def _bn(h, p, s, train, momentum, xp):
    if train:
        mean = h.mean(axis=0)
        var = h.var(axis=0)
        new = {"mean": momentum * s["mean"] + (1 - momentum) * mean,
               "var": momentum * s["var"] + (1 - momentum) * var}
    else:
        mean, var, new = s["mean"], s["var"], s
    return (h - mean) / xp.sqrt(var + BN_EPS) * p["scale"] + p["offset"], new


def _activate(params, stats, i, z, train, momentum, xp):
    """Hidden layer i's pre-activation z -> (batch norm when on) -> ReLU; and its new batch-norm statistics."""
    new = None
    if "bn" in params:
        z, new = _bn(z, params["bn"][i], stats[i], train, momentum, xp)
    return xp.maximum(z, 0.0), new


def _hidden(params, stats, i, h, train, momentum, xp):
    layer = params["layers"][i]
    return _activate(params, stats, i, h @ layer["w"] + layer["b"], train, momentum, xp)


def actor_forward(params, obs, stats=(), *, train=False, momentum=0.99, xp=jnp):
    """Normalised action in [-1, 1] (tanh output), and the new batch-norm statistics (a list)."""
    h, new_stats = obs, []
    n = len(params["layers"]) - 1
    for i in range(n):
        h, s = _hidden(params, stats, i, h, train, momentum, xp)
        new_stats.append(s)
    last = params["layers"][-1]
    out = xp.tanh(h @ last["w"] + last["b"])
    return out, (new_stats if "bn" in params else [])


def _action_join(layer, h, action):
    """[h, action] @ w + b, computed as h @ w_h + action @ w_a (the same numbers as the concatenation).

    Two products instead of one concatenation: the actor's gradient then flows through the small action block
    only (differentiating a concatenation materialises the cotangent of all of it, a wasted batch x 400 x 300
    product per update), and the `h @ w_h` of the critic and actor losses, which see the same observations and
    critic, is one expression XLA computes once.
    """
    n = h.shape[-1]
    return h @ layer["w"][:n] + action @ layer["w"][n:] + layer["b"]


def critic_forward(params, obs, action, stats=(), *, train=False, momentum=0.99, xp=jnp):
    """Q(obs, action) with shape (batch,), and the new batch-norm statistics."""
    new_stats = []
    h, s = _hidden(params, stats, 0, obs, train, momentum, xp)
    new_stats.append(s)
    h, s = _activate(params, stats, 1, _action_join(params["layers"][1], h, action), train, momentum, xp)
    new_stats.append(s)
    for i in range(2, len(params["layers"]) - 1):
        h, s = _hidden(params, stats, i, h, train, momentum, xp)
        new_stats.append(s)
    last = params["layers"][-1]
    q = (h @ last["w"] + last["b"])[..., 0]
    return q, (new_stats if "bn" in params else [])


def actor_apply(params, obs, stats=()):
    """Jitted-path convenience: normalised action only (running statistics)."""
    return actor_forward(params, obs, stats, train=False, xp=jnp)[0]


def to_numpy(tree):
    """A pytree of device arrays as NumPy float32 arrays (one transfer), for the NumPy forward pass."""
    return jax.tree_util.tree_map(lambda x: np.asarray(x), jax.device_get(tree))


def numpy_actor(params_np, stats_np=()):
    """obs (1-D float32) -> normalised action via NumPy; about 5x cheaper than a jitted call per step."""

    def act(obs):
        return actor_forward(params_np, obs, stats_np, train=False, xp=np)[0]

    return act


def numpy_actor_batch(params_np, stats_np=()):
    """obs (N, obs_dim) float32 -> (N, act_dim) normalised actions via NumPy in one forward pass, row i bit for
    bit ``numpy_actor(params_np, stats_np)(obs[i])``.

    The pass runs on the stacked (N, 1, obs_dim) array: NumPy's matmul then multiplies each row by the weights
    with the vector-matrix kernel of the one-observation pass. A plain (N, obs_dim) @ W matrix product (BLAS
    gemm) sums in another order and differs from the per-row result in the last bits (up to about 2e-6 for
    400 x 300 hidden layers, measured), enough to make trajectories drift apart.
    """

    def act(obs):
        return actor_forward(params_np, np.asarray(obs)[:, None, :], stats_np, train=False, xp=np)[0][:, 0]

    return act


def action_scaling(spec):
    """(scale, offset) that map [-1, 1] onto a bounded action spec; ValueError for unbounded actions."""
    low = np.broadcast_to(np.asarray(getattr(spec, "minimum", -np.inf), np.float64), spec.shape)
    high = np.broadcast_to(np.asarray(getattr(spec, "maximum", np.inf), np.float64), spec.shape)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise ValueError(f"DDPG needs a bounded action spec, got minimum={low}, maximum={high}")
    if np.any(high <= low):
        raise ValueError(f"action spec maximum must exceed minimum, got {low}..{high}")
    scale = ((high - low) / 2).astype(np.float32)
    offset = ((high + low) / 2).astype(np.float32)
    return scale, offset


def scale_action(normalised, scale, offset):
    """[-1, 1] -> the spec's [minimum, maximum] (also for non-symmetric bounds)."""
    return offset + scale * normalised

"""The DDPG maths on tiny hand-checked cases."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents import ddpg, networks
from agents.config import make_config
from agents.noise import GaussianNoise, OUNoise

hp_of = ddpg.DDPGHyperparams.from_config  # a Config's learner settings

CFG = make_config("paper", suite="dm_control", domain="cartpole", task="balance", actor_hidden=(16, 8),
                  critic_hidden=(16, 8))


def test_td_target_discount_zero_and_one():
    r, q = jnp.array([1.0, 1.0]), jnp.array([10.0, 10.0])
    out = ddpg.td_target(r, jnp.array([0.0, 1.0]), q, 0.99)
    # terminal goal (discount 0): no bootstrap; time limit (discount 1): r + 0.99 * 10
    np.testing.assert_allclose(out, [1.0, 10.9], rtol=1e-6)


def test_soft_update_hand_case():
    target = {"a": jnp.array([0.0, 10.0]), "b": [jnp.array(4.0)]}
    online = {"a": jnp.array([1.0, 0.0]), "b": [jnp.array(8.0)]}
    out = ddpg.soft_update(target, online, 0.25)
    np.testing.assert_allclose(out["a"], [0.25, 7.5])
    np.testing.assert_allclose(out["b"][0], 5.0)


def test_update_applies_tau_to_targets_and_counts():
    state = ddpg.init(jax.random.PRNGKey(0), 3, 2, hp_of(CFG))
    before = jax.tree_util.tree_map(np.asarray, state)
    batch = _batch(np.random.default_rng(0), 1, 3, 2)
    new, metrics = ddpg.make_update_fn(hp_of(CFG))(state, batch)
    assert int(new.updates) == 1 and metrics["critic_loss"].shape == (1,)
    w_t = before.critic_target.params["layers"][0]["w"]
    expected = (1 - CFG.tau) * w_t + CFG.tau * np.asarray(new.critic.params["layers"][0]["w"])
    np.testing.assert_allclose(new.critic_target.params["layers"][0]["w"], expected, rtol=1e-5, atol=1e-7)


def test_critic_target_uses_target_networks_and_discount():
    """critic_loss at a hand-built target: with Q == target the loss is zero."""
    state = ddpg.init(jax.random.PRNGKey(1), 3, 1, hp_of(CFG))
    b = _batch(np.random.default_rng(1), 1, 3, 1)
    b = ddpg.Batch(*(x[0] for x in b))
    q, _ = networks.critic_forward(state.critic.params, b.obs, b.action)
    loss, _ = ddpg.critic_loss(state.critic.params, state.critic.stats, q, b, 0.99)
    assert float(loss) == pytest.approx(0.0, abs=1e-12)
    loss2, _ = ddpg.critic_loss(state.critic.params, state.critic.stats, q + 2.0, b, 0.99)
    assert float(loss2) == pytest.approx(4.0, rel=1e-5)


def test_update_bootstraps_from_the_target_networks_with_the_batch_discount():
    """The critic loss `update` reports is mean (Q(s, a) - (r + 0.99 d Q'(s', mu'(s'))))^2 with the *target*
    networks and each transition's own discount (0 cuts the bootstrap, 1 keeps it)."""
    state = ddpg.init(jax.random.PRNGKey(2), 3, 1, hp_of(CFG))
    far = ddpg.init(jax.random.PRNGKey(3), 3, 1, hp_of(CFG))  # targets unlike the online networks
    state = state._replace(actor_target=far.actor, critic_target=jax.tree_util.tree_map(lambda x: 5 * x, far.critic))
    b = _batch(np.random.default_rng(2), 1, 3, 1)
    b = b._replace(discount=np.array([[0, 1, 0, 1, 1, 0, 1, 0]], np.float32))
    flat = ddpg.Batch(*(x[0] for x in b))

    def loss_with(actor_t, critic_t, discount):
        next_q, _ = networks.critic_forward(critic_t.params, flat.next_obs,
                                            networks.actor_forward(actor_t.params, flat.next_obs)[0])
        q, _ = networks.critic_forward(state.critic.params, flat.obs, flat.action)
        return float(np.mean((np.asarray(q) - (flat.reward + 0.99 * discount * np.asarray(next_q))) ** 2))

    expected = loss_with(state.actor_target, state.critic_target, flat.discount)
    _, m = ddpg.make_update_fn(hp_of(CFG))(jax.tree_util.tree_map(jnp.copy, state), b)
    assert float(m["critic_loss"][0]) == pytest.approx(expected, rel=1e-5)
    # the alternatives differ, so the check above can tell them apart
    for wrong in (loss_with(state.actor, state.critic, flat.discount),
                  loss_with(state.actor_target, state.critic_target, np.ones(8, np.float32)),
                  loss_with(state.actor_target, state.critic_target, np.zeros(8, np.float32))):
        assert abs(wrong - expected) > 1e-3 * abs(expected)


def test_actor_gradient_sign_moves_action_up_the_critic():
    """With a critic Q(s, a) = a (the action weight only), the actor update must raise the action."""
    cfg = dataclasses.replace(CFG, actor_lr=1e-2)
    state = ddpg.init(jax.random.PRNGKey(2), 3, 1, hp_of(cfg))
    critic = state.critic.params
    # Q = sum of ReLU(h2) where h2 = +a (first-layer weights zero): dQ/da > 0 everywhere a > -b.
    layers = [dict(layer) for layer in critic["layers"]]
    layers[0] = {"w": jnp.zeros_like(layers[0]["w"]), "b": jnp.zeros_like(layers[0]["b"])}
    w1 = jnp.zeros_like(layers[1]["w"]).at[-1, :].set(1.0)
    layers[1] = {"w": w1, "b": jnp.ones_like(layers[1]["b"]) * 5.0}
    layers[2] = {"w": jnp.ones_like(layers[2]["w"]), "b": jnp.zeros_like(layers[2]["b"])}
    crit = ddpg.Nets({"layers": layers}, [])
    obs = jnp.asarray(np.random.default_rng(2).standard_normal((64, 3)), jnp.float32)
    grads = jax.grad(lambda p: ddpg.actor_loss(p, [], crit, obs, 0.99)[0])(state.actor.params)
    a0 = networks.actor_apply(state.actor.params, obs)
    stepped = jax.tree_util.tree_map(lambda p, g: p - 1e-1 * g, state.actor.params, grads)
    a1 = networks.actor_apply(stepped, obs)
    assert float(jnp.mean(a1)) > float(jnp.mean(a0))


def test_final_layers_within_init_bound():
    state = ddpg.init(jax.random.PRNGKey(3), 5, 2, hp_of(make_config("paper", suite="dm_control", domain="c",
                                                                        task="t")))
    for net in (state.actor, state.critic):
        last = net.params["layers"][-1]
        assert float(jnp.max(jnp.abs(last["w"]))) <= 3e-3 and float(jnp.max(jnp.abs(last["b"]))) <= 3e-3
    assert state.actor.params["layers"][0]["w"].shape == (5, 400)
    assert state.critic.params["layers"][1]["w"].shape == (402, 300)  # the action joins at the second layer


def test_action_scaling_non_symmetric_bounds():
    class Spec:
        shape = (2,)
        minimum = np.array([0.0, -3.0])
        maximum = np.array([2.0, 1.0])

    scale, offset = networks.action_scaling(Spec)
    np.testing.assert_allclose(networks.scale_action(np.array([-1.0, -1.0]), scale, offset), [0.0, -3.0])
    np.testing.assert_allclose(networks.scale_action(np.array([1.0, 1.0]), scale, offset), [2.0, 1.0])
    np.testing.assert_allclose(networks.scale_action(np.array([0.0, 0.0]), scale, offset), [1.0, -1.0])

    class Unbounded:
        shape = (1,)
        minimum = np.array([-np.inf])
        maximum = np.array([1.0])

    with pytest.raises(ValueError, match="bounded"):
        networks.action_scaling(Unbounded)


def test_ou_statistics_mean_zero_and_stationary_std():
    ou = OUNoise(4000, np.random.default_rng(0), theta=0.15, sigma=0.2, dt=0.01)
    expected = ou.stationary_std()
    assert expected == pytest.approx(0.2 / np.sqrt(2 * 0.15), rel=0.01)  # about 0.365
    ou.x[:] = np.random.default_rng(1).normal(0, expected, 4000)  # start in the stationary law
    samples = np.stack([ou() for _ in range(2000)])[::200]  # 10 snapshots, 4000 independent processes each
    assert abs(samples.mean()) < 0.02
    assert samples.std() == pytest.approx(expected, rel=0.03)
    # reset returns to the mean; the process is deterministic under its generator's state
    ou.reset()
    assert np.all(ou.x == 0.0)


def test_ou_is_slow_and_gaussian_is_white():
    ou = OUNoise(1, np.random.default_rng(0))
    xs = np.array([ou()[0] for _ in range(50)])
    assert np.all(np.abs(np.diff(xs)) < 0.1)  # correlated: each step moves ~0.02
    g = GaussianNoise(3, np.random.default_rng(0), sigma=0.1)
    s = np.stack([g() for _ in range(20000)])
    assert s.std() == pytest.approx(0.1, rel=0.03) and abs(s.mean()) < 0.005


def test_numpy_actor_matches_jax_actor():
    for bn in (False, True):
        cfg = dataclasses.replace(CFG, batch_norm=bn, actor_hidden=(400, 300))
        params, stats = networks.init_actor(jax.random.PRNGKey(4), 11, 3, cfg.actor_hidden, 0.5, bn)
        obs = np.random.default_rng(4).standard_normal((20, 11)).astype(np.float32)
        jax_out = np.asarray(jax.jit(networks.actor_apply)(params, obs, stats))
        act = networks.numpy_actor(networks.to_numpy(params), networks.to_numpy(stats))
        np_out = np.stack([act(o) for o in obs])
        np.testing.assert_allclose(np_out, jax_out, rtol=1e-5, atol=1e-6)


def _critic_by_concatenation(params, obs, action, stats, bn):
    """The critic written the textbook way: [h1, action] concatenated, one product per layer (running stats)."""
    def hidden(h, i):
        layer = params["layers"][i]
        h = h @ layer["w"] + layer["b"]
        if bn:
            h = (h - stats[i]["mean"]) / np.sqrt(stats[i]["var"] + networks.BN_EPS) * params["bn"][i]["scale"] \
                + params["bn"][i]["offset"]
        return np.maximum(h, 0.0)

    h = np.concatenate([hidden(obs, 0), action], axis=-1)
    for i in range(1, len(params["layers"]) - 1):
        h = hidden(h, i)
    return (h @ params["layers"][-1]["w"] + params["layers"][-1]["b"])[:, 0]


@pytest.mark.parametrize("bn", [False, True])
def test_critic_action_join_equals_concatenation(bn):
    """critic_forward's h @ w_h + a @ w_a is the textbook [h, a] @ w, on JAX and NumPy, 2 and 3 hidden layers."""
    rng = np.random.default_rng(9)
    for hidden in ((400, 300), (32, 16, 8)):
        params, stats = networks.init_critic(jax.random.PRNGKey(9), 7, 2, hidden, 0.5, bn)
        params, stats = networks.to_numpy(params), networks.to_numpy(stats)
        if bn:  # non-trivial running statistics
            stats = [{"mean": rng.standard_normal(h).astype(np.float32),
                      "var": rng.uniform(0.5, 2, h).astype(np.float32)} for h in hidden]
        obs = rng.standard_normal((20, 7)).astype(np.float32)
        action = rng.uniform(-1, 1, (20, 2)).astype(np.float32)
        expected = _critic_by_concatenation(params, obs, action, stats, bn)
        jax_q = np.asarray(jax.jit(lambda p, o, a, s: networks.critic_forward(p, o, a, s)[0])(
            params, obs, action, stats))
        np_q = networks.critic_forward(params, obs, action, stats, xp=np)[0]
        assert jax_q.shape == np_q.shape == (20,)
        np.testing.assert_allclose(jax_q, expected, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(np_q, expected, rtol=1e-5, atol=1e-5)


def test_scan_of_k_updates_equals_k_single_updates():
    rng = np.random.default_rng(5)
    batches = _batch(rng, 4, 3, 1)
    s_scan, _m_scan = ddpg.make_update_fn(hp_of(CFG))(ddpg.init(jax.random.PRNGKey(5), 3, 1, hp_of(CFG)), batches)
    s = ddpg.init(jax.random.PRNGKey(5), 3, 1, hp_of(CFG))
    f = ddpg.make_update_fn(hp_of(CFG))
    for i in range(4):
        s, _ = f(s, ddpg.Batch(*(x[i : i + 1] for x in batches)))
    for a, b in zip(jax.tree_util.tree_leaves(s_scan), jax.tree_util.tree_leaves(s), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)


def test_batch_norm_update_runs_and_changes_running_stats():
    cfg = dataclasses.replace(CFG, batch_norm=True)
    state = ddpg.init(jax.random.PRNGKey(6), 3, 1, hp_of(cfg))
    new, m = ddpg.make_update_fn(hp_of(cfg))(state, _batch(np.random.default_rng(6), 2, 3, 1))
    assert np.all(np.isfinite(m["critic_loss"]))
    assert not np.allclose(new.actor.stats[0]["mean"], 0.0)


def test_critic_loss_goes_down_on_a_fixed_batch():
    f = ddpg.make_update_fn(hp_of(CFG))
    state = ddpg.init(jax.random.PRNGKey(7), 3, 1, hp_of(CFG))
    batch = _batch(np.random.default_rng(7), 1, 3, 1)
    batch = batch._replace(discount=np.zeros_like(batch.discount))  # pure regression onto the rewards
    tiled = ddpg.Batch(*(np.repeat(x, 200, axis=0) for x in batch))
    _, m = f(state, tiled)
    assert m["critic_loss"][-1] < 0.5 * m["critic_loss"][0]


def _batch(rng, k, obs_dim, act_dim, b=8):
    f = np.float32
    return ddpg.Batch(rng.standard_normal((k, b, obs_dim)).astype(f), rng.uniform(-1, 1, (k, b, act_dim)).astype(f),
                      rng.standard_normal((k, b)).astype(f), np.ones((k, b), f),
                      rng.standard_normal((k, b, obs_dim)).astype(f))


@pytest.mark.parametrize("updated", [False, True])
def test_actor_step_uses_the_critic_the_config_names(updated):
    """RL-Coach order (default): the actor's gradient against the critic before this update's critic step."""
    import optax

    cfg = dataclasses.replace(CFG, actor_uses_updated_critic=updated)
    state = ddpg.init(jax.random.PRNGKey(8), 3, 1, hp_of(cfg))
    batch = _batch(np.random.default_rng(8), 1, 3, 1)
    new, _ = ddpg.make_update_fn(hp_of(cfg))(jax.tree_util.tree_map(jnp.copy, state), batch)  # the input is donated
    critic = new.critic if updated else state.critic
    obs = jnp.asarray(batch.obs[0])
    grads = jax.grad(lambda p: ddpg.actor_loss(p, [], critic, obs, 0.99)[0])(state.actor.params)
    tx = optax.adam(cfg.actor_lr)
    upd, _ = tx.update(grads, tx.init(state.actor.params), state.actor.params)
    expected = optax.apply_updates(state.actor.params, upd)
    for a, b in zip(jax.tree_util.tree_leaves(new.actor.params), jax.tree_util.tree_leaves(expected), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)

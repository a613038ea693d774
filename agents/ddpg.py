"""DDPG as pure functions over pytrees: losses, one update (critic, actor, targets), many updates via lax.scan.

State in, state out, no hidden mutation (optax style), so `jit`, `vmap` and `lax.scan` apply unchanged.

    td_target  = r + gamma * d * Q'(s', mu'(s'))       d = the dm_env discount of s' (0 terminal, 1 time limit)
    critic     : minimise mean (Q(s, a) - td_target)^2
    actor      : maximise mean Q(s, mu(s))  (the critic before this update's step, as RL-Coach; option: after)
    targets    : theta' <- tau * theta + (1 - tau) * theta'
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from agents import networks
from agents.config import LEARNER, Config, fields_with


def _hyperparams_class() -> type:
    """DDPGHyperparams: the Config fields of role LEARNER (`agents.config`), frozen and hashable, so a jitted
    function closes over it."""
    hints = typing.get_type_hints(Config)
    names = fields_with(LEARNER)

    def from_config(cls, cfg: Config):
        """The hyperparameters of a run's Config (its fields of the same names)."""
        return cls(**{name: getattr(cfg, name) for name in names})

    cls = dataclasses.make_dataclass(
        "DDPGHyperparams", [(name, hints[name]) for name in names], frozen=True,
        namespace={"from_config": classmethod(from_config),
                   "__doc__": "What the maths of DDPG depend on: the networks, the optimisers, the targets (the "
                              "Config fields of role learner, whose help says what each is; the rest of a run's "
                              "Config, suite, schedule, recording, is the trainer's). No defaults: a run's values "
                              "come from its Config (`from_config`), the one place they are set."})
    cls.__module__ = __name__
    return cls


DDPGHyperparams = _hyperparams_class()


# What `update` returns besides the new state, {name: what it is} in the order the metrics rows list them.
# The trainer averages each over the updates between two rows and checks it is finite, naming none itself.
METRICS = {"critic_loss": "the critic loss", "actor_loss": "the actor loss", "q_mean": "the mean Q value"}


class Batch(NamedTuple):
    obs: jax.Array  # (B, obs_dim)
    action: jax.Array  # (B, act_dim), normalised to [-1, 1]
    reward: jax.Array  # (B,)
    discount: jax.Array  # (B,) the environment's discount of the next timestep
    next_obs: jax.Array  # (B, obs_dim)


class Nets(NamedTuple):
    params: dict
    stats: list  # batch-norm running statistics ([] without batch norm)


class DDPGState(NamedTuple):
    actor: Nets
    critic: Nets
    actor_target: Nets
    critic_target: Nets
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    updates: jax.Array  # number of updates done (int32 scalar)


def optimisers(hp: DDPGHyperparams):
    """(actor, critic) optax Adam optimisers."""
    return optax.adam(hp.actor_lr), optax.adam(hp.critic_lr)


def init_actor(key, obs_dim: int, act_dim: int, hp: DDPGHyperparams) -> Nets:
    """A fresh actor (parameters and batch-norm statistics)."""
    return Nets(*networks.init_actor(key, obs_dim, act_dim, hp.actor_hidden, hp.final_init, hp.batch_norm))


def init(key, obs_dim: int, act_dim: int, hp: DDPGHyperparams) -> DDPGState:
    """Fresh networks, targets equal to them, fresh optimiser states, 0 updates."""
    ka, kc = jax.random.split(key)
    actor = init_actor(ka, obs_dim, act_dim, hp)
    critic = Nets(*networks.init_critic(kc, obs_dim, act_dim, hp.critic_hidden, hp.final_init, hp.batch_norm))
    actor_tx, critic_tx = optimisers(hp)
    copy = functools.partial(jax.tree_util.tree_map, jnp.array)
    return DDPGState(actor, critic, copy(actor), copy(critic), actor_tx.init(actor.params),
                     critic_tx.init(critic.params), jnp.zeros((), jnp.int32))


# ---- the maths, each a small pure function -------------------------------------------------------------------

def td_target(reward, discount, next_q, gamma):
    """r + gamma * d * Q'(s', mu'(s')); d = 0 cuts the bootstrap at a terminal goal, d = 1 keeps it."""
    return reward + gamma * discount * next_q


def soft_update(target, online, tau):
    """theta' <- tau * theta + (1 - tau) * theta' on every leaf."""
    return jax.tree_util.tree_map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


def critic_loss(critic_params, critic_stats, target_q, batch: Batch, momentum):
    q, new_stats = networks.critic_forward(critic_params, batch.obs, batch.action, critic_stats,
                                           train=True, momentum=momentum)
    return jnp.mean((q - target_q) ** 2), (new_stats, jnp.mean(q))


def actor_loss(actor_params, actor_stats, critic: Nets, obs, momentum):
    action, new_stats = networks.actor_forward(actor_params, obs, actor_stats, train=True, momentum=momentum)
    q, _ = networks.critic_forward(critic.params, obs, action, critic.stats, train=False)
    return -jnp.mean(q), new_stats


def update(state: DDPGState, batch: Batch, hp: DDPGHyperparams):
    """One DDPG update: critic, actor, then both targets.

    The actor's gradient is taken against the critic as it was *before* this update's critic step, as RL-Coach's
    DDPG does (it computes the action gradients, then trains the critic, then applies them); the critic and
    actor gradients are then independent and XLA can compute them concurrently. `actor_uses_updated_critic`
    takes it against the updated critic instead (CleanRL, Spinning Up).
    """
    actor_tx, critic_tx = optimisers(hp)
    m = hp.bn_momentum

    next_action, _ = networks.actor_forward(state.actor_target.params, batch.next_obs, state.actor_target.stats)
    next_q, _ = networks.critic_forward(state.critic_target.params, batch.next_obs, next_action,
                                        state.critic_target.stats)
    target_q = jax.lax.stop_gradient(td_target(batch.reward, batch.discount, next_q, hp.discount))

    (c_loss, (c_stats, q_mean)), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(
        state.critic.params, state.critic.stats, target_q, batch, m)
    c_updates, critic_opt = critic_tx.update(c_grads, state.critic_opt, state.critic.params)
    critic = Nets(optax.apply_updates(state.critic.params, c_updates), c_stats)

    actor_critic = critic if hp.actor_uses_updated_critic else state.critic
    (a_loss, a_stats), a_grads = jax.value_and_grad(actor_loss, has_aux=True)(
        state.actor.params, state.actor.stats, actor_critic, batch.obs, m)
    a_updates, actor_opt = actor_tx.update(a_grads, state.actor_opt, state.actor.params)
    actor = Nets(optax.apply_updates(state.actor.params, a_updates), a_stats)

    new = DDPGState(actor, critic, soft_update(state.actor_target, actor, hp.tau),
                    soft_update(state.critic_target, critic, hp.tau), actor_opt, critic_opt, state.updates + 1)
    return new, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": q_mean}


def update_many(state: DDPGState, batches: Batch, hp: DDPGHyperparams):
    """K updates in one call: `batches` has a leading axis K (lax.scan over it); metrics are stacked (K,)."""
    return jax.lax.scan(lambda s, b: update(s, b, hp), state, batches)


def make_update_fn(hp: DDPGHyperparams):
    """The jitted K-update function (state, batches) -> (state, metrics); the state buffers are donated
    (updated in place, no copies)."""
    return jax.jit(functools.partial(update_many, hp=hp), donate_argnums=0)

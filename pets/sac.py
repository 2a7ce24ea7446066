"""Soft Actor-Critic (Haarnoja et al. 2018): twin Q, target networks, automatic temperature.

The agent is a pure function pair over a NamedTuple (acme / cleanrl style)::

    sac = SAC(config, obs_dim, act_dim)         # or make(train_config, obs_dim, act_dim)
    state = sac.init(key)                       # key from the caller, nothing global
    state, metrics = sac.update(state, batches) # batches: Batch with leading (G, B)

``update`` is one jitted program that runs ``G`` gradient steps with ``lax.scan`` over the
pre-sampled minibatches (sbx): one dispatch per environment step however large the
update-to-data ratio. One gradient step, in order:

* critic (twin heads i = 1, 2), with ``a' ~ π(·|x')`` and ``d`` the *termination* flag::

      y = r + γ (1 - d) (min_i Q̄_i(x', a') - α log π(a'|x'))
      L_Q = Σ_i mean_B (Q_i(x, a) - y)²

* actor, reparameterised ``a ~ π(·|x)`` through the freshly updated critic::

      L_π = mean_B (α log π(a|x) - min_i Q_i(x, a))

* temperature, ``log α`` by gradient descent on ``L_α = -log α · mean_B(log π(a|x) + H̄)``
  with target entropy ``H̄ = -|A|`` unless set;
* targets, Polyak averaging ``θ̄ ← τ θ + (1 - τ) θ̄``.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import optax

from lab import validation as v
from .networks import Actor, TwinCritic, tanh_gaussian_sample
from .precision import jit
from .replay import Batch

__all__ = ["SACConfig", "TrainState", "SAC", "make"]

F32 = jnp.float32


@dataclasses.dataclass(frozen=True)
class SACConfig:
    """SAC hyperparameters (the usual defaults: REFERENCES.md, "SAC").

    Attributes:
      hidden: widths of the hidden layers of actor and critics (each >= 1).
      actor_lr: Adam learning rate of the policy (> 0).
      critic_lr: Adam learning rate of the twin critic (> 0).
      alpha_lr: Adam learning rate of log α (> 0).
      gamma: discount γ in [0, 1).
      tau: Polyak rate τ of the target critic, in (0, 1].
      batch_size: minibatch size B (integer >= 1).
      gradient_steps: SAC gradient steps G per environment step (integer >= 1).
      init_alpha: initial temperature α (> 0).
      target_entropy: H̄ of the temperature loss; None means -|A| (the action dimension).
    """

    hidden: tuple = (256, 256)
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    batch_size: int = 256
    gradient_steps: int = 1
    init_alpha: float = 1.0
    target_entropy: Optional[float] = None

    def __post_init__(self):
        c = "SACConfig"
        if not (isinstance(self.hidden, tuple) and self.hidden
                and all(isinstance(h, int) and not isinstance(h, bool) and h >= 1
                        for h in self.hidden)):
            raise v.ConfigError(f"{c}.hidden must be a non-empty tuple of integers >= 1, "
                                f"got {self.hidden!r}")
        for name in ("actor_lr", "critic_lr", "alpha_lr", "init_alpha"):
            v.positive(c, name, getattr(self, name))
        v.in_range(c, "gamma", self.gamma, 0.0, 1.0, hi_open=True)
        v.in_range(c, "tau", self.tau, 0.0, 1.0, lo_open=True)
        v.integer(c, "batch_size", self.batch_size, 1)
        v.integer(c, "gradient_steps", self.gradient_steps, 1)
        if self.target_entropy is not None:
            v.number(c, "target_entropy", self.target_entropy)


class TrainState(NamedTuple):
    """Everything SAC learns, plus the PRNG key its updates consume.

    Attributes:
      actor_params, critic_params, target_critic_params: flax parameter trees (critic ones
        with a leading twin axis of size 2 in every leaf).
      log_alpha: () float32, log of the temperature α.
      actor_opt, critic_opt, alpha_opt: optax Adam states.
      key: PRNG key for the next update's policy samples.
      steps: () int32, gradient steps done so far.
    """

    actor_params: dict
    critic_params: dict
    target_critic_params: dict
    log_alpha: jax.Array
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    alpha_opt: optax.OptState
    key: jax.Array
    steps: jax.Array


class SAC:
    """SAC for ``obs_dim``-dimensional observations and actions in ``[-1, 1]^act_dim``: a
    ``pets.learner.Learner`` with the parts the PETS layer and MBPO's rollouts use (``actor``,
    ``critic``, ``soft_target``), learning from the data alone (``uses_model``, ``plans``
    false).

    The object holds only static things (modules, optimisers, config); all numbers are in
    ``TrainState``.
    """

    uses_model = False
    plans = False

    def __init__(self, config: SACConfig, obs_dim: int, act_dim: int):
        self.config = config
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.gradient_steps, self.batch_size = config.gradient_steps, config.batch_size
        self.actor = Actor(config.hidden, act_dim)
        self.critic = TwinCritic(config.hidden)
        self.actor_tx = optax.adam(config.actor_lr)
        self.critic_tx = optax.adam(config.critic_lr)
        self.alpha_tx = optax.adam(config.alpha_lr)
        self.target_entropy = (-float(act_dim) if config.target_entropy is None
                               else float(config.target_entropy))
        self.init = jit(self._init)  # eager flax init dispatches hundreds of ops
        self.update = jit(self._update)
        self.update_donated = jit(self._update, donate_argnums=0)  # in place (train)
        self.update_step = jit(self._step)
        self.sample_action = jit(self._sample_action)
        self.mean_action = jit(self._mean_action)

    # -- state ---------------------------------------------------------------------------

    def _init(self, key: jax.Array) -> TrainState:
        """Fresh networks and optimisers from ``key`` (``init`` is its jitted form)."""
        k_actor, k_critic, k_next = jax.random.split(key, 3)
        obs = jnp.zeros((1, self.obs_dim), F32)
        act = jnp.zeros((1, self.act_dim), F32)
        actor_params = self.actor.init(k_actor, obs)
        critic_params = self.critic.init(k_critic, obs, act)
        log_alpha = jnp.log(jnp.asarray(self.config.init_alpha, F32))
        return TrainState(
            actor_params=actor_params,
            critic_params=critic_params,
            target_critic_params=critic_params,
            log_alpha=log_alpha,
            actor_opt=self.actor_tx.init(actor_params),
            critic_opt=self.critic_tx.init(critic_params),
            alpha_opt=self.alpha_tx.init(log_alpha),
            key=k_next,
            steps=jnp.zeros((), jnp.int32),
        )

    # -- pieces reused by the Langevin critics ---------------------------------------------

    def soft_target(self, state: TrainState, batch: Batch, key) -> jax.Array:
        """The Bellman target y of a (B,) minibatch under the main target critic and policy."""
        mean, log_std = self.actor.apply(state.actor_params, batch.next_obs)
        a_next, logp_next, _ = tanh_gaussian_sample(key, mean, log_std)
        q_next = self.critic.apply(state.target_critic_params, batch.next_obs, a_next).min(0)
        alpha = jnp.exp(state.log_alpha)
        v_next = q_next - alpha * logp_next
        return batch.reward + self.config.gamma * (1.0 - batch.terminated) * v_next

    def td_loss(self, critic_params, state: TrainState, batch: Batch, key) -> jax.Array:
        """Σ_i mean_B (Q_i(x,a) - y)² with y from ``soft_target`` (no gradient through y)."""
        y = jax.lax.stop_gradient(self.soft_target(state, batch, key))
        q = self.critic.apply(critic_params, batch.obs, batch.action)  # (2, B)
        return jnp.mean((q - y) ** 2, axis=-1).sum()

    # -- one gradient step and G of them ---------------------------------------------------

    def actor_objective(self, actor_params, critic_params, alpha, batch: Batch, key, aux=None):
        """SAC's policy loss ``L_π = mean_B (α log π(a|x) - min_i Q_i(x, a))``, a ~ π(·|x)
        reparameterised; returns (L_π, log π (B,)). ``aux`` is unused here: an agent that
        overrides this (POMP's loss through the model, ``pets.pomp``) receives its extra
        state there."""
        mean, log_std = self.actor.apply(actor_params, batch.obs)
        a, logp, _ = tanh_gaussian_sample(key, mean, log_std)
        q = self.critic.apply(critic_params, batch.obs, a).min(0)
        return jnp.mean(alpha * logp - q), logp

    def _step(self, state: TrainState, batch: Batch, aux=None):
        cfg = self.config
        key, k_target, k_actor = jax.random.split(state.key, 3)

        critic_loss, g = jax.value_and_grad(self.td_loss)(state.critic_params, state, batch,
                                                          k_target)
        upd, critic_opt = self.critic_tx.update(g, state.critic_opt, state.critic_params)
        critic_params = optax.apply_updates(state.critic_params, upd)

        alpha = jnp.exp(state.log_alpha)
        (actor_loss, logp), g = jax.value_and_grad(self.actor_objective, has_aux=True)(
            state.actor_params, critic_params, alpha, batch, k_actor, aux)
        upd, actor_opt = self.actor_tx.update(g, state.actor_opt, state.actor_params)
        actor_params = optax.apply_updates(state.actor_params, upd)

        # The temperature sees log π only as data: stop_gradient keeps the actor out of it.
        entropy_gap = jax.lax.stop_gradient(jnp.mean(logp) + self.target_entropy)
        alpha_loss, g = jax.value_and_grad(lambda la: -la * entropy_gap)(state.log_alpha)
        upd, alpha_opt = self.alpha_tx.update(g, state.alpha_opt, state.log_alpha)
        log_alpha = optax.apply_updates(state.log_alpha, upd)

        target = optax.incremental_update(critic_params, state.target_critic_params, cfg.tau)
        new_state = TrainState(actor_params, critic_params, target, log_alpha, actor_opt,
                               critic_opt, alpha_opt, key, state.steps + 1)
        metrics = {"critic_loss": critic_loss, "actor_loss": actor_loss,
                   "alpha_loss": alpha_loss, "alpha": jnp.exp(log_alpha),
                   "entropy": -jnp.mean(logp)}
        return new_state, metrics

    def _update(self, state: TrainState, batches: Batch, aux=None):
        """G gradient steps over ``batches`` (leading axes (G, B)); metrics of the last step.
        ``aux`` is passed to every step's ``actor_objective`` (None for SAC)."""
        batches = jax.tree.map(lambda x: jnp.asarray(x, F32), batches)
        state, metrics = jax.lax.scan(lambda s, b: self._step(s, b, aux), state, batches)
        return state, jax.tree.map(lambda m: m[-1], metrics)

    # -- acting ----------------------------------------------------------------------------

    def _sample_action(self, actor_params, obs, key):
        """a ~ π(·|x) for obs (..., d) -> (..., m)."""
        mean, log_std = self.actor.apply(actor_params, jnp.asarray(obs, F32))
        return tanh_gaussian_sample(key, mean, log_std)[0]

    def _mean_action(self, actor_params, obs):
        """The deterministic evaluation action tanh(μ(x))."""
        mean, _ = self.actor.apply(actor_params, jnp.asarray(obs, F32))
        return jnp.tanh(mean)


@functools.lru_cache(maxsize=16)
def _cached(config: SACConfig, obs_dim: int, act_dim: int) -> SAC:
    return SAC(config, obs_dim, act_dim)


def make(config, obs_dim: int, act_dim: int) -> SAC:
    """The learner factory of the SAC rows (``pets.learner.LearnerFactory``): SAC with the
    run's ``config.sac``; one object per (SACConfig, sizes), so that runs that differ in
    other settings share its compiled programs."""
    return _cached(config.sac, obs_dim, act_dim)

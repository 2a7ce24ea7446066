"""POMP (Zhu et al. 2023, "Policy Optimization with Model Planning"): SAC + MBPO's model +
the D3P planner (``pets.d3p``) as the acting rule.

What POMP changes in the MBPO loop (``pets.train`` calls into this module):

* **acting** (``POMPAgent.plan``): from the state ``x``, the policy is rolled ``H`` steps
  (``plan_horizon``: 4, Humanoid 3) through one elite member of the ensemble drawn uniformly
  (its mean prediction, ``Dynamics.mean_step``; the first action is the SAC action, a policy
  sample in training and the mean tanh(μ) in evaluation), with terminal value
  ``V(s) = min_i Q_i(s, tanh μ(s))`` and the environment's termination rule; D3P improves
  that plan for ``n`` iterations, ``n ~ Uniform{0..plan_iters_max}`` in training (0-10),
  ``plan_iters_eval`` (5) in evaluation, and the first action of the plan is taken. A plan
  that never improves the value returns the SAC action unchanged (D3P's fall-back).
* **policy update** (``POMPAgent.actor_objective``): the SAC policy loss with the critic's
  value replaced by the H-step model return of reparameterised policy actions (value
  gradients through the model, SVG(H)-style), one elite drawn per minibatch::

      J(x) = Σ_{t<H} γ^t m_t (r̂(s_t, a_t) - α log π(a_t|s_t))
             + γ^H m_H (min_i Q_i(s_H, a_H) - α log π(a_H|s_H)),   s_0 = x, a_t ~ π(·|s_t)
      L_π = -mean_B J(x)

  (``m_t``: 1 until the first model state the termination rule calls terminal; no gradient
  through it). ``actor_horizon = 0`` is exactly SAC's loss (a test checks the bits).
* critic, temperature and targets are SAC's (``pets.sac``), ``gradient_steps`` (10) updates
  per environment step on MBPO's real/model mix (real ratio 0.05), the model retrained
  every 250 steps with 100k rollouts of length 1 (25 for Humanoid) (``pets.mbpo``).

What REFERENCES.md does not pin down is marked where it is chosen: the per-environment
maximum line-search step (``plan_step_max``, "10-50" in POMP; default 10), whether the
planner averages the ensemble (we draw one elite per plan, as MBPO's rollouts draw one per
row), and the model's second derivatives (dropped: ``pets.d3p``).
"""
from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from lab import validation as v
from .d3p import D3PSettings, d3p
from .dynamics import Dynamics, DynamicsConfig, DynamicsState
from .networks import tanh_gaussian_sample
from .precision import jit
from .replay import Batch
from .sac import SAC, SACConfig
from .termination import termination_fn

__all__ = ["POMPConfig", "POMPAgent", "make"]

F32 = jnp.float32


@dataclasses.dataclass(frozen=True)
class POMPConfig:
    """POMP's planner and model-based policy loss (defaults: the POMP paper's values).

    Attributes:
      plan_horizon: H, model steps D3P plans over (integer >= 1; POMP 4, Humanoid 3).
      plan_iters_max: D3P iterations in training are drawn uniformly from
        {0, ..., plan_iters_max} per action (integer >= 0; POMP 10).
      plan_iters_eval: D3P iterations per evaluation action (integer >= 0; POMP 5).
      plan_step_min: smallest line-search step size (> 0; POMP 0.01).
      plan_step_max: largest line-search step size (>= plan_step_min; POMP 10-50 per
        environment, the per-environment values are not in our references: default 10).
      plan_step_sizes: log-spaced step sizes of the line search (integer >= 1; POMP 64).
      plan_action_clip: bound on each entry of a plan change per iteration, in units of
        the action box [-1, 1] (> 0 or inf; POMP 0.025).
      plan_ridge: ridge of the regularised inverse, as a multiple of ‖Q_a‖ (>= 0; POMP
        1e-3).
      actor_horizon: model steps the policy loss backpropagates through (integer >= 0;
        0 is SAC's loss; POMP: the planning horizon, 4).
    """

    plan_horizon: int = 4
    plan_iters_max: int = 10
    plan_iters_eval: int = 5
    plan_step_min: float = 0.01
    plan_step_max: float = 10.0
    plan_step_sizes: int = 64
    plan_action_clip: float = 0.025
    plan_ridge: float = 1e-3
    actor_horizon: int = 4

    def __post_init__(self):
        c = "POMPConfig"
        v.integer(c, "plan_horizon", self.plan_horizon, 1)
        v.integer(c, "plan_iters_max", self.plan_iters_max, 0)
        v.integer(c, "plan_iters_eval", self.plan_iters_eval, 0)
        v.positive(c, "plan_step_min", self.plan_step_min)
        v.positive(c, "plan_step_max", self.plan_step_max)
        if self.plan_step_max < self.plan_step_min:
            raise v.ConfigError(f"{c}.plan_step_max must be >= plan_step_min="
                                f"{self.plan_step_min}, got {self.plan_step_max!r}")
        v.integer(c, "plan_step_sizes", self.plan_step_sizes, 1)
        v.positive(c, "plan_action_clip", self.plan_action_clip, allow_inf=True)
        v.non_negative(c, "plan_ridge", self.plan_ridge)
        v.integer(c, "actor_horizon", self.actor_horizon, 0)


class POMPAgent(SAC):
    """SAC whose policy loss runs through the model and whose actions come from D3P.

    ``update(state, batches, dyn_state)`` is SAC's update with ``actor_objective`` replaced
    (the module docstring); ``plan(key, state, dyn_state, obs, evaluation)`` is the acting
    rule. The ensemble's numbers are the caller's (``pets.mbpo.ModelState.dynamics``);
    this object holds only the (static) network definition, built from the same
    ``DynamicsConfig`` as MBPO's model side. A ``pets.learner.Planner``: ``uses_model`` and
    ``plans`` are true.

    Args:
      config: SACConfig.
      obs_dim, act_dim: d, m.
      pomp: POMPConfig.
      dynamics: DynamicsConfig (the ensemble the run trains).
      env: environment name (its termination rule).
    """

    uses_model = True
    plans = True

    def __init__(self, config: SACConfig, obs_dim: int, act_dim: int, pomp: POMPConfig,
                 dynamics: DynamicsConfig, env: str):
        self.pomp = pomp
        self.model = Dynamics(dynamics, obs_dim, act_dim, capacity=1)  # mean_step only
        self.terminated = termination_fn(env)
        super().__init__(config, obs_dim, act_dim)
        self.settings = D3PSettings(gamma=config.gamma, step_min=pomp.plan_step_min,
                                    step_max=pomp.plan_step_max,
                                    n_steps=pomp.plan_step_sizes,
                                    action_clip=pomp.plan_action_clip, ridge=pomp.plan_ridge)
        self.plan = jit(self._plan, static_argnums=4)

    # -- the policy loss through H model steps ----------------------------------------------

    def actor_objective(self, actor_params, critic_params, alpha, batch: Batch, key, aux=None):
        """L_π of the module docstring; ``aux`` is the DynamicsState. Returns (L_π, log π
        (B,) at the minibatch's states, for the temperature)."""
        H = self.pomp.actor_horizon
        if H == 0 or aux is None:
            return super().actor_objective(actor_params, critic_params, alpha, batch, key)
        dyn: DynamicsState = aux
        k_member, *keys = jax.random.split(key, H + 2)
        pick = jax.random.randint(k_member, (), 0, dyn.elites.shape[0], jnp.int32)
        member = dyn.elites[pick]
        g = self.config.gamma
        s = batch.obs
        alive = jnp.ones(s.shape[:1], F32)
        total = jnp.zeros(s.shape[:1], F32)
        logp0 = None
        for t in range(H):
            mean, log_std = self.actor.apply(actor_params, s)
            a, logp, _ = tanh_gaussian_sample(keys[t], mean, log_std)
            logp0 = logp if logp0 is None else logp0
            s_next, r = self.model.mean_step(dyn, member, s, a)
            total = total + g ** t * alive * (r - alpha * logp)
            alive = alive * (1.0 - jax.lax.stop_gradient(self.terminated(s_next)).astype(F32))
            s = s_next
        mean, log_std = self.actor.apply(actor_params, s)
        a, logp, _ = tanh_gaussian_sample(keys[H], mean, log_std)
        q = self.critic.apply(critic_params, s, a).min(0)
        total = total + g ** H * alive * (q - alpha * logp)
        return -jnp.mean(total), logp0

    # -- acting: D3P ---------------------------------------------------------------------

    def _plan(self, key, state, dyn: DynamicsState, obs, evaluation: bool):
        """The D3P action at one observation ``obs (d,)`` -> (action (m,), PlanInfo).

        ``evaluation`` (static): policy means and ``plan_iters_eval`` iterations; otherwise
        policy samples and ``Uniform{0..plan_iters_max}`` iterations.
        """
        cfg = self.pomp
        obs = jnp.asarray(obs, F32)
        k_member, k_iters, k_act = jax.random.split(key, 3)
        pick = jax.random.randint(k_member, (), 0, dyn.elites.shape[0], jnp.int32)
        member = dyn.elites[pick]

        def step_fn(s, a):
            return self.model.mean_step(dyn, member, s, a)

        def policy(s, k):
            mean, log_std = self.actor.apply(state.actor_params, s)
            if evaluation:
                return jnp.tanh(mean)
            return tanh_gaussian_sample(k, mean, log_std)[0]

        def value_fn(s):  # terminal value min_i Q_i(s, π(s)), π the deterministic mean
            mean, _ = self.actor.apply(state.actor_params, s)
            return self.critic.apply(state.critic_params, s, jnp.tanh(mean)).min(0)

        def init_step(s, k):  # the initial plan: the policy rolled through the model
            a = policy(s, k)
            return step_fn(s, a)[0], a

        _, actions0 = jax.lax.scan(init_step, obs, jax.random.split(k_act, cfg.plan_horizon))
        if evaluation:
            n = cfg.plan_iters_eval
        else:
            n = jax.random.randint(k_iters, (), 0, cfg.plan_iters_max + 1, jnp.int32)
        plan, info = d3p(step_fn, value_fn, obs, actions0, n, self.settings, self.terminated)
        return plan[0], info



@functools.lru_cache(maxsize=16)
def _cached(config: SACConfig, obs_dim: int, act_dim: int, pomp: POMPConfig,
            dynamics: DynamicsConfig, env: str) -> POMPAgent:
    return POMPAgent(config, obs_dim, act_dim, pomp, dynamics, env)


def make(config, obs_dim: int, act_dim: int) -> POMPAgent:
    """The learner factory of the POMP rows (``pets.learner.LearnerFactory``): POMP with the
    run's ``sac``, ``pomp`` and ``dynamics`` configs and its env's termination rule; one
    object per those, so that runs differing only in PETS settings share its compiled
    programs (the planner is the costly one)."""
    return _cached(config.sac, obs_dim, act_dim, config.pomp, config.dynamics, config.env)

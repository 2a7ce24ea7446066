"""The parts of one step h of the backward pass that every agent shares (``episode.make_agent``):
the ascent's starts, the LMC chains with eta_k and J_k by the theory rules unless the config
fixes them, and the greedy searches (``Greedy``) a rule of ``agents.AGENT_KINDS`` may call;
``StepInputs`` is what the rule sees, and ``Constants`` the run's numbers all of them take.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from .jax64 import jax, jnp

from . import lmc, theory
from .action_search import ActionSearchConfig, greedy_actions, initial_actions
from .linear_env import LinearEnv

# How the ascent starts (Algorithm 3 line 11), by Constants.ascent_init; a number of the
# program, so configs that differ only in it share one (a switch picks the branch).
START_RULES = ("centre", "uniform", "previous")


def start_rule(init: str) -> int:
    """Constants.ascent_init of an ``ascent_init`` setting ("best-of-n" draws as "uniform")."""
    return START_RULES.index("uniform" if init == "best-of-n" else init)


class Constants(NamedTuple):
    """Per-run numbers resolved from the config (theory rules or tuned values). The compiled
    program takes them as arguments (a pytree of scalars and arrays), so one program serves
    every value; "rule" is encoded as 0, which no fixed value can be.

    regularization: lambda. inverse_temperature: beta. ascent_steps: (H,) t* per step.
    ucb_beta: LSVI-UCB bonus scale. lmc_steps: a fixed J, or 0 for the rule J_k, capped at
    lmc_steps_max. lmc_step_size: a fixed eta, or 0 for the rule eta_k. lmc_steps_log:
    log(4 H K d), the factor of J_k. epsilon: the exploration probability (eps-greedy, eps-ts).
    ascent_init: the ascent's starts, an index into ``START_RULES`` ("best-of-n" draws like
    "uniform", with ``ascent_starts`` starts, the one start rule that shapes the program).
    ascent_step_size: a fixed gradient step, or 0 for 1/L. adam_learning_rate: Adam's step.
    """

    regularization: float
    inverse_temperature: float
    ascent_steps: np.ndarray
    ucb_beta: float
    lmc_steps: int
    lmc_step_size: float
    lmc_steps_max: int
    lmc_steps_log: float
    epsilon: float
    ascent_init: int
    ascent_step_size: float
    adam_learning_rate: float



class Greedy(NamedTuple):
    """The greedy searches a rule can call at one step h (built once per agent by
    ``make_greedy``).

    ascent(w, starts, h): t*_h steps of the configured ascent on a -> phi(x, a)^T w for every
        state, step 1/L by default (lines 11-14): actions (S, m), values (S,).
    certified(w): the family's certified argmax of phi(x, .)^T w: actions (S, m), values (S,).
    ucb(w, gram_inv, starts, h): ascent on phi^T w + beta_UCB ||phi||_{Lambda^-1}.
    uniform(key): (S, m) actions uniform on the box.
    clip(values, h): min{values, H - h + 1}^+ (Eq. 16, 1-based h), the value V_h^k.
    states: (S,) state indices.
    """

    ascent: Callable
    certified: Callable
    ucb: Callable
    uniform: Callable
    clip: Callable
    states: jax.Array


class StepInputs(NamedTuple):
    """What a greedy/target rule sees at step h (0-based) of one seed.

    chains: (n, d) this episode's LMC samples w_h^{k,J_k} (the warm starts, unchanged, for
    agents that do not sample). gram: (d, d) Lambda_h^k. targets: (d,) b_h^k with this
    episode's V_{h+1}. starts: (S, n_starts, m) ascent starts. explore: (S,) bool, the
    epsilon-coin of each state. key_pick, key_uniform: keys for the chain pick and the
    uniform actions.
    """

    h: jax.Array
    chains: jax.Array
    gram: jax.Array
    targets: jax.Array
    starts: jax.Array
    explore: jax.Array
    key_pick: jax.Array
    key_uniform: jax.Array


def make_greedy(env: LinearEnv, consts: Constants, search: ActionSearchConfig,
                t_star: jax.Array) -> Greedy:
    """The greedy searches of one agent on ``env`` (``Greedy``); ``t_star`` (H,) the ascent's
    steps per h."""
    S, H, m = env.n_states, env.horizon, env.action_dim

    def step_size(L):
        """The gradient step, (S,): the config's, or 1/L (Prop. C.3's step)."""
        fixed = consts.ascent_step_size
        return jnp.where(fixed > 0, fixed, 1.0 / L)

    def ascend(q, L, starts, h):
        return greedy_actions(q, starts, search, num_steps=t_star[h], step_size=step_size(L),
                              learning_rate=consts.adam_learning_rate)

    def ascent(w, starts, h):
        q = lambda x, a: env.features(x, a) @ w
        return ascend(q, jnp.maximum(env.lipschitz(w), 1e-10), starts, h)

    def certified(w):
        actions = env.maximize(w)
        return actions, env.features(env.states, actions) @ w

    def ucb(w, gram_inv, starts, h):
        def q(x, a):
            phi = env.features(x, a)
            return phi @ w + consts.ucb_beta * jnp.sqrt(phi @ gram_inv @ phi)
        # Step 1/L of the linear part; the bonus' curvature has no closed form (documented).
        return ascend(q, jnp.maximum(env.lipschitz(w), 1e-10), starts, h)

    return Greedy(
        ascent=ascent, certified=certified, ucb=ucb,
        uniform=lambda key: jax.random.uniform(key, (S, m), minval=-1.0, maxval=1.0),
        clip=lambda values, h: jnp.clip(values, 0.0, H - h),      # H - h + 1, 1-based h
        states=env.states)


def initial_starts(key, previous, search: ActionSearchConfig, consts: Constants, S: int, m: int):
    """(S, n_starts, m) starts by Constants.ascent_init (a switch: one program for all);
    ``previous`` (S, m) is the last committed policy at this h."""
    if search.n_starts > 1:
        return initial_actions(key, "best-of-n", S, m, n_starts=search.n_starts)
    return jax.lax.switch(consts.ascent_init, [
        lambda rule=rule: initial_actions(key, rule, S, m, previous=previous)
        for rule in START_RULES])


def run_chains(sampler: str, consts: Constants, key, w0, gram, targets, grad):
    """n chains of J_k LMC steps on L_h^k from the warm starts w0 (n, d), by the config's
    sampler; eta_k and J_k by the theory rules (``theory``) unless the config fixes them.
    The "posterior" sampler is J = infinity: n fresh draws from the target law
    (``lmc.posterior_draw``), recorded as J = 0 and eta = 0.
    Returns the samples, J, kappa, eta, whether J was capped, and whether eta is in the
    stable range eta < 1 / lambda_max (|A| < 1), outside which the chain diverges."""
    beta = consts.inverse_temperature
    keys = jax.random.split(key, w0.shape[0])
    if sampler == "posterior":
        # J = infinity: a fresh draw from the target law, no warm start, no step size.
        loss = lmc.quadratic_loss(gram, targets)
        final = jax.vmap(lambda k: lmc.posterior_draw(k, loss, beta))(keys)
        kappa = loss.eigenvalues[-1] / loss.eigenvalues[0]
        return (final, jnp.asarray(0, dtype=jnp.int64), kappa, jnp.asarray(0.0),
                jnp.asarray(False), jnp.asarray(True))
    if sampler == "exact-law":
        loss = lmc.quadratic_loss(gram, targets)       # one eigendecomposition, n draws
        eig = loss.eigenvalues

        def sample(k, w, eta, J):
            return lmc.exact_run(k, lmc.init(w), loss, eta, beta, J)
    else:
        eig = jnp.linalg.eigvalsh(gram)

        def sample(k, w, eta, J):
            return lmc.run(k, lmc.init(w), grad, eta, beta, J)
    kappa = eig[-1] / eig[0]
    fixed_eta, fixed_J = consts.lmc_step_size > 0, consts.lmc_steps > 0
    eta = jnp.where(fixed_eta, consts.lmc_step_size, theory.lmc_step_size(eig[-1]))
    rule = theory.lmc_steps(kappa, consts.lmc_steps_log, xp=jnp).astype(jnp.int64)
    J = jnp.where(fixed_J, consts.lmc_steps, jnp.minimum(rule, consts.lmc_steps_max))
    capped = ~fixed_J & (rule > consts.lmc_steps_max)
    final, _ = jax.vmap(lambda k, w: sample(k, w, eta, J))(keys, w0)
    stable = eta * eig[-1] < 1.0
    return final.position, J, kappa, eta, capped, stable


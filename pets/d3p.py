"""D3P, the deep differentiable dynamic-programming planner of POMP (Zhu et al. 2023).

Given a start state ``s_0`` and an initial plan ``a_{0:H}`` (the policy's actions rolled
through the model), D3P improves the plan's value

    J(a_{0:H}) = Σ_{t<H} γ^t m_t r(s_t, a_t) + γ^H m_H V(s_H),   s_{t+1} = f(s_t, a_t)    (1)

(``m_t`` = 1 until the model's first terminal state, 0 after it; ``V`` the terminal value,
in POMP ``min_i Q_i(s, π(s))``) by iterations of differential dynamic programming:

**Backward pass** (one per iteration) along the nominal trajectory, with the model's
Jacobians ``f_s, f_a`` and the reward's gradient and Hessian (``jax.jacfwd`` / ``jax.jacrev``,
vmapped over the H steps) and ``V_s, V_ss`` of the terminal value (``jax.hessian``)::

    Q_s  = r_s + γ f_sᵀ V'_s              Q_a  = r_a + γ f_aᵀ V'_s                       (2)
    Q_ss = r_ss + γ f_sᵀ V'_ss f_s        Q_aa = r_aa + γ f_aᵀ V'_ss f_a
    Q_as = r_as + γ f_aᵀ V'_ss f_s
    H̃ = U diag(max(λ, 0) + ρ) Uᵀ  from  -Q_aa = U diag(λ) Uᵀ,  ρ = ridge · ‖Q_a‖ + 1e-8   (3)
    k = H̃⁻¹ Q_a,   K = H̃⁻¹ Q_as                                                         (4)
    V_s  = Q_s + Kᵀ Q_aa k + Kᵀ Q_a + Q_asᵀ k                                           (5)
    V_ss = Q_ss + Kᵀ Q_aa K + Kᵀ Q_as + Q_asᵀ K

i.e. the step ``δa = k + K δs`` maximises the local quadratic model of Q_t
(``-Q_aa`` made positive definite by clamping its negative curvature and adding the ridge
``ρ ∝ ‖Q_a‖``, the "regularised inverse" of POMP). The model's own second derivatives are
dropped (Gauss-Newton, as in iLQR): on a linear model with quadratic reward and terminal
value (2)-(5) are exact, ``K`` is the Riccati gain and one full step (α = 1) lands on the
LQR optimum (``tests/test_pets_pomp.py`` checks both against scipy).

**Forward line search** over step sizes α ∈ logspace(step_min, step_max, n_steps)
(POMP: 64 sizes from 0.01 to a per-environment maximum), all sizes in one vmapped rollout::

    δa_t = clip(α k_t + K_t (s̃_t - s_t), ±action_clip)     ã_t = clip(a_t + δa_t, -1, 1)   (6)
    s̃_{t+1} = f(s̃_t, ã_t)

the plan with the largest J(α) replaces the nominal one **only if it improves J**; otherwise
the nominal plan is kept (the fall-back: with no accepted step D3P returns the initial plan,
i.e. the policy's action). Everything, including the variable number of iterations, is one
jitted program (``lax.while_loop`` over iterations, ``vmap`` over step sizes).

Shapes follow rlax: ``d3p`` plans for ONE start state ``s_0 (d,)`` and plan ``(H, m)``; the
caller vmaps. ``step_fn(s (d,), a (m,)) -> (s' (d,), r ())``, ``value_fn(s (d,)) -> ()``,
``done_fn(s (d,)) -> () bool`` (or None: never terminal).
"""
from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp

__all__ = ["D3PSettings", "PlanInfo", "Gains", "step_sizes", "rollout",
           "derivatives", "backward_pass", "line_search", "d3p"]


class D3PSettings(NamedTuple):
    """Static settings of one planner (hashable: a jit closes over them).

    Attributes:
      gamma: discount γ of Eq. (1).
      step_min, step_max: smallest and largest line-search step α (log-spaced).
      n_steps: number of step sizes (POMP 64).
      action_clip: bound on each entry of δa_t in Eq. (6) (POMP 0.025 × the action scale,
        here the box [-1, 1]); inf for none.
      ridge: ρ / ‖Q_a‖ of Eq. (3) (POMP 1e-3).
      low, high: the action box of Eq. (6).
    """

    gamma: float
    step_min: float = 0.01
    step_max: float = 10.0
    n_steps: int = 64
    action_clip: float = 0.025
    ridge: float = 1e-3
    low: float = -1.0
    high: float = 1.0


class PlanInfo(NamedTuple):
    """Diagnostics of one plan (scalars): J of the initial plan and of the returned one,
    iterations run and how many of them were accepted (improved J)."""

    value_start: jax.Array
    value_final: jax.Array
    iterations: jax.Array
    accepted: jax.Array


class Gains(NamedTuple):
    """The backward pass's output: open-loop terms ``k (H, m)``, feedback ``K (H, m, d)``,
    and the predicted first-order improvement ``Σ_t Q_a,t · k_t`` (a diagnostic)."""

    k: jax.Array
    K: jax.Array
    expected: jax.Array


def step_sizes(s: D3PSettings) -> jax.Array:
    """The line search's α grid: ``n_steps`` log-spaced sizes from step_min to step_max."""
    return jnp.logspace(jnp.log10(s.step_min), jnp.log10(s.step_max), s.n_steps)


def _done(done_fn: Optional[Callable], s):
    return jnp.zeros((), bool) if done_fn is None else done_fn(s)


def rollout(step_fn, value_fn, done_fn, gamma: float, s0, actions):
    """The plan's trajectory and value, Eq. (1).

    Args:
      s0: (d,); actions: (H, m).

    Returns:
      (states (H + 1, d), masks (H + 1,) float: 1 while no earlier state was terminal,
      rewards (H,), J ()).
    """
    def step(carry, a):
        s, m = carry
        s1, r = step_fn(s, a)
        m1 = m * (1.0 - _done(done_fn, s1).astype(s0.dtype))
        return (s1, m1), (s1, m1, r)

    one = jnp.ones((), s0.dtype)
    (sH, mH), (states, masks, rewards) = jax.lax.scan(step, (s0, one), actions)
    states = jnp.concatenate([s0[None], states])
    masks = jnp.concatenate([one[None], masks])
    H = actions.shape[0]
    disc = gamma ** jnp.arange(H, dtype=s0.dtype)
    J = jnp.sum(disc * masks[:-1] * rewards) + gamma ** H * mH * value_fn(sH)
    return states, masks, rewards, J


def derivatives(step_fn, s, a):
    """The local model of one step: the model's Jacobians ``f_s (d, d)``, ``f_a (d, m)``
    (forward mode: d + m columns), the reward's gradient ``r_s (d,)``, ``r_a (m,)`` and
    Hessian blocks ``r_ss (d, d)``, ``r_aa (m, m)``, ``r_as (m, d)`` (forward over reverse)."""
    f = lambda s, a: step_fn(s, a)[0]  # noqa: E731
    r = lambda s, a: step_fn(s, a)[1]  # noqa: E731
    f_s, f_a = jax.jacfwd(f, argnums=(0, 1))(s, a)
    r_s, r_a = jax.grad(r, argnums=(0, 1))(s, a)
    (r_ss, _), (r_as, r_aa) = jax.jacfwd(jax.jacrev(r, argnums=(0, 1)), argnums=(0, 1))(s, a)
    return f_s, f_a, r_s, r_a, r_ss, r_aa, r_as


def backward_pass(step_fn, value_fn, settings: D3PSettings, states, masks, actions) -> Gains:
    """Eqs. (2)-(5) along a nominal trajectory.

    Args:
      states: (H + 1, d) nominal states (``rollout``); masks: (H + 1,); actions: (H, m).

    Returns:
      Gains with k (H, m), K (H, m, d).
    """
    g = settings.gamma
    f_s, f_a, r_s, r_a, r_ss, r_aa, r_as = jax.vmap(
        lambda s, a: derivatives(step_fn, s, a))(states[:-1], actions)
    m = masks[:-1]  # a step after a terminal state earns nothing: its derivatives vanish
    r_s, r_a = r_s * m[:, None], r_a * m[:, None]
    r_ss, r_aa, r_as = (x * m[:, None, None] for x in (r_ss, r_aa, r_as))
    sH = states[-1]
    V_s = jax.grad(value_fn)(sH) * masks[-1]
    V_ss = jax.hessian(value_fn)(sH) * masks[-1]

    def back(carry, x):
        V_s, V_ss = carry
        fs, fa, rs, ra, rss, raa, ras = x
        Q_s = rs + g * fs.T @ V_s                                   # Eq. (2)
        Q_a = ra + g * fa.T @ V_s
        Q_ss = rss + g * fs.T @ V_ss @ fs
        Q_aa = raa + g * fa.T @ V_ss @ fa
        Q_as = ras + g * fa.T @ V_ss @ fs
        lam, U = jnp.linalg.eigh(-0.5 * (Q_aa + Q_aa.T))            # Eq. (3)
        rho = settings.ridge * jnp.linalg.norm(Q_a) + 1e-8
        H_inv = (U / (jnp.maximum(lam, 0.0) + rho)) @ U.T
        k = H_inv @ Q_a                                             # Eq. (4)
        K = H_inv @ Q_as
        V_s = Q_s + K.T @ Q_aa @ k + K.T @ Q_a + Q_as.T @ k         # Eq. (5)
        V_ss = Q_ss + K.T @ Q_aa @ K + K.T @ Q_as + Q_as.T @ K
        return (V_s, 0.5 * (V_ss + V_ss.T)), (k, K, Q_a @ k)

    _, (k, K, exp) = jax.lax.scan(back, (V_s, V_ss), (f_s, f_a, r_s, r_a, r_ss, r_aa, r_as),
                                  reverse=True)
    disc = g ** jnp.arange(actions.shape[0], dtype=actions.dtype)
    return Gains(k, K, jnp.sum(disc * exp))


def line_search(step_fn, value_fn, done_fn, settings: D3PSettings, s0, states, actions,
                gains: Gains):
    """Eq. (6) for every α of ``step_sizes``, in one vmapped rollout.

    Returns:
      (plans (n_steps, H, m), values (n_steps,)).
    """
    s = settings

    def forward(alpha):
        def step(carry, x):
            st, m = carry
            a, s_nom, k, K = x
            da = jnp.clip(alpha * k + K @ (st - s_nom), -s.action_clip, s.action_clip)
            a_new = jnp.clip(a + da, s.low, s.high)
            s1, r = step_fn(st, a_new)
            m1 = m * (1.0 - _done(done_fn, s1).astype(s0.dtype))
            return (s1, m1), (a_new, m * r)

        one = jnp.ones((), s0.dtype)
        (sH, mH), (plan, rewards) = jax.lax.scan(step, (s0, one),
                                                 (actions, states[:-1], gains.k, gains.K))
        H = actions.shape[0]
        disc = s.gamma ** jnp.arange(H, dtype=s0.dtype)
        return plan, jnp.sum(disc * rewards) + s.gamma ** H * mH * value_fn(sH)

    return jax.vmap(forward)(step_sizes(s).astype(s0.dtype))


def d3p(step_fn: Callable, value_fn: Callable, s0, actions0, n_iters, settings: D3PSettings,
        done_fn: Optional[Callable] = None):
    """``n_iters`` D3P iterations from the plan ``actions0`` (the module docstring).

    Args:
      step_fn, value_fn, done_fn: the model, terminal value and termination rule.
      s0: (d,) start state; actions0: (H, m) initial plan inside the box.
      n_iters: iterations (may be traced: POMP draws 0-10 per action in training).
      settings: D3PSettings.

    Returns:
      (plan (H, m), PlanInfo). An iteration whose best line-search plan does not improve J
      leaves the plan unchanged, so ``value_final >= value_start`` and with no accepted
      iteration the plan is ``actions0`` bit for bit.
    """
    states, masks, _, J0 = rollout(step_fn, value_fn, done_fn, settings.gamma, s0, actions0)

    def body(_, carry):
        actions, states, masks, J, acc = carry
        gains = backward_pass(step_fn, value_fn, settings, states, masks, actions)
        plans, values = line_search(step_fn, value_fn, done_fn, settings, s0, states, actions,
                                    gains)
        best = jnp.argmax(values)
        better = values[best] > J  # the fall-back: keep the nominal plan unless J improves
        new = jnp.where(better, plans[best], actions)
        st, ms, _, _ = rollout(step_fn, value_fn, done_fn, settings.gamma, s0, new)
        # J of the accepted plan is the line search's own, so J never decreases.
        return (new, jnp.where(better, st, states), jnp.where(better, ms, masks),
                jnp.where(better, values[best], J), acc + better.astype(jnp.int32))

    init = (actions0, states, masks, J0, jnp.zeros((), jnp.int32))
    actions, _, _, J, acc = jax.lax.fori_loop(0, n_iters, body, init)
    return actions, PlanInfo(J0, J, jnp.asarray(n_iters, jnp.int32), acc)

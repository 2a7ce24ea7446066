"""Approximate greedy action search: maximise ``a ↦ Q(x, a)`` over the box ``[-1, 1]^m``.

This is Algorithm 3 lines 11-14 (Eq. 12, Eq. 24).

* ``projected_gradient_ascent`` — ``a_{t+1} = Π_box(a_t + s ∇Q(a_t))``. The paper's Eq. 24
  writes a unit step (s = 1), but the rate it quotes (Eq. 23, Karimi et al. 2016, Thm. 1
  and, with the projection, Thm. 5 under the proximal-PL condition),
  ``Q(a*) - Q(a_t) ≤ (1 - μ/L)^t (Q(a*) - Q(a_0))``, is proved for s = 1/L. We therefore
  pass s explicitly and use s = 1/L as the default of ``greedy_actions``. The two differ
  whenever L ≠ 1: a direction of curvature h contracts by |1 - s h| per step, so for
  L > 1 the unit step overshoots (oscillates for 1 < L < 2, diverges — and on the box
  bounces between faces — for L > 2), while for L < 1 the unit step is *smaller* than
  1/L and converges, but more slowly (rate 1 - μ instead of 1 - μ/L).
* ``adam_ascent`` — Adam on -Q, projected on the box after every step: the paper's
  practical choice (Sec. 3.3.2).
* ``initial_actions`` and ``greedy_actions`` — starting points (Alg. 3 line 11) and the
  vectorised driver over states and starts.

How many steps Prop. C.3 asks for is theory, in ``prop_c3``.

Ascent functions act on ONE action ``(m,)`` of ONE state; ``greedy_actions`` vmaps.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional

import numpy as np

from .jax64 import jax, jnp

from lab import validation as v
from .checks import check_num_steps, check_positive_finite, is_traced

Array = jax.Array
QFn = Callable[[Array], Array]  # (m,) -> scalar
StateQFn = Callable[[Array, Array], Array]  # (state index (), action (m,)) -> scalar

ACTION_LOW = -1.0
ACTION_HIGH = 1.0

METHODS = ("gradient", "adam")
INITS = ("centre", "uniform", "previous", "best-of-n")

__all__ = [
    "ACTION_LOW",
    "ACTION_HIGH",
    "project",
    "projected_gradient_ascent",
    "adam_ascent",
    "initial_actions",
    "ActionSearchConfig",
    "greedy_actions",
]


# --------------------------------------------------------------------------------------
# Validation helpers (concrete values only: traced ones cannot be inspected in jit)
# --------------------------------------------------------------------------------------


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _check_action(a0: Array) -> None:
    if a0.ndim != 1:
        raise ValueError(f"a0 must have shape (m,), got shape {a0.shape}")


def project(a: Array) -> Array:
    """Euclidean projection onto the action box ``[-1, 1]^m`` (coordinatewise clip)."""
    return jnp.clip(a, ACTION_LOW, ACTION_HIGH)


def _scalar_q(q_fn: QFn, a: Array) -> Array:
    q = q_fn(a)
    if jnp.shape(q) != ():
        raise ValueError(f"q_fn must return a scalar, got shape {jnp.shape(q)}")
    return q


# --------------------------------------------------------------------------------------
# Ascent methods on one action
# --------------------------------------------------------------------------------------


def projected_gradient_ascent(q_fn: QFn, a0, step_size, num_steps) -> tuple[Array, Array]:
    """Projected gradient ascent on ``Q`` over the box (Eq. 12 / Eq. 24, Prop. C.3).

    ``a_0 = Π(a0)``, ``a_{t+1} = Π(a_t + step_size · ∇Q(a_t))`` with Π the clip onto
    ``[-1, 1]^m``. Pass ``step_size = 1/L`` for the (1 - μ/L)^t rate of Eq. 23 (the
    step of Karimi et al.'s theorem); ``step_size = 1`` is Eq. 24 as printed, which
    only coincides with it when L = 1 (see the module docstring).

    Args:
      q_fn: differentiable ``(m,) -> scalar``, the action-value ``Q(x, ·)`` of one state.
      a0: (m,) starting action; projected onto the box first, so every iterate is in it.
      step_size: s > 0 (scalar, may be traced).
      num_steps: t ≥ 0 iterations, integer (may be traced, e.g. t* per episode).

    Returns:
      (a_t (m,), Q(a_t) scalar) after ``num_steps`` iterations.
    """
    a0 = jnp.asarray(a0, dtype=jnp.float64)
    _check_action(a0)
    check_positive_finite(step_size, "step_size")
    check_num_steps(num_steps)
    grad_q = jax.grad(lambda a: _scalar_q(q_fn, a))

    def body(_, a):
        return project(a + step_size * grad_q(a))  # Eq. 24 with step s, then Π_box

    a = jax.lax.fori_loop(0, num_steps, body, project(a0))
    return a, q_fn(a)


def adam_ascent(
    q_fn: QFn,
    a0,
    learning_rate,
    num_steps,
    b1: float = 0.9,
    b2: float = 0.999,
    eps: float = 1e-8,
) -> tuple[Array, Array]:
    """Adam (Kingma & Ba, 2015) on ``-Q``, projected onto the box after each step.

    With ``g_t = ∇Q(a_{t-1})`` (ascent on Q is descent on -Q)::

        m_t = b1 m_{t-1} + (1 - b1) g_t,      v_t = b2 v_{t-1} + (1 - b2) g_t²
        m̂_t = m_t / (1 - b1^t),               v̂_t = v_t / (1 - b2^t)
        a_t = Π(a_{t-1} + lr · m̂_t / (sqrt(v̂_t) + eps))

    With a constant learning rate the iterates settle within about ``lr`` of an interior
    maximiser rather than converging exactly; a maximiser on a face is reached exactly
    because the projection absorbs the overshoot.

    Args:
      q_fn: differentiable ``(m,) -> scalar``.
      a0: (m,) starting action (projected onto the box first).
      learning_rate: lr > 0 (may be traced).
      num_steps: t ≥ 0, integer (may be traced).
      b1, b2: moment decay rates in [0, 1).
      eps: denominator offset > 0.

    Returns:
      (a_t (m,), Q(a_t) scalar), the final iterate (not the best one seen).
    """
    a0 = jnp.asarray(a0, dtype=jnp.float64)
    _check_action(a0)
    check_positive_finite(learning_rate, "learning_rate")
    check_num_steps(num_steps)
    for name, v in (("b1", b1), ("b2", b2)):
        if not is_traced(v) and not (0.0 <= float(v) < 1.0):
            raise ValueError(f"{name} must be in [0, 1), got {v!r}")
    check_positive_finite(eps, "eps")
    grad_q = jax.grad(lambda a: _scalar_q(q_fn, a))

    def body(t, carry):
        a, m, v = carry
        g = grad_q(a)
        m = b1 * m + (1.0 - b1) * g
        v = b2 * v + (1.0 - b2) * g * g
        k = (t + 1).astype(a.dtype)  # Adam's step counter starts at 1
        m_hat = m / (1.0 - b1**k)
        v_hat = v / (1.0 - b2**k)
        a = project(a + learning_rate * m_hat / (jnp.sqrt(v_hat) + eps))
        return a, m, v

    zeros = jnp.zeros_like(a0)
    a, _, _ = jax.lax.fori_loop(0, num_steps, body, (project(a0), zeros, zeros))
    return a, q_fn(a)


# --------------------------------------------------------------------------------------
# Starting points and the vectorised driver
# --------------------------------------------------------------------------------------


def initial_actions(
    key: Array,
    method: str,
    n_states: int,
    action_dim: int,
    previous=None,
    n_starts: int = 1,
) -> Array:
    """Starting actions ``a_{h,0}`` for every state (Algorithm 3 line 11).

    Args:
      key: PRNG key (used by "uniform" and "best-of-n").
      method: one of
        "centre"    — the box centre 0 (one start);
        "uniform"   — one start ~ U[-1, 1]^m per state;
        "previous"  — the previous episode's actions ``previous`` (one start);
        "best-of-n" — ``n_starts`` independent U[-1, 1]^m starts per state.
      n_states: number of states S.
      action_dim: m.
      previous: (S, m) actions, required by "previous" (ValueError if None).
      n_starts: number of starts; must be 1 unless method is "best-of-n".

    Returns:
      (S, n_starts, m) starting actions in the box.
    """
    if method not in INITS:
        raise ValueError(f"method must be one of {INITS}, got {method!r}")
    for name, v in (("n_states", n_states), ("action_dim", action_dim), ("n_starts", n_starts)):
        if not _is_int(v) or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    if method != "best-of-n" and n_starts != 1:
        raise ValueError(f"n_starts must be 1 for method {method!r}, got {n_starts!r}")
    shape = (n_states, n_starts, action_dim)
    if method == "centre":
        return jnp.zeros(shape)
    if method == "previous":
        if previous is None:
            raise ValueError("previous must be given (shape (n_states, action_dim)) for "
                             "method 'previous'")
        previous = jnp.asarray(previous, dtype=jnp.float64)
        if previous.shape != (n_states, action_dim):
            raise ValueError(f"previous must have shape {(n_states, action_dim)}, "
                             f"got shape {previous.shape}")
        return project(previous)[:, None, :]
    # "uniform" and "best-of-n" differ only in how many starts they allow.
    return jax.random.uniform(key, shape, dtype=jnp.float64, minval=ACTION_LOW,
                              maxval=ACTION_HIGH)


@dataclasses.dataclass(frozen=True)
class ActionSearchConfig:
    """How ``greedy_actions`` searches ``max_a Q(x, a)``.

    Attributes:
      method: "gradient" (projected gradient ascent, Eq. 24) or "adam" (Sec. 3.3.2).
      num_steps: iterations t per start, integer >= 0 (Prop. C.3's t*; see
        ``prop_c3.prop_c3_iterations``). ``greedy_actions`` can override it with a traced value.
      step_size: gradient step s > 0, or None for s = 1/L with L passed to
        ``greedy_actions`` (the step of Prop. C.3). Ignored by "adam".
      init: starting points, one of "centre", "uniform", "previous", "best-of-n"
        (see ``initial_actions``).
      n_starts: starts per state, integer >= 1; must be 1 unless init is "best-of-n".
      learning_rate: Adam's lr > 0. Ignored by "gradient".
      adam_b1: Adam's first-moment decay in [0, 1).
      adam_b2: Adam's second-moment decay in [0, 1).
      adam_eps: Adam's denominator offset > 0.
    """

    method: str = "gradient"
    num_steps: int = 100
    step_size: Optional[float] = None
    init: str = "centre"
    n_starts: int = 1
    learning_rate: float = 0.01
    adam_b1: float = 0.9
    adam_b2: float = 0.999
    adam_eps: float = 1e-8

    def __post_init__(self):
        c = "ActionSearchConfig"
        v.choice(c, "method", self.method, METHODS)
        v.integer(c, "num_steps", self.num_steps, 0)
        v.positive(c, "step_size", self.step_size, optional=True)
        v.choice(c, "init", self.init, INITS)
        v.integer(c, "n_starts", self.n_starts, 1)
        if self.init != "best-of-n" and self.n_starts != 1:
            raise v.ConfigError(f"{c}.n_starts must be 1 when init is {self.init!r} (only "
                                f"'best-of-n' uses several), got {self.n_starts!r}")
        v.positive(c, "learning_rate", self.learning_rate)
        v.in_range(c, "adam_b1", self.adam_b1, 0.0, 1.0, hi_open=True)
        v.in_range(c, "adam_b2", self.adam_b2, 0.0, 1.0, hi_open=True)
        v.positive(c, "adam_eps", self.adam_eps)


def greedy_actions(
    q_fn: StateQFn,
    starts,
    config: ActionSearchConfig,
    lipschitz=None,
    num_steps=None,
    step_size=None,
    learning_rate=None,
) -> tuple[Array, Array]:
    """Approximate ``argmax_a Q(x, a)`` for every state (Algorithm 3 lines 11-15).

    For each state x and each start, run ``config.method`` for ``num_steps`` iterations;
    keep, per state, the start whose final Q is largest. The returned value is
    ``V̂(x) = Q(x, â(x))`` of Alg. 3 line 15.

    Args:
      q_fn: ``(x_index, a) -> scalar``, differentiable in ``a`` (m,); ``x_index`` is an
        integer scalar in [0, S), traced under the vmap over states.
      starts: (S, n_starts, m) starting actions, e.g. from ``initial_actions``.
      config: ActionSearchConfig.
      lipschitz: L, scalar or (S,), the Lipschitz constant of ``∇_a Q(x, ·)``; required
        when ``config.method == "gradient"`` and ``config.step_size is None`` (s = 1/L).
      num_steps: optional override of ``config.num_steps`` (may be traced, e.g. t*).
      step_size: optional override of the gradient step, scalar or (S,) (may be traced: the
        agents pass their step, fixed or 1/L, as a number of the compiled program).
      learning_rate: optional override of ``config.learning_rate`` (may be traced).

    Returns:
      (actions (S, m), values (S,)).
    """
    starts = jnp.asarray(starts, dtype=jnp.float64)
    if starts.ndim != 3:
        raise ValueError(f"starts must have shape (n_states, n_starts, m), got shape "
                         f"{starts.shape}")
    n_states = starts.shape[0]
    steps = config.num_steps if num_steps is None else num_steps
    check_num_steps(steps)

    if config.method == "gradient":
        if step_size is not None:
            step = jnp.broadcast_to(jnp.asarray(step_size, dtype=jnp.float64), (n_states,))
        elif config.step_size is not None:
            step = jnp.full((n_states,), config.step_size, dtype=jnp.float64)
        elif lipschitz is None:
            raise ValueError("lipschitz must be given when config.step_size is None "
                             "(the default step is 1/L)")
        else:
            L = jnp.asarray(lipschitz, dtype=jnp.float64)
            if L.shape not in ((), (n_states,)):
                raise ValueError(f"lipschitz must be a scalar or have shape ({n_states},), "
                                 f"got shape {L.shape}")
            # Check on the host: inside jit even a closed-over constant becomes traced
            # once jnp touches it.
            if not is_traced(lipschitz) and not np.all(np.isfinite(np.asarray(lipschitz))
                                                        & (np.asarray(lipschitz) > 0)):
                raise ValueError(f"lipschitz must be finite and > 0, got {lipschitz!r}")
            step = jnp.broadcast_to(1.0 / L, (n_states,))

        def search(x, a0, s):
            return projected_gradient_ascent(lambda a: q_fn(x, a), a0, s, steps)
    else:
        step = jnp.zeros((n_states,))  # unused by Adam; keeps one vmap signature
        lr = config.learning_rate if learning_rate is None else learning_rate

        def search(x, a0, s):
            del s
            return adam_ascent(lambda a: q_fn(x, a), a0, lr, steps,
                               config.adam_b1, config.adam_b2, config.adam_eps)

    def per_state(x, starts_x, s):
        actions, values = jax.vmap(search, in_axes=(None, 0, None))(x, starts_x, s)
        best = jnp.argmax(values)
        return actions[best], values[best]

    xs = jnp.arange(n_states)
    return jax.vmap(per_state)(xs, starts, step)

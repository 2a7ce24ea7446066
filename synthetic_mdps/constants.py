"""Measure and check the PL constant mu and gradient-Lipschitz constant L of Q(x, .) = phi^T w.

Definitions on the box A = [-1, 1]^m (Prop. C.3, Eq. 21 of the paper, with Q* = max_A Q):

    PL:        1/2 ||grad_a Q(a)||^2 >= mu (Q* - Q(a))            for all a in A
    Lipschitz: ||grad Q(a) - grad Q(b)|| <= L ||a - b||              for all a, b in A

Method (``measure_constants``). The gradient is the family's analytic one. Q* is the
family's certified maximum (its attained value; the certified error is reported beside it).

* mu: the smallest ratio 1/2 ||grad Q||^2 / (Q* - Q) over ``n_samples`` uniform points, the
  vertices, and points on shells around the maximiser (radii 1e-3..1), then refined by
  L-BFGS-B from the 8 worst points. A sampled infimum can only over-estimate: the measured mu
  is an UPPER bound on the true PL constant, exact when the refinement finds the infimum.
  Points where Q* - Q is below 1e-12 (1 + |Q*|) are skipped (the ratio is 0/0 there).
* L: the largest spectral norm of the Hessian, by central differences (step 1e-5) of the
  analytic gradient, over half the samples, refined by L-BFGS-B from the 4 largest. A
  sampled supremum can only under-estimate: the measured L is a LOWER bound on the true
  constant (finite differences add O(1e-10 * third derivative) on top).

``check_constants`` turns a claimed (mu, L) into a verdict with a certified counterexample:
an action where 1/2 ||grad Q||^2 < mu (Q*_attained - Q) (true violation, since the true
Q* >= the attained value), or a pair (a, b) whose gradient quotient exceeds L, both
evaluated exactly rather than by finite differences.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from .core import InvalidMDPError, LinearMDP, box_vertices, require

FD_STEP = 1e-5


class MeasuredConstants(NamedTuple):
    """Numerically measured constants of ``a -> phi(x, a)^T w`` on the box.

    mu: measured PL constant (an upper bound on the true one); inf if Q is constant.
    L: measured gradient-Lipschitz constant (a lower bound on the true one).
    q_star, q_star_error: certified max of Q and its certified error.
    mu_witness: (m,) action attaining the smallest PL ratio (None if Q is constant).
    L_witness: (m,) action attaining the largest Hessian norm.
    n_points: number of actions evaluated.
    """

    mu: float
    L: float
    q_star: float
    q_star_error: float
    mu_witness: np.ndarray | None
    L_witness: np.ndarray
    n_points: int


class ConstantCheck(NamedTuple):
    """Verdict on a claimed (mu, L) for one state and weight.

    holds: both claims survived. pl_counterexample: an action violating PL (or None).
    lipschitz_counterexample: a pair (a, b) violating the Lipschitz claim (or None).
    measured: the ``MeasuredConstants`` the verdict was drawn from.
    """

    holds: bool
    pl_holds: bool
    lipschitz_holds: bool
    pl_counterexample: np.ndarray | None
    lipschitz_counterexample: tuple[np.ndarray, np.ndarray] | None
    measured: MeasuredConstants

    def summary(self) -> str:
        if self.holds:
            return "holds"
        parts = []
        if self.pl_counterexample is not None:
            parts.append(f"PL fails at a={np.array2string(self.pl_counterexample, precision=4)}")
        if self.lipschitz_counterexample is not None:
            a, b = self.lipschitz_counterexample
            parts.append(f"Lipschitz fails between a={np.array2string(a, precision=4)} "
                         f"and b={np.array2string(b, precision=4)}")
        return "; ".join(parts)


class Objective:
    """Q, grad Q and the Hessian norm of one state's ``phi^T w``, batched over actions."""

    def __init__(self, mdp: LinearMDP, x: int, w: np.ndarray):
        # The entry of measure_constants and check_constants: refuse input whose answer would be
        # NaN or silently wrong (a NaN weight compares False everywhere, so "holds" would pass).
        require(isinstance(mdp, LinearMDP), f"mdp must be a LinearMDP (sm.make(...)), got "
                                            f"{type(mdp).__name__}")
        require(isinstance(x, (int, np.integer)) and not isinstance(x, bool)
                and 0 <= x < mdp.n_states, f"x must be a state in [0, {mdp.n_states - 1}], "
                                           f"got {x!r}")
        try:
            w = np.asarray(w, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidMDPError(f"w must be a vector of {mdp.feature_dim} numbers, got {w!r}") \
                from None
        require(w.shape == (mdp.feature_dim,), f"w must have shape ({mdp.feature_dim},), got "
                                               f"shape {w.shape}")
        require(bool(np.all(np.isfinite(w))), f"w must be finite, got {w.tolist()}")
        self.fm, self.x, self.w = mdp.feature_map, int(x), w
        self.m = mdp.action_dim

    def value(self, a):
        return self.fm.q_value(np.full(len(a), self.x), a, self.w)

    def grad(self, a):
        return self.fm.q_gradient(np.full(len(a), self.x), a, self.w)

    def hessian_norm(self, a):
        a = np.clip(a, -1 + FD_STEP, 1 - FD_STEP)
        eye = FD_STEP * np.eye(self.m)
        cols = [(self.grad(a + e) - self.grad(a - e)) / (2 * FD_STEP) for e in eye]
        hess = np.stack(cols, axis=-1)
        hess = 0.5 * (hess + np.swapaxes(hess, -1, -2))
        return np.abs(np.linalg.eigvalsh(hess)).max(axis=-1)


def _sample_actions(m: int, n: int, centre: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    vertices = box_vertices(m) if m <= 8 else rng.choice([-1.0, 1.0], size=(256, m))
    directions = rng.standard_normal((n // 4, m))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = 10.0 ** rng.uniform(-3, 0, size=(n // 4, 1))
    shells = np.clip(centre + radii * directions, -1, 1)
    return np.concatenate([rng.uniform(-1, 1, (n, m)), vertices, shells])


def measure_constants(mdp: LinearMDP, x: int, w, n_samples: int = 2048,
                      seed: int = 0) -> MeasuredConstants:
    """Measure mu and L of ``a -> phi(x, a)^T w`` on the box (method in the module doc)."""
    obj = Objective(mdp, x, w)
    best = mdp.feature_map.maximize(obj.w, states=np.array([obj.x]))
    q_star, q_err, a_star = float(best.values[0]), float(best.error[0]), best.actions[0]
    rng = np.random.default_rng(seed)
    a = _sample_actions(obj.m, n_samples, a_star, rng)
    bounds = [(-1.0, 1.0)] * obj.m
    threshold = 1e-12 * (1.0 + abs(q_star))

    def ratio(points):
        gap = q_star - obj.value(points)
        g2 = 0.5 * (obj.grad(points) ** 2).sum(axis=1)
        return np.where(gap > threshold, g2 / np.maximum(gap, threshold), np.inf)

    ratios = ratio(a)
    mu_witness = None
    mu = float(np.min(ratios, initial=np.inf))
    if np.isfinite(mu):
        mu_witness = a[np.argmin(ratios)]
        for start in a[np.argsort(ratios)[:8]]:
            res = minimize(lambda v: float(ratio(v[None])[0]) if np.isfinite(ratio(v[None])[0])
                           else 1e300, start, method="L-BFGS-B", bounds=bounds)
            if res.fun < mu:
                mu, mu_witness = float(res.fun), np.clip(res.x, -1, 1)

    half = a[: max(len(a) // 2, 1)]
    norms = obj.hessian_norm(half)
    L, L_witness = float(norms.max()), half[np.argmax(norms)]
    for start in half[np.argsort(-norms)[:4]]:
        res = minimize(lambda v: -float(obj.hessian_norm(v[None])[0]), start, method="L-BFGS-B",
                       bounds=bounds)
        if -res.fun > L:
            L, L_witness = float(-res.fun), np.clip(res.x, -1, 1)
    return MeasuredConstants(mu, L, q_star, q_err, mu_witness, L_witness, len(a))


def pl_condition_number(mdp: LinearMDP, plan) -> float:
    """Largest analytic L / mu over every optimal Q*_h(x, .) of a family that claims PL.

    This is the L/mu of Prop. C.3's t* for the instance (theory mode uses it); inf where the
    sign condition fails for some Q*_h (mu = 0 there).
    """
    fm = mdp.feature_map
    if not fm.claims_pl:
        raise ValueError(f"family {mdp.family!r} has no analytic PL constant")
    worst = 0.0
    for w in plan.Q_weights:
        L, mu = np.asarray(fm.lipschitz_bound(w)), np.asarray(fm.pl_constant(w))
        ratio = np.where(mu > 0, L / np.where(mu > 0, mu, 1.0), np.inf)
        worst = max(worst, float(np.max(ratio)))
    return worst


def check_constants(mdp: LinearMDP, x: int, w, mu: float, L: float, n_samples: int = 2048,
                    seed: int = 0) -> ConstantCheck:
    """Check a claimed PL constant ``mu`` and Lipschitz constant ``L`` for (x, w).

    Returns a ``ConstantCheck``; a counterexample is reported only when it is a true
    violation evaluated exactly (see the module docstring).
    """
    obj = Objective(mdp, x, w)
    for name, value in (("mu", mu), ("L", L)):
        require(isinstance(value, (int, float, np.integer, np.floating))
                and not isinstance(value, bool) and math.isfinite(value) and value >= 0,
                f"{name} must be a finite number >= 0, got {value!r}")
    measured = measure_constants(mdp, x, w, n_samples=n_samples, seed=seed)
    slack = 1e-9 * (1.0 + abs(measured.q_star))

    pl_cex = None
    if measured.mu_witness is not None:
        a = measured.mu_witness[None]
        lhs = 0.5 * float((obj.grad(a) ** 2).sum())
        rhs = mu * (measured.q_star - float(obj.value(a)[0]))
        if lhs < rhs - slack:
            pl_cex = measured.mu_witness

    lip_cex = None
    a = np.clip(measured.L_witness, -1 + 1e-3, 1 - 1e-3)
    hess_dir = top_hessian_direction(obj, a)
    for delta in (1e-3, 1e-4, 1e-2):
        b = np.clip(a + delta * hess_dir, -1, 1)
        if np.allclose(a, b):
            continue
        quotient = (np.linalg.norm(obj.grad(a[None]) - obj.grad(b[None]))
                    / np.linalg.norm(a - b))
        if quotient > L * (1 + 1e-9) + 1e-12:
            lip_cex = (a, b)
            break
    return ConstantCheck(pl_cex is None and lip_cex is None, pl_cex is None, lip_cex is None,
                         pl_cex, lip_cex, measured)


def top_hessian_direction(obj: Objective, a: np.ndarray) -> np.ndarray:
    """The unit eigenvector of the finite-difference Hessian of ``obj`` at the action ``a``
    (m,) with the largest absolute eigenvalue: where the curvature is steepest."""
    eye = FD_STEP * np.eye(obj.m)
    hess = np.stack([(obj.grad((a + e)[None]) - obj.grad((a - e)[None]))[0] / (2 * FD_STEP)
                     for e in eye], axis=-1)
    vals, vecs = np.linalg.eigh(0.5 * (hess + hess.T))
    return vecs[:, np.argmax(np.abs(vals))]

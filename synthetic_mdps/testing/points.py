"""Exact checks of one claim at one point, the local optimisers (L-BFGS-B on the violation) that
move from a start to a worse point, and the batched scores of a space-filling design that pick
the starts. A ``Finding`` with ratio > 1 is a violation.

Every ratio is scale-aware: the claimed side over the other side PLUS the slack that
``check_constants`` allows (PL: mu (Q* - Q) / (1/2 ||grad Q||^2 + slack); L: the gradient
quotient / (L (1 + 1e-9) + 1e-12 + the rounding of the quotient, 1e-13 (1 + |g(a)| + |g(b)|)
/ |a - b|); the maximum: (Q - max) / (error + slack)). So the ratio is
> 1 exactly when the violation is confirmed beyond the slack, and near an optimum, where both
sides are rounding noise far below the slack, it is near 0, not 1e+159.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from ..constants import FD_STEP, Objective, top_hessian_direction
from ..core import LinearMDP

SIMPLEX_TOLERANCE = 1e-9


class Finding(NamedTuple):
    """One evaluated point: ``ratio`` > 1 (or ``violated``) means the claim fails there.

    ``where``: the point (family, parameters, seed, state, weight, actions); ``text``: both
    sides of the inequality, with their exact float64 values. ``checked`` False: the example
    made no claim to test (PL where pl_constant(w) is 0 at every state); ``cover``: which kind
    of weight the example drew (``family_check`` counts them for the verdict line).
    """

    violated: bool
    ratio: float
    where: str
    text: str
    checked: bool = True
    cover: str = ""


def fmt_array(a) -> str:
    """An array on one line at 6 digits: how a counterexample's point is shown."""
    return np.array2string(np.asarray(a), precision=6, separator=", ", max_line_width=10**6)


def _q_and_grad(fm, x: int, a: np.ndarray, w: np.ndarray):
    xs = np.full(len(a), x)
    return fm.q_value(xs, a, w), fm.q_gradient(xs, a, w)


def _lbfgs(fun, start: np.ndarray, iterations: int = 40) -> np.ndarray:
    """L-BFGS-B on the box from ``start``; the start itself when that is no better."""
    try:
        res = minimize(lambda v: float(fun(v)), start, method="L-BFGS-B",
                       bounds=[(-1.0, 1.0)] * len(start), options=dict(maxiter=iterations))
        best = np.clip(res.x, -1.0, 1.0)
    except (ValueError, FloatingPointError):
        return start
    return best if fun(best) < fun(start) else start


def pl_point(mdp: LinearMDP, x: int, w: np.ndarray, mu: float, q_star: float,
             a: np.ndarray, refine: bool = True) -> tuple[np.ndarray, Finding]:
    """The PL inequality at the worst point near ``a``: 1/2 ||grad Q||^2 >= mu (Q* - Q)."""
    fm = mdp.feature_map

    def sides(b):
        q, g = _q_and_grad(fm, x, b[None], w)
        return 0.5 * float((g ** 2).sum()), mu * (q_star - float(q[0]))

    slack = pl_slack(q_star)
    if refine and mu > 0:
        a = _lbfgs(lambda b: (lambda l, r: -r / (l + slack))(*sides(b)), a)
    lhs, rhs = sides(a)
    ratio = rhs / (lhs + slack)
    text = (f"1/2 ||grad Q||^2 = {lhs:.12g} {'<' if lhs < rhs else '>='} "
            f"mu (Q* - Q) = {mu:.12g} * ({q_star:.12g} - {q_star - rhs / mu if mu else q_star:.12g})"
            f" = {rhs:.12g}")
    return a, Finding(lhs < rhs - slack, ratio, f"a={fmt_array(a)}", text)


def pl_slack(q_star: float) -> float:
    """The slack of the PL and maximum checks: 1e-9 (1 + |Q*|) (``check_constants``'s)."""
    return 1e-9 * (1.0 + abs(q_star))


def lipschitz_limit(L) -> np.ndarray:
    """What a gradient quotient must exceed to violate L: L (1 + 1e-9) + 1e-12."""
    return np.asarray(L) * (1 + 1e-9) + 1e-12


def segment_starts(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """33 points on the segment [a, b] and 33 on the segment from a to the corner of its
    orthant: (66, m). Two independent draws cross a narrow curved band far more often than one
    point falls in it; corners are where bounds bend."""
    t = np.linspace(0.0, 1.0, 33)[:, None]
    corner = np.where(a >= 0, 1.0, -1.0)
    return np.concatenate([a + t * (b - a), a + t * (corner - a)])


def lipschitz_point(mdp: LinearMDP, x: int, w: np.ndarray, L: float, a: np.ndarray,
                    b: np.ndarray, refine: bool = True,
                    start: np.ndarray | None = None) -> tuple[tuple, Finding]:
    """The gradient-Lipschitz inequality at the worst pair found from (a, b): the drawn pair,
    and pairs (a', a' + delta v) along the top Hessian direction v at the a' that L-BFGS-B
    finds maximising the (central-difference) Hessian norm, started from ``start`` or else
    from the most curved point on the segments from a to b and from a to the corner of a's
    orthant."""
    obj = Objective(mdp, int(x), w)
    pairs = [(a, b)]
    if refine:
        if start is None:
            segment = segment_starts(a, b)
            start = segment[np.argmax(obj.hessian_norm(segment))]
        start = np.clip(start, -1 + 1e-3, 1 - 1e-3)
        top = _lbfgs(lambda v: -float(obj.hessian_norm(v[None])[0]), start)
        top = np.clip(top, -1 + 1e-3, 1 - 1e-3)
        v = top_hessian_direction(obj, top)
        pairs += [(top, np.clip(top + delta * v, -1, 1)) for delta in (1e-3, 1e-4, 1e-2)]
    best = None
    for p, q in pairs:
        dist = float(np.linalg.norm(p - q))
        if dist == 0.0:
            continue
        gp, gq = obj.grad(p[None])[0], obj.grad(q[None])[0]
        quotient = float(np.linalg.norm(gp - gq)) / dist
        # What rounding can put into the quotient: gradients carry ~1e-13 (1 + |g|) of error,
        # divided by the distance (at a = 1 - 1e-16, b = 1 it alone gives 0.125).
        limit = float(lipschitz_limit(L)) + 1e-13 * (1.0 + float(np.linalg.norm(gp))
                                                     + float(np.linalg.norm(gq))) / dist
        if best is None or quotient / limit > best[0] / best[3]:
            best = (quotient, p, q, limit)
    if best is None:
        return (a, b), Finding(False, 0.0, f"a=b={fmt_array(a)}", "a = b: nothing to compare")
    quotient, p, q, limit = best
    ratio = quotient / limit
    text = (f"||grad Q(a) - grad Q(b)|| / ||a - b|| = {quotient:.12g} "
            f"{'>' if quotient > L else '<='} L = {L:.12g}")
    return (p, q), Finding(quotient > limit, ratio,
                           f"a={fmt_array(p)}, b={fmt_array(q)}", text)


def max_point(mdp: LinearMDP, x: int, w: np.ndarray, best, a: np.ndarray,
              refine: bool = True) -> tuple[np.ndarray, Finding]:
    """Q at the best action found from ``a`` by L-BFGS-B vs the certified maximum of state x.

    ``best``: ``maximize(w, states=[x])``. Also checks what the certificate rests on: its
    action inside the box, its value attained there, its error a finite number >= 0.
    """
    fm = mdp.feature_map
    action, value, error = best.actions[0], float(best.values[0]), float(best.error[0])
    slack = pl_slack(value)
    attained = float(fm.q_value(np.array([x]), action[None], w)[0])
    if not (np.all(np.abs(action) <= 1.0) and math.isfinite(error) and error >= 0
            and abs(attained - value) <= slack):
        return a, Finding(True, math.inf, f"maximize's action {fmt_array(action)}",
                          f"certificate is malformed: value {value:.12g}, Q there "
                          f"{attained:.12g}, error {error!r}")
    if refine:
        def neg(b):
            q, g = _q_and_grad(fm, x, b[None], w)
            return -float(q[0]), -g[0]
        try:
            res = minimize(neg, a, jac=True, method="L-BFGS-B", bounds=[(-1.0, 1.0)] * len(a),
                           options=dict(maxiter=60))
            cand = np.clip(res.x, -1.0, 1.0)
            if neg(cand)[0] < neg(a)[0]:
                a = cand
        except (ValueError, FloatingPointError):
            pass
    q = float(fm.q_value(np.array([x]), a[None], w)[0])
    ratio = (q - value) / (error + slack)
    text = (f"Q(a) = {q:.12g} {'>' if q > value + error else '<='} certified max + error = "
            f"{value:.12g} + {error:.3g} (maximize's action {fmt_array(action)})")
    return a, Finding(q > value + error + slack, ratio, f"a={fmt_array(a)}", text)


def valid_point(mdp: LinearMDP, x: int, a: np.ndarray) -> Finding:
    """phi(x, a) on the simplex, P_h(.|x, a) a distribution and r_h(x, a) in [0, 1], every h."""
    phi = np.asarray(mdp.features(np.array([x]), a[None]))[0]
    P = phi @ mdp.mu                                                     # (H, S)
    r = mdp.theta @ phi                                                  # (H,)
    excess = max(float(np.abs(phi.sum() - 1.0)), float(-phi.min()), float(-P.min()),
                 float(np.abs(P.sum(axis=1) - 1.0).max()), float(-r.min()), float(r.max() - 1.0))
    if not np.all(np.isfinite(phi)):
        excess = math.inf
    text = (f"phi sums to {phi.sum():.15g} (min {phi.min():.3g}); P rows sum to "
            f"[{P.sum(axis=1).min():.15g}, {P.sum(axis=1).max():.15g}]; r in "
            f"[{r.min():.6g}, {r.max():.6g}]")
    return Finding(excess > SIMPLEX_TOLERANCE, excess / SIMPLEX_TOLERANCE, f"a={fmt_array(a)}", text)



# ---------------------------------------------------------------------------------------------
# Batched scores of a design: one ratio per (state, action) pair, the same ratios as the
# Findings above (without refinement), so the worst pairs are the starts worth refining.

def design_actions(m: int, n: int, seed: int) -> np.ndarray:
    """``n`` (a power of 2) scrambled-Sobol actions in [-1, 1]^m: (n, m). Every axis-aligned
    cell of the box with volume 2^m / n holds about one point, so a region of 5% of the box
    holds about n / 20 of them, whatever the seed."""
    from scipy.stats import qmc
    return 2.0 * qmc.Sobol(m, scramble=True, seed=seed).random(n) - 1.0


def pl_scores(mdp: LinearMDP, w: np.ndarray, mu: np.ndarray, q_star: np.ndarray,
              x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """PL ratios mu(x) (Q*(x) - Q) / (1/2 ||grad Q||^2 + slack): x (n,), a (n, m) -> (n,);
    mu, q_star: (S,)."""
    q, g = _q_and_grad_at(mdp.feature_map, x, a, w)
    slack = 1e-9 * (1.0 + np.abs(q_star[x]))
    return mu[x] * (q_star[x] - q) / (0.5 * (g ** 2).sum(axis=-1) + slack)


def max_scores(mdp: LinearMDP, w: np.ndarray, values: np.ndarray, errors: np.ndarray,
               x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(Q(x, a) - max(x)) / (error(x) + slack): x (n,), a (n, m) -> (n,); values, errors: (S,)."""
    q = mdp.feature_map.q_value(x, a, w)
    return (q - values[x]) / (errors[x] + 1e-9 * (1.0 + np.abs(values[x])))


def hessian_norms(mdp: LinearMDP, w: np.ndarray, x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """||Hess_a Q(x, a)||_2 by central differences of grad Q (step 1e-5), batched over the
    pairs: x (n,), a (n, m) -> (n,). One gradient call for all 2m shifted copies."""
    fm, m = mdp.feature_map, a.shape[-1]
    a = np.clip(a, -1 + FD_STEP, 1 - FD_STEP)
    eye = FD_STEP * np.eye(m)
    shifted = np.concatenate([a + e for e in eye] + [a - e for e in eye])     # (2m n, m)
    g = fm.q_gradient(np.tile(x, 2 * m), shifted, w).reshape(2, m, len(a), m)
    hess = np.moveaxis((g[0] - g[1]) / (2 * FD_STEP), 0, -1)                 # (n, m, m)
    hess = 0.5 * (hess + np.swapaxes(hess, -1, -2))
    return np.abs(np.linalg.eigvalsh(hess)).max(axis=-1)


def valid_scores(mdp: LinearMDP, x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The excess of ``valid_point`` over its tolerance at each pair: x (n,), a (n, m) -> (n,)."""
    phi = np.asarray(mdp.features(x, a))                                     # (n, d)
    P = np.einsum("nd,hds->nhs", phi, mdp.mu)
    r = np.einsum("hd,nd->nh", mdp.theta, phi)
    excess = np.stack([np.abs(phi.sum(-1) - 1.0), -phi.min(-1), -P.min((-1, -2)),
                       np.abs(P.sum(-1) - 1.0).max(-1), -r.min(-1), r.max(-1) - 1.0]).max(0)
    return np.where(np.all(np.isfinite(phi), axis=-1), excess, np.inf) / SIMPLEX_TOLERANCE


def _q_and_grad_at(fm, x: np.ndarray, a: np.ndarray, w: np.ndarray):
    if hasattr(fm, "q_and_gradient"):
        return fm.q_and_gradient(x, a, w)
    return fm.q_value(x, a, w), fm.q_gradient(x, a, w)

"""Certified global maximisation of smooth functions over the box ``[-1, 1]^m``.

Branch and bound over cubes, vectorised over many independent problems (one per state).
For a cube with centre ``c`` and half-width ``h``, an ``L``-Lipschitz gradient gives, for
every ``a`` in the cube (Taylor with the Lipschitz remainder):

    f(a) <= f(c) + grad f(c) . (a - c) + L/2 ||a - c||^2
         <= f(c) + h ||grad f(c)||_1 + L m h^2 / 2                     (upper bound UB)

and the incumbent (the best value attained at an actual action) is a lower bound LB. Cubes
with UB <= LB cannot hold a better point and are dropped; the others are split into 2^m
children. After each level the incumbent is improved by projected gradient ascent with step
1/L, adapted (monotone: only improvements are kept). A problem is finished when every remaining cube has
UB <= LB + tolerance; its certified error is ``max(UB) - LB`` over its remaining cubes
(so ``error <= tolerance`` unless ``max_depth`` is reached first, in which case the true,
larger, certified error is reported: never a claim the search did not earn).

A global L makes flat regions expensive (a plateau within the tolerance of the maximum
survives until L m h^2 / 2 < tolerance), so the evaluation callback may also return a valid
Lipschitz constant of the gradient on each cube, typically far smaller than the global one
away from where the function bends; the smaller of the two is used.

Memory is bounded by ``max_cells``: when splitting would exceed it, the problems holding the
most cubes stop where they are (their certified error, larger than the tolerance, is what
they report) and the others go on. The number of surviving cubes near a maximiser grows like
(L / curvature)^(m/2), so this is what bounds the cost for m >= 3.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

# (idx (n,), a (n, dim), half) -> (f (n,), grad (n, dim), cube Lipschitz bound (n,) or None)
Evaluate = Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, np.ndarray, np.ndarray | None]]


def _grid(n: int, dim: int) -> np.ndarray:
    """Centres of an ``n^dim`` grid of equal cubes tiling the box: (n^dim, dim)."""
    ticks = -1.0 + (2.0 * np.arange(n) + 1.0) / n
    return np.array(np.meshgrid(*([ticks] * dim), indexing="ij")).reshape(dim, -1).T


def _children_offsets(dim: int) -> np.ndarray:
    """The 2^dim sign patterns (2^dim, dim) that place a cube's children."""
    return _grid(2, dim)   # entries +-1/2, i.e. +-h/2 once scaled by the parent's h


def _segment_argmax(owner: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each owner present: (owners (P,), index of its largest value (P,))."""
    order = np.lexsort((-values, owner))
    first = np.ones(len(order), dtype=bool)
    first[1:] = owner[order][1:] != owner[order][:-1]
    best = order[first]
    return owner[best], best


def _local_ascent(evaluate, owners: np.ndarray, a: np.ndarray, t: np.ndarray,
                  ascent_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Projected gradient ascent of problems ``owners`` from ``a`` (n, dim) with steps ``t``
    (n,), each doubled after an improvement and halved after a failure; only improvements are
    kept. Returns (actions (n, dim), values (n,) attained there)."""
    fa, ga, _ = evaluate(owners, a)
    for _ in range(ascent_steps):
        trial = np.clip(a + t[:, None] * ga, -1.0, 1.0)
        ft, gt, _ = evaluate(owners, trial)
        better = ft > fa
        a[better], fa[better], ga[better] = trial[better], ft[better], gt[better]
        t = np.where(better, 2.0 * t, 0.5 * t)
    return a, fa


def _within_budget(keep: np.ndarray, owner: np.ndarray, n_problems: int, n_children: int,
                   max_cells: int) -> np.ndarray:
    """``keep`` (cells,) with, when the children would exceed ``max_cells``, only the problems
    with the fewest cubes going on."""
    counts = np.bincount(owner[keep], minlength=n_problems) * n_children
    if counts.sum() > max_cells:
        order = np.argsort(counts, kind="stable")
        allowed = np.zeros(n_problems, dtype=bool)
        allowed[order[np.cumsum(counts[order]) <= max_cells]] = True
        keep &= allowed[owner]
    return keep


def certified_maximize(evaluate_fn: Evaluate, *, n_problems: int, dim: int,
                       lipschitz: np.ndarray, tolerance: np.ndarray, max_depth: int = 48,
                       ascent_steps: int = 8, initial_cells: int = 64,
                       chunk: int = 262_144, max_cells: int = 1_000_000,
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maximise ``n_problems`` functions over ``[-1, 1]^dim`` with certified error.

    Args:
        evaluate_fn: ``(idx (n,), a (n, dim), half) -> (f (n,), grad (n, dim), cube_L)``
            evaluating problem ``idx[i]`` at ``a[i]``; ``cube_L`` (n,) is a valid gradient-
            Lipschitz constant on the cube of half-width ``half`` around ``a[i]``, or None.
        lipschitz: (N,) a valid gradient-Lipschitz constant of each function on the box.
        tolerance: (N,) target certified error of each problem.
    Returns:
        actions (N, dim), values (N,) attained there, certified error (N,) >= 0.
    """
    lipschitz = np.asarray(lipschitz, dtype=np.float64)
    tolerance = np.broadcast_to(np.asarray(tolerance, dtype=np.float64), (n_problems,))
    n0 = max(2, int(round(initial_cells ** (1.0 / dim))))
    half = 1.0 / n0
    grid = _grid(n0, dim)
    owner = np.repeat(np.arange(n_problems), len(grid))
    centre = np.tile(grid, (n_problems, 1))
    step = np.divide(1.0, lipschitz, out=np.zeros_like(lipschitz), where=lipschitz > 0)

    best_a = np.zeros((n_problems, dim))
    best_v = np.full(n_problems, -np.inf)
    error = np.zeros(n_problems)
    offsets = _children_offsets(dim)

    def evaluate(idx, a, half=0.0):
        """f, grad and the cube curvature bound (global L where none is given), in chunks."""
        out_f, out_g, out_L = np.empty(len(idx)), np.empty((len(idx), dim)), lipschitz[idx].copy()
        for s in range(0, len(idx), chunk):
            f, g, cube_L = evaluate_fn(idx[s:s + chunk], a[s:s + chunk], half)
            out_f[s:s + chunk], out_g[s:s + chunk] = f, g
            if cube_L is not None:
                np.minimum(out_L[s:s + chunk], cube_L, out=out_L[s:s + chunk])
        return out_f, out_g, out_L

    def offer(idx, a, f):
        """Keep ``a`` as incumbent of ``idx`` where it beats the current one."""
        better = f > best_v[idx]
        best_v[idx[better]], best_a[idx[better]] = f[better], a[better]

    for depth in range(max_depth + 1):
        f, g, curvature = evaluate(owner, centre, half)
        owners, arg = _segment_argmax(owner, f)
        offer(owners, centre[arg], f[arg])

        # Local refinement of the incumbent: projected gradient ascent from step 1/L, the step
        # doubled after an improvement and halved after a failure (only improvements are
        # kept, so the incumbent stays a value attained at an action in the box).
        a, fa = _local_ascent(evaluate, owners, best_a[owners].copy(), step[owners].copy(),
                              ascent_steps)
        offer(owners, a, fa)

        ub = f + half * np.abs(g).sum(axis=1) + 0.5 * curvature * dim * half ** 2
        max_ub = np.full(n_problems, -np.inf)
        np.maximum.at(max_ub, owner, ub)
        gap = np.maximum(max_ub[owners] - best_v[owners], 0.0)
        error[owners] = gap
        unfinished = np.zeros(n_problems, dtype=bool)
        unfinished[owners[gap > tolerance[owners]]] = True

        keep = _within_budget(unfinished[owner] & (ub > best_v[owner]), owner, n_problems,
                              len(offsets), max_cells)
        if depth == max_depth or not keep.any():
            break
        # Split the surviving cubes into 2^dim children of half-width half/2.
        owner = np.repeat(owner[keep], len(offsets))
        centre = (centre[keep][:, None, :] + half * offsets[None, :, :]).reshape(-1, dim)
        half /= 2.0

    return best_a, best_v, error

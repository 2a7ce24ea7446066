"""Outcome measures that see exploration on MountainCarContinuous: flag hits, first-hit episodes,
solved fractions with Wilson intervals, and the first-hit survival curve.

A training episode *hits the flag* exactly when its return is positive: reaching x >= 0.45 pays
+100, and the control cost is at most 0.1 a² per step over at most 999 steps, 99.9 < 100 (with
|a| <= 1), so no episode without the flag is positive and none with it is not
(``pets.envs``). The measures therefore read only the stored training episode returns.

* ``first_hit(returns)``: the 1-based index of the first training episode with a hit, or None.
* ``wilson(k, n)``: the Wilson score interval of a binomial proportion (95% by default).
  At k = 0 it is [0, z²/(n + z²)], not the empty [0, 0] of the plain (Wald) interval.
* ``episodes_before_hit(first_hits, n_episodes)``: per seed, the training episodes it ran
  before its first hit, capped at ``n_episodes`` (a seed without a hit counts all of them).
  Its mean is the area under the survival curve over episodes 1..n_episodes (the
  restricted mean survival time), so a difference of two arms' means compares their whole
  survival curves, not only their last point: it still separates arms that all hit in the end.
* ``survival(first_hits, n_episodes)``: per episode e = 0..n_episodes, the fraction of seeds
  with no hit in episodes 1..e, with a Wilson interval at each e. Every seed runs the same
  budget, so nothing is censored before the last episode and the survival curve is the
  empirical fraction (Kaplan-Meier with no censoring); a seed whose run ended with fewer
  episodes (a shorter budget) is refused rather than silently censored.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

__all__ = ["hits", "first_hit", "episodes_before_hit", "wilson", "survival",
           "difference_ci", "Z95"]

Z95 = 1.959963984540054   # the standard normal's 97.5% quantile


def hits(returns: Sequence[float]) -> np.ndarray:
    """Which training episodes hit the flag: return > 0 (module docstring)."""
    return np.asarray(returns, dtype=float) > 0.0


def first_hit(returns: Sequence[float]) -> Optional[int]:
    """The 1-based index of the first training episode that hit the flag, or None."""
    h = np.flatnonzero(hits(returns))
    return int(h[0]) + 1 if h.size else None


def episodes_before_hit(first_hits: Sequence[Optional[int]], n_episodes: int) -> np.ndarray:
    """(seeds,) float: per seed, min(first hit - 1, n_episodes), and n_episodes without a hit.

    Its mean equals ``survival(first_hits, n_episodes)[1][1:].sum()``: a seed whose first hit
    is episode f is alive at e = 1..f - 1, min(f - 1, n_episodes) of the points 1..n_episodes.
    """
    if n_episodes < 1:
        raise ValueError(f"episodes_before_hit needs n_episodes >= 1, got {n_episodes}")
    return np.array([n_episodes if f is None else min(f - 1, n_episodes) for f in first_hits],
                    dtype=float)


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval (lo, hi) of k successes in n trials (n >= 1)."""
    if not (0 <= k <= n and n >= 1):
        raise ValueError(f"wilson needs 0 <= k <= n and n >= 1, got k={k}, n={n}")
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def survival(first_hits: Sequence[Optional[int]], n_episodes: int,
             episodes_run: Optional[Sequence[int]] = None, z: float = Z95):
    """The first-hit survival curve over ``n_episodes`` training episodes.

    Args:
      first_hits: per seed, ``first_hit`` of its returns (None: no hit).
      n_episodes: the episodes every seed ran.
      episodes_run: per seed, the episodes it actually ran (checked >= n_episodes).

    Returns:
      (episodes (E+1,) 0..n_episodes, surviving fraction (E+1,), lo (E+1,), hi (E+1,)).
    """
    n = len(first_hits)
    if n == 0:
        raise ValueError("survival needs at least one seed")
    if episodes_run is not None and min(episodes_run) < n_episodes:
        raise ValueError(f"a seed ran {min(episodes_run)} episodes, fewer than {n_episodes}: "
                         f"cut n_episodes to the shortest run")
    e = np.arange(n_episodes + 1)
    firsts = np.array([np.inf if f is None else f for f in first_hits])
    alive = np.array([(firsts > x).sum() for x in e])
    lo, hi = zip(*(wilson(int(a), n, z) for a in alive))
    return e, alive / n, np.array(lo), np.array(hi)


def difference_ci(a: Sequence[float], b: Sequence[float], n_boot: int = 10_000,
                  seed: int = 0, level: float = 0.95) -> tuple[float, float, float]:
    """mean(a) - mean(b) and its percentile bootstrap interval, each arm's seeds resampled
    with replacement on its own (``n_boot`` resamples from ``np.random.default_rng(seed)``)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size == 0 or b.size == 0:
        raise ValueError("difference_ci needs at least one seed per arm")
    rng = np.random.default_rng(seed)
    da = a[rng.integers(0, a.size, (n_boot, a.size))].mean(axis=1)
    db = b[rng.integers(0, b.size, (n_boot, b.size))].mean(axis=1)
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(da - db, [tail, 100 - tail])
    return float(a.mean() - b.mean()), float(lo), float(hi)

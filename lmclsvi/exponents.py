"""The estimators behind ``lmclsvi report``: log-log slopes, bootstrap CIs (over seeds, and
hierarchical over instances then seeds), the exponent in T of one group of runs by three
estimators, the exponent across groups, the ratio to Theorem C.10's bound and the verdicts.

Two estimators of the exponent in T: ``exponent_T`` is the mean of per-seed tail slopes (k >=
K/4); ``exponent_T_curve`` is the slope of the seed-MEAN cumulative regret (the expected regret
the theorem bounds) over 24 log-spaced episodes in [K/16, K], with a bootstrap CI resampling
seeds: a single seed's regret is a staircase, so per-seed slopes scatter far more than the
expected curve's. Both can mislead: linear regret after an early transient, R = c0 + c1 T, has a
log-log slope well below 1 over any finite window (eps-greedy fitted 0.54 over [K/4, K] at K =
2000 on a prototype of ``pl-curved`` while paying its constant floor every episode; on
``pl-curved`` its slope over [K/16, K] at K = 2000 is 0.81 [0.71, 0.92]). So the report also
gives ``exponent_T_increments`` = 1 + the slope of the mean regret PER EPISODE over the same
log-spaced windows, which an offset does not bias: 0.5 for R ~ sqrt(T), 1.0 for linear regret
with any offset, 0 for regret that stops (per-episode regret below ``REGRET_FLOOR`` in the last
window).
"""

from __future__ import annotations

import numpy as np

from .groups import Group

CURVE_POINTS = 24             # log-spaced episodes of the mean-curve fit
CURVE_START_FRACTION = 1 / 16  # ... over [K/16, K]
REGRET_FLOOR = 1e-9           # per-episode regret below this is rounding (V* is O(H))
N_BOOTSTRAP = 2000
TAIL_FRACTION = 0.25          # exponent in T is fitted over k >= K/4


def hierarchical_bootstrap(values: np.ndarray, statistic, n: int = N_BOOTSTRAP,
                           seed: int = 0) -> tuple[float, tuple[float, float]]:
    """``statistic`` of the instance-mean of seed-means, with a two-level percentile CI.

    values: (instances, seeds, P), e.g. cumulative regret at P episodes. statistic: (P,) ->
    float. Each replicate draws instances with replacement, then, within each drawn instance,
    its seeds with replacement, and averages: the CI carries the spread between instances
    (which one instance's seeds cannot show) and between seeds.
    """
    values = np.asarray(values, dtype=float)
    n_inst, n_seeds = values.shape[:2]
    value = float(statistic(values.mean(axis=(0, 1))))
    if n_inst * n_seeds < 2 or not np.isfinite(value):
        return value, (value, value)
    curves = hierarchical_replicates(values, n, np.random.default_rng(seed))  # (n, P)
    boot = np.array([statistic(c) for c in curves])
    boot = boot[np.isfinite(boot)]
    if not len(boot):
        return value, (float("nan"), float("nan"))
    return value, (float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975)))


def hierarchical_replicates(values: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` two-level bootstrap replicates of the instance-mean of seed-means: (n, P).

    values: (instances, seeds, P). A replicate draws the instances with replacement, then,
    within each drawn instance, its seeds with replacement; the draws come from ``rng`` in
    that order. The replicates' variance is var_between / I + mean(var_within) / (I S), with
    the plug-in (divide by n) variances between the I instance means and within each
    instance's S seeds: the spread between instances and the one between seeds.
    """
    n_inst, n_seeds = values.shape[:2]
    inst = rng.integers(0, n_inst, (n, n_inst))
    seeds = rng.integers(0, n_seeds, (n, n_inst, n_seeds))
    return values[inst[..., None], seeds].mean(axis=(1, 2))


def increments_exponent(edges: np.ndarray, curve: np.ndarray) -> float:
    """1 + slope of the per-episode regret between ``edges`` (curve = cumulative at edges)."""
    mid = np.sqrt(edges[1:] * edges[:-1].astype(float))
    per_episode = np.diff(curve) / np.diff(edges).astype(float)
    if per_episode[-1] < REGRET_FLOOR:
        return 0.0
    return 1.0 + loglog_slope(mid, per_episode)



def bootstrap_ci(samples: np.ndarray, statistic=np.mean, level: float = 0.95,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of ``statistic`` over the first axis of ``samples``."""
    samples = np.asarray(samples)
    if len(samples) < 2:
        value = float(statistic(samples, axis=0))
        return value, value
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(samples), (N_BOOTSTRAP, len(samples)))
    stats = np.array([statistic(samples[i], axis=0) for i in idx])
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2], axis=0)
    return float(lo), float(hi)


def loglog_slope(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of log y against log x over the points with y > 0 (NaN for fewer
    than two such points, or one x). The closed form of a line's fit, cov(log x, log y) /
    var(log x): the bootstraps call this hundreds of thousands of times, where ``np.polyfit``
    cost most of a report's time (both agree to rounding)."""
    keep = y > 0
    if keep.sum() < 2:
        return float("nan")
    lx, ly = np.log(x[keep]), np.log(y[keep])
    dx = lx - lx.mean()
    var = float(dx @ dx)
    return float(dx @ (ly - ly.mean())) / var if var > 0 else float("nan")


def loglog_slopes(x: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """``loglog_slope(x, y)`` for every row y of ``ys`` (R, P), at once where a row is all
    positive (the bootstraps' replicates), one by one where it is not."""
    ys = np.asarray(ys, dtype=float)
    out = np.empty(len(ys))
    positive = np.all(ys > 0, axis=1)
    lx = np.log(np.asarray(x, dtype=float))
    dx = lx - lx.mean()
    var = float(dx @ dx)
    if positive.any():
        ly = np.log(ys[positive])
        out[positive] = ((ly - ly.mean(axis=1, keepdims=True)) @ dx / var if var > 0
                         else np.nan)
    for i in np.flatnonzero(~positive):
        out[i] = loglog_slope(x, ys[i])
    return out


def exponent_in_T(group: Group) -> tuple[float, tuple[float, float], np.ndarray]:
    """Per-seed tail slope of log cumulative regret vs log T; (mean, CI, per-seed slopes)."""
    K = group.n_episodes
    k = np.arange(1, K + 1)
    tail = k >= max(2, int(TAIL_FRACTION * K))
    T = group.horizon * k[tail]
    slopes = np.array([loglog_slope(T, c[tail]) for c in group.cumulative])
    finite = slopes[np.isfinite(slopes)]
    if not len(finite):
        return float("nan"), (float("nan"), float("nan")), slopes
    return float(finite.mean()), bootstrap_ci(finite), slopes


def curve_episodes(K: int) -> np.ndarray:
    """The distinct log-spaced episodes (1-based) of the mean-curve fit: over [K/16, K]."""
    start = max(2, int(round(CURVE_START_FRACTION * K)))
    if K <= start:
        return np.arange(1, K + 1)
    return np.unique(np.round(np.geomspace(start, K, CURVE_POINTS)).astype(int))


def exponent_in_T_curve(group: Group) -> tuple[float, tuple[float, float]]:
    """Slope of log(seed-mean cumulative regret) vs log T over ``curve_episodes``; bootstrap CI
    over seeds (the expected regret is what Theorem C.10 bounds)."""
    k = curve_episodes(group.n_episodes)
    T = group.horizon * k
    curves = group.cumulative[:, k - 1]
    slope = loglog_slope(T, curves.mean(axis=0))
    if len(curves) < 2 or not np.isfinite(slope):
        return slope, (slope, slope)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(curves), (N_BOOTSTRAP, len(curves)))
    boot = loglog_slopes(T, curves[idx].mean(axis=1))
    boot = boot[np.isfinite(boot)]
    return slope, (float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975)))


def exponent_in_T_increments(group: Group) -> tuple[float, tuple[float, float]]:
    """1 + slope of log(seed-mean regret per episode) vs log k over the windows between
    ``curve_episodes``; bootstrap CI over seeds. Unbiased by an additive offset in R."""
    edges = curve_episodes(group.n_episodes)
    if len(edges) < 3:
        return float("nan"), (float("nan"), float("nan"))
    mid = np.sqrt(edges[1:] * edges[:-1].astype(float))
    width = np.diff(edges).astype(float)

    at_edges = group.cumulative[:, edges - 1]       # resample these columns, not all K

    def estimate(curves):
        """The exponent of each seed-mean curve (R, P): 0 where the regret stopped (only
        float rounding is left: R ~ T^0)."""
        per_episode = np.diff(curves, axis=1) / width
        stopped = per_episode[:, -1] < REGRET_FLOOR
        return np.where(stopped, 0.0, 1.0 + loglog_slopes(mid, np.where(
            stopped[:, None], 1.0, per_episode)))

    value = float(estimate(at_edges.mean(axis=0)[None])[0])
    if len(at_edges) < 2 or not np.isfinite(value):
        return value, (value, value)
    rng = np.random.default_rng(0)
    n = len(at_edges)
    idx = np.stack([rng.integers(0, n, n) for _ in range(N_BOOTSTRAP)])   # the same draws
    boot = estimate(at_edges[idx].mean(axis=1))
    boot = boot[np.isfinite(boot)]
    return value, (float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975)))


def exponent_across(groups: list[Group], variable: str) -> tuple[float, tuple[float, float], list]:
    """Slope of log final cumulative regret vs log ``variable`` ('d' or 'H') across groups.

    CI: bootstrap resampling the seeds of every group independently.
    """
    key = {"d": "feature_dim", "H": "horizon"}[variable]
    xs = np.array([g.mdp_params[key] for g in groups], dtype=float)
    finals = [g.cumulative[:, -1] for g in groups]
    slope = loglog_slope(xs, np.array([f.mean() for f in finals]))
    rng = np.random.default_rng(0)
    boot = []
    for _ in range(N_BOOTSTRAP):
        ys = np.array([f[rng.integers(0, len(f), len(f))].mean() for f in finals])
        boot.append(loglog_slope(xs, ys))
    boot = np.array(boot)
    boot = boot[np.isfinite(boot)]
    ci = (float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975))) if len(boot) else (np.nan, np.nan)
    return slope, ci, sorted(zip(xs.tolist(), [float(f.mean()) for f in finals]))


def fixed_params(family: str, params: dict, variable: str) -> dict:
    """The parameters that define a scaling bucket: all but ``variable`` and the seed, with a
    parameter whose default DEPENDS on others (pl-bump's transition_sensitivity on H, pl-curved's
    action_dim on d) replaced by "default" where it takes that default: a study over H or d
    that leaves them unset is one bucket, as it was written."""
    from synthetic_mdps import InvalidMDPError, family_params
    from synthetic_mdps.core import resolve_params

    given = {k: v for k, v in params.items() if k not in ("seed",)}
    try:
        spec = family_params(family)
    except InvalidMDPError:
        spec = {}
    out = {}
    for name, value in given.items():
        if name == variable:
            continue
        p = spec.get(name)
        if p is not None and callable(p.default):
            try:
                default = resolve_params(family, spec, {k: v for k, v in given.items()
                                                        if k != name})[name]
            except InvalidMDPError:
                default = None
            if default == value:
                value = "default"
        out[name] = value
    return out


def bound_ratio(group: Group) -> np.ndarray:
    """Mean cumulative regret / (d^{3/2} H^{3/2} sqrt(T)) at T = k H: (K,)."""
    k = np.arange(1, group.n_episodes + 1)
    scale = group.feature_dim ** 1.5 * group.horizon ** 1.5 * np.sqrt(group.horizon * k)
    return group.cumulative.mean(axis=0) / scale


def rate_verdict(exponent: float, ci: tuple[float, float], theorem: float,
                 lower: float | None = None) -> str:
    """Where the CI lies against the theorem's rate (and the minimax lower bound's, if given)."""
    lo, hi = ci
    if not np.isfinite(exponent):
        return "no regret to fit"
    if lo > theorem:
        return f"ABOVE the theorem's {theorem:g}: contradicts the rate at these sizes"
    if hi < theorem:
        if lower is not None and lower < theorem and hi < lower:
            return (f"below the theorem's {theorem:g} and the lower bound's {lower:g}: "
                    f"consistent with the bound (an easy instance for this rate)")
        if lower is not None and lower < theorem and lo >= lower:
            return (f"between the lower bound's {lower:g} and the theorem's {theorem:g}: "
                    f"the bound is loose here")
        return f"below the theorem's {theorem:g}: consistent with the bound"
    return f"consistent with the theorem's {theorem:g}"


def ci_halfwidth(ci: tuple[float, float]) -> float:
    return float((ci[1] - ci[0]) / 2)


def ratio_verdict(ratio: np.ndarray) -> str:
    """Is Regret / (d^{3/2}H^{3/2}sqrt(T)) bounded and non-increasing over the tail?"""
    K = len(ratio)
    tail = ratio[max(0, int(TAIL_FRACTION * K)) :]
    increasing = tail[-1] > tail[0] * 1.02
    return ("non-increasing over the last 3/4 of T (bounded)" if not increasing else
            "INCREASING over the last 3/4 of T: not yet in the sqrt(T) regime")

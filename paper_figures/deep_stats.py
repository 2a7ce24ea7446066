"""The statistics every deep-RL figure, table and README number is computed with (numpy only).

A curve is a ``(runs, T)`` array of evaluation returns (one row per seed, one column per
evaluation step). What is reported of it:

* the interquartile mean (``iqm``): the 25% trimmed mean over runs, ``floor(runs / 4)`` runs cut
  at each end (``scipy.stats.trim_mean(x, 0.25)``, rliable's ``aggregate_iqm``). Below 4 runs
  it cuts none and *is the plain mean* (3 runs a <= b <= c: (a + b + c) / 3, where the
  interpolated interquartile mean would be (a + 4b + c) / 6), so tables print it as "mean"
  there (``format_final``), never as an IQM;
* its interval (``interval``): with ``MIN_SEEDS_FOR_CI`` = 5 runs or more, the 95% percentile
  bootstrap CI over runs (the same resample of runs for every column, so a curve's CI keeps its
  step-to-step correlation; one task, so rliable's stratified bootstrap is this plain one) from
  ``N_BOOT`` = 10,000 resamples. The endpoints are not stable to the printed decimal: across
  bootstrap seeds 0-19 they move by up to 0.13 on SparseReacher's 0-50 scale and by up to 5
  on InvertedDoublePendulum's 0-9,400 (the committed CSVs), so read an endpoint to about
  ±0.2 at SparseReacher's scale and ±0.1% of the return scale in general; the IQM itself
  has no resampling error. With fewer runs, the per-seed range [min, max], named so: a
  bootstrap of 3 runs returns little more than their range and would be mislabelled as a
  95% CI;
* bands of mean ± the sample standard deviation (``ddof = 1``);
* the fraction of runs that solve a task (final return at or above its threshold).

Every number is a function of the data and the bootstrap seed alone (``numpy.random.Generator``
of ``seed``; the global generator is left alone).
"""
from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import numpy as np

__all__ = ["N_BOOT", "MIN_SEEDS_FOR_CI", "iqm", "bootstrap_ci", "interval", "sample_std",
           "Final", "final", "format_final"]

N_BOOT = 10_000
MIN_SEEDS_FOR_CI = 5


def iqm(scores: np.ndarray) -> np.ndarray:
    """Interquartile mean over the runs axis of a ``(runs, T)`` array -> ``(T,)``."""
    from scipy import stats

    return np.asarray(stats.trim_mean(np.asarray(scores, dtype=np.float64), 0.25, axis=0))


def bootstrap_ci(scores: np.ndarray, stat: Callable = iqm, n_boot: int = N_BOOT,
                 level: float = 0.95, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Percentile bootstrap CI of ``stat`` over the runs of a ``(runs, T)`` array.

    ``stat`` maps ``(runs, T) -> (T,)``; it is applied to each of ``n_boot`` resamples of the
    runs (with replacement, one resample for all columns). Returns (lower, upper), each
    ``(T,)``.
    """
    x = np.asarray(scores, dtype=np.float64)
    idx = np.random.default_rng(seed).integers(0, x.shape[0], size=(n_boot, x.shape[0]))
    if stat is iqm:       # vectorised over the resamples: 10,000 of them in one call
        boots = _iqm_batched(x[idx])
    else:
        boots = np.stack([np.asarray(stat(x[i])) for i in idx])
    alpha = (1.0 - level) / 2.0
    return (np.percentile(boots, 100 * alpha, axis=0),
            np.percentile(boots, 100 * (1 - alpha), axis=0))


def _iqm_batched(resamples: np.ndarray) -> np.ndarray:
    """``iqm`` of each resample of a ``(n_boot, runs, T)`` array -> ``(n_boot, T)``."""
    from scipy import stats

    return stats.trim_mean(resamples, 0.25, axis=1)


def interval(scores: np.ndarray, seed: int = 0) -> tuple[str, np.ndarray, np.ndarray]:
    """The interval shown around a curve's IQM: ``("95% CI", lo, hi)`` from the bootstrap with
    at least ``MIN_SEEDS_FOR_CI`` runs, else ``("per-seed range", min, max)``."""
    x = np.asarray(scores, dtype=np.float64)
    if x.shape[0] >= MIN_SEEDS_FOR_CI:
        lo, hi = bootstrap_ci(x, seed=seed)
        return "95% CI", lo, hi
    return "per-seed range", x.min(0), x.max(0)


def sample_std(scores: np.ndarray) -> np.ndarray:
    """The sample standard deviation over runs (``ddof = 1``; 0 for a single run)."""
    x = np.asarray(scores, dtype=np.float64)
    return x.std(0, ddof=1) if x.shape[0] > 1 else np.zeros(x.shape[1])


class Final(NamedTuple):
    """A curve's last common evaluation, as every table and README line reports it.

    Attributes:
      runs: number of runs (seeds).
      step: the evaluation step.
      iqm: interquartile mean of the final returns.
      kind, lo, hi: ``interval``'s name and endpoints.
      mean: mean of the final returns.
      per_seed: the final return of every run, in the order of the rows.
      solved: fraction of runs at or above the threshold (None without one).
    """

    runs: int
    step: int
    iqm: float
    kind: str
    lo: float
    hi: float
    mean: float
    per_seed: tuple
    solved: Optional[float]


def final(steps: np.ndarray, returns: np.ndarray, solved_at: Optional[float] = None) -> Final:
    """``Final`` of a curve ``(steps (T,), returns (runs, T))``."""
    last = np.asarray(returns, dtype=np.float64)[:, -1:]
    kind, lo, hi = interval(last)
    solved = None if solved_at is None else float(np.mean(last[:, 0] >= solved_at))
    return Final(last.shape[0], int(steps[-1]), float(iqm(last)[0]), kind, float(lo[0]),
                 float(hi[0]), float(last.mean()), tuple(float(r) for r in last[:, 0]), solved)


MIN_SEEDS_FOR_IQM = 4   # below it the 25% trimmed mean cuts no run: it is the mean


def format_final(f: Final) -> str:
    """``IQM [lo, hi]`` with the interval's name, one decimal: what tables print; below
    ``MIN_SEEDS_FOR_IQM`` runs the statistic is named for what it is, the mean."""
    stat = "" if f.runs >= MIN_SEEDS_FOR_IQM else f" = mean of {f.runs} (IQM needs 4)"
    return f"{f.iqm:.1f}{stat} [{f.lo:.1f}, {f.hi:.1f}] ({f.kind})"

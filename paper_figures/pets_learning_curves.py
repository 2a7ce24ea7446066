"""Learning curves PETS-SAC vs SAC (paper Figure 2) from the results store; reads only.

For every environment in ``pets_runs``: the deterministic evaluation return (policy mean,
``eval_episodes`` episodes, table ``pets_evals``) against environment steps, one curve per
agent (PETS-SAC split by action search, n and burn-in). Panels: every seed; mean ± std over
seeds (the paper's protocol); interquartile mean with a 95% percentile-bootstrap CI over seeds
(rliable's IQM and stratified bootstrap, as rliable recommends for few runs). Steps are those every seed of a curve has.

    .venv/bin/python -m paper_figures.pets_learning_curves [--store PATH] [--out DIR] \
        [--name PREFIX] [--csv FILE]

Writes OUT/PREFIX_ENV.png and .pdf (PREFIX defaults to pets_learning_curves) and, with
``--csv``, every evaluation as a CSV row that re-plots without the store.
"""
from __future__ import annotations

import argparse
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np

from pets import results

from .common import save

__all__ = ["iqm", "bootstrap_ci", "label_of", "load_runs", "write_csv", "group_curves",
           "load_curves", "plot", "summary", "main"]


def iqm(scores: np.ndarray) -> np.ndarray:
    """Interquartile mean over the runs axis of a ``(runs, T)`` array -> ``(T,)``.

    rliable's ``metrics.aggregate_iqm`` (the 25% trimmed mean: ``floor(runs / 4)`` runs cut
    at each end, ``scipy.stats.trim_mean``) applied to each column.
    """
    from rliable import metrics

    x = np.asarray(scores, dtype=np.float64)
    return np.array([metrics.aggregate_iqm(x[:, j]) for j in range(x.shape[1])])


def bootstrap_ci(scores: np.ndarray, stat=iqm, n_boot: int = 2000, level: float = 0.95,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Percentile CI of ``stat`` by rliable's stratified bootstrap over the runs of a
    ``(runs, T)`` array (``rly.get_interval_estimates``, one task).

    Runs are resampled with replacement, the same resample for every column, so the CI of
    a curve keeps its step-to-step correlation. ``stat`` maps ``(runs, T) -> (T,)``.
    Returns (lower, upper), each ``(T,)``.
    """
    from rliable import library as rly

    x = np.asarray(scores, dtype=np.float64)[:, None, :]  # (runs, tasks = 1, T)
    # rliable 1.2's StratifiedBootstrap draws its resamples with the global np.random.choice,
    # not with the random_state it is given: without seeding that, two calls differ. The
    # global state is seeded here and put back, so the CI is a function of ``seed`` alone.
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():   # rliable passes arch the RandomState it deprecates
            warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
            _, cis = rly.get_interval_estimates(
                {"curve": x}, lambda s: np.asarray(stat(s[:, 0, :])), reps=n_boot,
                confidence_interval_size=level, random_state=np.random.RandomState(seed))
    finally:
        np.random.set_state(saved)
    return cis["curve"][0], cis["curve"][1]


def label_of(agent: str, config: dict) -> str:
    """The curve a run belongs to: SAC, MBPO, POMP, or PETS-SAC / PETS-MBPO / GB- or
    GF-PETS-POMP with its search, n and burn-in."""
    if agent in ("sac", "mbpo", "pomp"):
        return agent.upper()
    lang, ts = config["langevin"], config["thompson"]
    base = {"pets-mbpo": "PETS-MBPO", "pets-pomp": "GB-PETS-POMP" if ts["action_search"] == "adam"
            else "GF-PETS-POMP"}.get(agent, "PETS-SAC")  # the paper's names of the searches
    label = f"{base} ({ts['action_search']}, n={lang['n_chains']}"
    k = lang.get("chains_per_step")
    if k is not None and k != lang["n_chains"]:
        label += f", {k} per step"
    if lang.get("burn_in", 1) > 1:
        label += f", burn-in {lang['burn_in']}"
    return label + ")"


def load_runs(store: str | Path) -> list[tuple]:
    """``[(env, label, run_id, seed, step, mean_return)]``: every stored evaluation."""
    out = []
    for run_id, agent, env, seed, cfg, evals in results.all_evals(store):  # reads only
        label = label_of(agent, cfg)
        for step, ret in evals:
            out.append((env, label, run_id, seed, step, ret))
    return out


def write_csv(rows: list[tuple], path: str | Path) -> Path:
    """The evaluation curves as CSV (env, label, run_id, seed, step, mean_return)."""
    import csv

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["env", "label", "run_id", "seed", "step", "mean_return"])
        w.writerows(rows)
    return path


def group_curves(rows) -> dict:
    """``{figure: {label: (steps (T,), returns (runs, T))}}`` from evaluation rows
    ``(figure, label, run_id, step, mean_return)``; a curve's steps are those every one of
    its runs has (so a run still training shortens its curve, never leaves a gap)."""
    grouped: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(dict)))
    for figure, label, run_id, step, ret in rows:
        grouped[figure][label][run_id][step] = ret
    out: dict = {}
    for figure, labels in grouped.items():
        out[figure] = {}
        for label, by_run in labels.items():
            curves = list(by_run.values())
            steps = sorted(set.intersection(*(set(c) for c in curves)))
            if steps:
                out[figure][label] = (np.array(steps),
                                      np.array([[c[s] for s in steps] for c in curves]))
    return out


def load_curves(store: str | Path) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """``{env: {label: (steps (T,), returns (runs, T))}}`` from the store's evaluations."""
    return group_curves((env, label, run_id, step, ret)
                        for env, label, run_id, _, step, ret in load_runs(store))


def plot(env: str, curves: dict, out_dir: Path, name: str = "pets_learning_curves",
         note: str = "") -> list[Path]:
    """Three panels of ``curves`` ``{label: (steps (T,), returns (runs, T))}`` on ``env``:
    every seed, mean ± std, IQM with its 95% stratified-bootstrap CI; written as
    OUT_DIR/NAME_ENV.png and .pdf (paths returned, PNG first). ``note`` is the figure's
    heading above the panels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (seeds, left, right) = plt.subplots(1, 3, figsize=(14, 3.9), sharey=True)
    for label, (steps, returns) in sorted(curves.items()):
        n = returns.shape[0]
        mean, std = returns.mean(0), returns.std(0)
        line, = left.plot(steps, mean, label=f"{label} ({n} seeds)")
        color = line.get_color()
        for r in returns:
            seeds.plot(steps, r, color=color, alpha=0.5, lw=0.9)
        left.fill_between(steps, mean - std, mean + std, alpha=0.2, color=color)
        lo, hi = bootstrap_ci(returns)
        right.plot(steps, iqm(returns), color=color, label=label)
        right.fill_between(steps, lo, hi, alpha=0.2, color=color)
    seeds.set_title(f"{env}: every seed")
    if note:                  # above the panels, apart from the title (long notes fit there)
        fig.suptitle(note, fontsize=10)
    left.set_title("mean ± std over seeds")
    right.set_title("IQM, 95% stratified-bootstrap CI")
    for ax in (seeds, left, right):
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    seeds.set_ylabel("evaluation return (policy mean)")
    left.legend(fontsize=7)
    fig.tight_layout()
    paths = save(fig, out_dir, f"{name}_{env}", dpi=150)
    plt.close(fig)
    return paths


def summary(curves: dict) -> list[str]:
    """Markdown rows: per curve, the last common step's IQM [95% CI], mean and every seed's
    return, and the mean over the curve's evaluations (area under the curve / steps)."""
    rows = ["| curve | seeds | step | IQM [95% CI] | mean | per seed | mean over evaluations |",
            "|---|---|---|---|---|---|---|"]
    for label, (steps, returns) in sorted(curves.items()):
        lo, hi = bootstrap_ci(returns[:, -1:])
        auc = returns.mean(1)
        rows.append(f"| {label} | {returns.shape[0]} | {steps[-1]} | {iqm(returns[:, -1:])[0]:.1f} "
                    f"[{lo[0]:.1f}, {hi[0]:.1f}] | {returns[:, -1].mean():.1f} | "
                    f"{' / '.join(f'{r:.0f}' for r in returns[:, -1])} | {auc.mean():.1f} |")
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--store", default="results/lmclsvi.sqlite")
    p.add_argument("--out", default="results/figures")
    p.add_argument("--name", default="pets_learning_curves", help="file name prefix")
    p.add_argument("--csv", default=None, help="also write every evaluation to this CSV")
    p.add_argument("--note", default="", help="a heading above the panels")
    p.add_argument("--labels", default=None,
                   help="only these curves, ';'-separated (e.g. 'SAC;PETS-SAC (adam, n=10)')")
    args = p.parse_args(argv)
    keep = None if args.labels is None else set(args.labels.split(";"))
    if args.csv:
        rows = [r for r in load_runs(args.store) if keep is None or r[1] in keep]
        print(write_csv(rows, args.csv))
    for env, curves in load_curves(args.store).items():
        curves = {k: c for k, c in curves.items() if keep is None or k in keep}
        for path in plot(env, curves, Path(args.out), args.name, args.note):
            print(path)
        print(env)
        print("\n".join(summary(curves)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

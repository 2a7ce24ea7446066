"""Action diversity (paper Figure 4) from the store's ``pets_diversity`` table; reads only.

For each run recorded by ``python -m pets.diversity``: the standard deviation of the
Hopper torso height across the rollouts (all from one start state) at each step, over the
rollouts not yet terminated. Runs are grouped into curves by agent (``label_of``: POMP,
GB-PETS-POMP (adam, n=10), ...); each curve is the mean over its seeds of the per-step std,
with a 95% bootstrap CI over seeds from 5 seeds on and the per-seed range below
(``deep_stats``), and every seed as a thin line. PETS curves
(PETS-SAC, PETS-MBPO, PETS-POMP) in red shades, their base agents (SAC, MBPO, POMP) in blue,
as in the paper (whose Figure 4 compares PETS-POMP against POMP).

    .venv/bin/python -m paper_figures.pets_action_diversity [--store PATH] [--out DIR] \
        [--name NAME] [--note TEXT] [--csv FILE]

Writes OUT/NAME.png and .pdf (NAME defaults to pets_action_diversity); ``--note`` is added
to the title (the env, budget, network and seeds the runs trained with); ``--csv`` also writes
every recorded height (label, run, seed, rollout, step) as CSV, and ``--from-csv FILE`` draws
the figure from such a CSV instead of the store. Prints one summary row per curve.
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import NamedTuple

import numpy as np

from pets import results

from .common import save
from .deep_stats import MIN_SEEDS_FOR_CI, bootstrap_ci
from .pets_learning_curves import label_of

__all__ = ["DiversityRun", "load", "load_csv", "height_std", "curves", "write_csv",
           "mean_interval", "summary", "plot", "main"]


class DiversityRun(NamedTuple):
    """One run's recorded rollouts."""
    label: str            # the curve it belongs to (``label_of``: agent and action search)
    agent: str            # pets_runs.agent
    seed: int             # the training seed
    heights: np.ndarray   # (rollouts, steps), NaN after a termination


def load(store: str | Path) -> dict[str, DiversityRun]:
    """``{run_id: DiversityRun}`` for every run with ``pets_diversity`` rows."""
    out = {}
    for run_id, (rows, run) in results.diversity_runs(store).items():  # reads only
        r = np.array([[x[0], x[1]] for x in rows], dtype=int)
        h = np.full((r[:, 0].max() + 1, r[:, 1].max() + 1), np.nan)
        for (i, t), (_, _, val) in zip(r, rows):
            h[i, t] = np.nan if val is None else val
        if run is None:  # rows of a run the store no longer lists: its own curve
            out[run_id] = DiversityRun(run_id, "?", -1, h)
        else:
            out[run_id] = DiversityRun(label_of(run[0], run[2]), run[0], run[1], h)
    return out


def load_csv(path: str | Path) -> dict[str, DiversityRun]:
    """``{run_id: DiversityRun}`` from a ``write_csv`` file (the store's rows, re-read)."""
    import csv

    cells: dict = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            run = cells.setdefault(r["run_id"], (r["label"], r["agent"], int(r["seed"]), {}))
            run[3][int(r["rollout"]), int(r["step"])] = float(r["height"]) if r["height"] \
                else np.nan
    out = {}
    for run_id, (label, agent, seed, values) in cells.items():
        idx = np.array(list(values), dtype=int)
        h = np.full(tuple(idx.max(0) + 1), np.nan)
        h[idx[:, 0], idx[:, 1]] = list(values.values())
        out[run_id] = DiversityRun(label, agent, seed, h)
    return out


def height_std(heights: np.ndarray) -> np.ndarray:
    """Per-step std over the rollouts still alive: ``(rollouts, steps) -> (steps,)``
    (NaN where fewer than two are alive)."""
    alive = np.isfinite(heights)
    mean = np.nansum(heights, 0) / np.maximum(alive.sum(0), 1)
    var = np.nansum((heights - mean) ** 2, 0) / np.maximum(alive.sum(0), 1)
    return np.where(alive.sum(0) >= 2, np.sqrt(var), np.nan)


def curves(data: dict[str, DiversityRun]) -> dict[str, tuple[np.ndarray, np.ndarray, list[int]]]:
    """``{label: (steps (T,), per-seed std (seeds, T), seeds)}``.

    Steps are 1-based (the height after step t) and those where every seed of the curve has
    a std (at least two rollouts alive), so the mean over seeds is over the same seeds at
    every step. Seeds in increasing order.
    """
    by_label: dict = {}
    for run in sorted(data.values(), key=lambda r: (r.label, r.seed)):
        by_label.setdefault(run.label, []).append(run)
    out = {}
    for label, runs in by_label.items():
        t = min(r.heights.shape[1] for r in runs)
        stds = np.array([height_std(r.heights)[:t] for r in runs])
        keep = np.all(np.isfinite(stds), 0)
        out[label] = (np.arange(1, t + 1)[keep], stds[:, keep], [r.seed for r in runs])
    return out


def write_csv(data: dict[str, DiversityRun], path: str | Path) -> Path:
    """Every recorded height as CSV (label, run_id, agent, seed, rollout, step, height);
    an empty height is a rollout that had terminated."""
    import csv

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["label", "run_id", "agent", "seed", "rollout", "step", "height"])
        for run_id, run in sorted(data.items(), key=lambda kv: (kv[1].label, kv[1].seed)):
            for i, row in enumerate(run.heights):
                for t, val in enumerate(row):
                    w.writerow([run.label, run_id, run.agent, run.seed, i, t,
                                "" if np.isnan(val) else repr(float(val))])
    return path


def mean_over_seeds(stds: np.ndarray) -> np.ndarray:
    """The statistic of the figure's CIs: ``(seeds, T) -> (T,)``, the mean over seeds."""
    return stds.mean(0)


def mean_interval(stds: np.ndarray) -> tuple[str, np.ndarray, np.ndarray]:
    """The interval around the mean over seeds of ``(seeds, T)``: ``("95% CI", lo, hi)`` from
    ``MIN_SEEDS_FOR_CI`` seeds on (bootstrap of the mean), else ``("per-seed range", min,
    max)``."""
    if stds.shape[0] >= MIN_SEEDS_FOR_CI:
        lo, hi = bootstrap_ci(stds, stat=mean_over_seeds)
        return "95% CI", lo, hi
    return "per-seed range", stds.min(0), stds.max(0)


def summary(cs: dict) -> list[str]:
    """Markdown rows per curve: the per-step std averaged over the steps, as the mean over
    seeds [interval over seeds: 95% CI from 5 seeds on, else the per-seed range] and per
    seed, and the same at the last step."""
    rows = ["| curve | seeds | mean over steps: mean [interval] | per seed | last step | "
            "at last step: mean [interval] | per seed |", "|---|---|---|---|---|---|---|"]
    for label, (steps, stds, seeds) in sorted(cs.items()):
        avg = stds.mean(1, keepdims=True)                     # (seeds, 1)
        kind, lo, hi = mean_interval(avg)
        _, llo, lhi = mean_interval(stds[:, -1:])
        rows.append(
            f"| {label} | {len(seeds)} | {avg.mean():.4f} [{lo[0]:.4f}, {hi[0]:.4f}] "
            f"({kind}) | {' / '.join(f'{x:.4f}' for x in avg[:, 0])} | {steps[-1]} | "
            f"{stds[:, -1].mean():.4f} [{llo[0]:.4f}, {lhi[0]:.4f}] ({kind}) | "
            f"{' / '.join(f'{x:.4f}' for x in stds[:, -1])} |")
    return rows


def _colour(label: str, i: int) -> str:
    """Red shades for PETS curves, blue for their base agents (the paper's colours)."""
    reds, blues = ("tab:red", "darkorange", "firebrick"), ("tab:blue", "teal", "navy")
    return (reds if label.split(" ")[0].endswith(("PETS-SAC", "PETS-MBPO", "PETS-POMP"))
            else blues)[i % 3]


def plot(data: dict[str, DiversityRun], out_dir: Path, name: str = "pets_action_diversity",
         note: str = "") -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    cs = curves(data)
    n_red = n_blue = 0
    kinds = set()
    for label, (steps, stds, seeds) in sorted(cs.items()):
        red = _colour(label, 0) == "tab:red"
        colour = _colour(label, n_red if red else n_blue)
        n_red, n_blue = n_red + red, n_blue + (not red)
        mean = stds.mean(0)
        for s in stds:
            ax.plot(steps, s, color=colour, alpha=0.35, lw=0.8)
        ax.plot(steps, mean, color=colour, lw=2,
                label=f"{label}: mean of {len(seeds)} seed{'s' * (len(seeds) > 1)}")
        if len(seeds) > 1:
            kind, lo, hi = mean_interval(stds)
            kinds.add(kind)
            ax.fill_between(steps, lo, hi, color=colour, alpha=0.2, lw=0)
    n_rollouts = next(iter(data.values())).heights.shape[0]
    ax.set_xlabel("step")
    ax.set_ylabel("std of torso height (m)")
    ax.set_title(f"Action diversity: {n_rollouts} rollouts from one Hopper state per run\n"
                 "thin lines: each seed; band: " + (" / ".join(sorted(kinds)) or "none")
                 + " over seeds"
                 + (f"\n{note}" if note else ""), fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths = save(fig, out_dir, name, dpi=150)
    plt.close(fig)
    return paths


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--store", default="results/lmclsvi.sqlite")
    p.add_argument("--out", default="results/figures")
    p.add_argument("--name", default="pets_action_diversity", help="file name (no suffix)")
    p.add_argument("--note", default="", help="added to the title")
    p.add_argument("--csv", default=None, help="also write every recorded height to this CSV")
    p.add_argument("--from-csv", default=None, help="draw from this CSV instead of the store")
    args = p.parse_args(argv)
    data = load_csv(args.from_csv) if args.from_csv else load(args.store)
    if not data:
        print("no pets_diversity rows in the store: run `python -m pets.diversity` first")
        return 1
    if args.csv:
        print(write_csv(data, args.csv))
    for path in plot(data, Path(args.out), args.name, args.note):
        print(path)
    print("\n".join(summary(curves(data))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

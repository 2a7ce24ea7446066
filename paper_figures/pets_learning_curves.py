"""Learning curves PETS-SAC vs SAC (paper Figure 2) from the results store; reads only.

For every environment in ``pets_runs``: the deterministic evaluation return (policy mean,
``eval_episodes`` episodes, table ``pets_evals``) against environment steps, one curve per
agent (PETS-SAC split by action search, n and burn-in). Panels: every seed; mean ± sample
std over seeds (the paper's protocol); interquartile mean with its 95% bootstrap CI over seeds
from 5 seeds on, else with the per-seed range, named so (``paper_figures.deep_stats``). Steps
are those every seed of a curve has.

    .venv/bin/python -m paper_figures.pets_learning_curves [--store PATH] [--out DIR] \
        [--name PREFIX] [--csv FILE]

Writes OUT/PREFIX_ENV.png and .pdf (PREFIX defaults to pets_learning_curves) and, with
``--csv``, every evaluation as a CSV row that re-plots without the store.
"""
from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from pets import results
from pets.agents import agent_row

from .common import save
from .deep_stats import bootstrap_ci, final, format_final, interval, iqm, sample_std

__all__ = ["iqm", "bootstrap_ci", "label_of", "load_runs", "write_csv", "group_curves",
           "load_curves", "plot", "describe", "summary", "main"]


def label_of(agent: str, config: dict) -> str:
    """The curve a run belongs to: its row's ``label`` (``pets.agents.DEEP_AGENTS``: SAC,
    MBPO, POMP, ...), for an agent with chains by its paper name for the action search
    (GB- / GF-PETS-POMP) and with its search, n and burn-in. An agent that is not a row of the
    table is refused in one line (a ConfigError)."""
    row = agent_row(agent)
    if not row.chains:
        return row.label
    lang, ts = config["langevin"], config["thompson"]
    base = (row.search_labels or {}).get(ts["action_search"], row.label)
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


CSV_COLUMNS = ("env", "label", "run_id", "seed", "step", "mean_return")


def write_csv(rows: list[tuple], path: str | Path, columns: tuple = CSV_COLUMNS) -> Path:
    """The evaluation curves as CSV, one row per (run, evaluation) with ``columns`` (by
    default env, label, run_id, seed, step, mean_return)."""
    import csv

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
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
         note: str = "", exact: bool = False) -> list[Path]:
    """Three panels of ``curves`` ``{label: (steps (T,), returns (runs, T))}`` on ``env``:
    every seed, mean ± sample std, IQM with its interval (``deep_stats.interval``: a 95% CI
    from 5 seeds on, else the per-seed range); written as OUT_DIR/NAME_ENV.png and .pdf
    (paths returned, PNG first), or OUT_DIR/NAME.png and .pdf with ``exact``. ``note`` is the
    figure's heading above the panels (the budget, network and seeds of the runs,
    ``describe``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (seeds, left, right) = plt.subplots(1, 3, figsize=(14, 3.9), sharey=True)
    kinds = set()
    for label, (steps, returns) in sorted(curves.items()):
        n = returns.shape[0]
        mean, std = returns.mean(0), sample_std(returns)
        line, = left.plot(steps, mean, label=f"{label} ({n} seeds)")
        color = line.get_color()
        for r in returns:
            seeds.plot(steps, r, color=color, alpha=0.5, lw=0.9)
        left.fill_between(steps, mean - std, mean + std, alpha=0.2, color=color)
        kind, lo, hi = interval(returns)
        kinds.add(kind)
        right.plot(steps, iqm(returns), color=color, label=f"{label}: {kind}")
        right.fill_between(steps, lo, hi, alpha=0.2, color=color)
    seeds.set_title(f"{env}: every seed")
    if note:                  # above the panels, apart from the title (long notes fit there)
        fig.suptitle(note, fontsize=10)
    left.set_title("mean ± sample std (ddof 1) over seeds")
    right.set_title("IQM, band: " + " / ".join(sorted(kinds)) if kinds else "IQM")
    for ax in (seeds, left, right):
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    seeds.set_ylabel("evaluation return (policy mean)")
    left.legend(fontsize=7)
    if len(kinds) > 1:        # some curves with a CI, some with a range: say which is which
        right.legend(fontsize=6)
    fig.tight_layout()
    paths = save(fig, out_dir, name if exact else f"{name}_{env}", dpi=150)
    plt.close(fig)
    return paths


def describe(env: str, configs: list[dict]) -> str:
    """The budget part of a figure's heading: ``ENV, STEPS steps, HIDDEN networks`` of its
    runs' configs (``config_json`` dicts); a value that differs between runs is listed."""
    def values(get):
        return "/".join(sorted({get(c) for c in configs}))

    # A config without the field (a hand-made store) shows "?", never a wrong number.
    hidden = values(lambda c: "x".join(map(str, c.get("sac", {}).get("hidden", "?"))))
    steps = values(lambda c: f"{c['steps']:,}" if "steps" in c else "?")
    return f"{env}, {steps} steps, {hidden} networks"


def summary(curves: dict, solved_at: float | None = None) -> list[str]:
    """Markdown rows: per curve, the last common step's IQM with its interval (95% CI from 5
    seeds on, else the per-seed range, ``deep_stats.final``), the mean, every seed's return,
    the fraction of seeds at or above ``solved_at`` (when given) and the mean over the
    curve's evaluations (area under the curve / steps)."""
    solved = "| solved " if solved_at is not None else ""
    rows = [f"| curve | seeds | step | IQM [interval] | mean | per seed {solved}"
            f"| mean over evaluations |",
            "|---|---|---|---|---|---|" + ("---|" if solved else "") + "---|"]
    for label, (steps, returns) in sorted(curves.items()):
        f = final(steps, returns, solved_at)
        share = f"| {f.solved:.0%} " if solved else ""
        rows.append(f"| {label} | {f.runs} | {f.step} | {format_final(f)} | {f.mean:.1f} | "
                    f"{' / '.join(f'{r:.0f}' for r in f.per_seed)} {share}| "
                    f"{returns.mean(1).mean():.1f} |")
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

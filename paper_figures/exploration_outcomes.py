"""The exploration study's outcome measures, from the stored training episodes; reads only.

Per (study = engine power level, arm), from every seed's training episode returns
(``pets.sweep_results.training_episodes``; a flag hit is a positive return, ``pets.outcomes``):

* the training episode of the first flag hit, drawn as a survival curve (the fraction of
  seeds without a hit after e episodes, with 95% Wilson bands) over the episodes every seed
  completed (a run of S steps completes at least floor(S / 999) episodes);
* the fraction of seeds with any hit, with its 95% Wilson interval;
* each PETS-SAC arm against ε-uniform and held ε-uniform: the difference of the any-hit
  fractions with its 95% percentile bootstrap interval (seeds resampled per arm, 10,000
  resamples, ``pets.outcomes.difference_ci``).

Writes SWEEP_first_hit.png/.pdf into OUT, and into CSV_DIR SWEEP_episodes.csv (every training
episode: study, label, run_id, seed, step, episode, episode_return, hit — the committed file
from which every first-hit claim can be checked) and SWEEP_outcomes.csv (the table).

    python -m paper_figures.exploration_outcomes --store results/lmclsvi.sqlite \\
        --sweep exploration-power --out docs/figures --csv-dir docs/results
"""
from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple, Optional

from pets.outcomes import difference_ci, first_hit, survival, wilson
from pets.sweep_results import training_episodes

__all__ = ["Arm", "arms", "outcome_rows", "comparisons", "draw", "main", "MAX_EPISODE"]

MAX_EPISODE = 999   # MountainCarContinuous's time limit


class Arm(NamedTuple):
    """One (study, label): per seed, its training episode returns in order."""

    study: str
    label: str
    seeds: tuple
    returns: tuple          # per seed, a tuple of returns
    steps: int              # the sweep's budget of its runs

    @property
    def first_hits(self) -> list[Optional[int]]:
        return [first_hit(r) for r in self.returns]

    @property
    def any_hit(self) -> list[int]:
        return [int(f is not None) for f in self.first_hits]

    @property
    def episodes(self) -> int:
        """Episodes every seed completed: floor(steps / 999)."""
        return self.steps // MAX_EPISODE


def arms(rows) -> dict[tuple[str, str], Arm]:
    """``EpisodeRow``s grouped into arms."""
    by = defaultdict(lambda: defaultdict(list))
    steps = {}
    for r in rows:
        by[(r.study, r.label)][r.seed].append(r.episode_return)
        steps[(r.study, r.label)] = r.steps
    return {k: Arm(*k, tuple(sorted(v)), tuple(tuple(v[s]) for s in sorted(v)), steps[k])
            for k, v in by.items()}


def outcome_rows(groups: dict) -> list[dict]:
    """The table: per arm, seeds, any-hit count and fraction with its Wilson interval, and the
    median first-hit episode over the seeds that hit."""
    out = []
    for (study, label), arm in sorted(groups.items()):
        k, n = sum(arm.any_hit), len(arm.seeds)
        lo, hi = wilson(k, n)
        hit = sorted(f for f in arm.first_hits if f is not None)
        out.append(dict(study=study, label=label, seeds=n, episodes=arm.episodes, hit_seeds=k,
                        hit_fraction=k / n, wilson_lo=lo, wilson_hi=hi,
                        median_first_hit=hit[len(hit) // 2] if hit else None))
    return out


def comparisons(groups: dict, pets=("PETS-SAC",), controls=("eps-uniform", "held eps")):
    """Per study, every arm whose label starts with one of ``pets`` against every arm whose
    label starts with one of ``controls``: (study, pets label, control label, difference of
    any-hit fractions, lo, hi)."""
    out = []
    for (study, label), arm in sorted(groups.items()):
        if not label.startswith(pets):
            continue
        for (s2, other), ctrl in sorted(groups.items()):
            if s2 == study and other.startswith(controls):
                d, lo, hi = difference_ci(arm.any_hit, ctrl.any_hit)
                out.append(dict(study=study, arm=label, control=other, difference=d,
                                lo=lo, hi=hi))
    return out


def _write(path: Path, rows: list[dict]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        if rows:
            w = csv.DictWriter(f, list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return path


def draw(store, sweep: str, out, csv_dir=None) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .common import save

    rows = training_episodes(store, sweep)
    groups = arms(rows)
    csv_dir = Path(csv_dir or out)
    episodes, count = [], defaultdict(int)
    for r in rows:
        count[(r.study, r.label, r.seed)] += 1
        episodes.append(dict(study=r.study, label=r.label, run_id=r.run_id, seed=r.seed,
                             step=r.step, episode=count[(r.study, r.label, r.seed)],
                             episode_return=r.episode_return, hit=int(r.episode_return > 0)))
    paths = [_write(csv_dir / f"{sweep}_episodes.csv", episodes),
             _write(csv_dir / f"{sweep}_outcomes.csv", outcome_rows(groups)),
             _write(csv_dir / f"{sweep}_comparisons.csv", comparisons(groups))]
    studies = sorted({s for s, _ in groups})
    fig, axes = plt.subplots(1, len(studies), figsize=(4.2 * len(studies), 3.6), squeeze=False)
    for ax, study in zip(axes[0], studies):
        for (s, label), arm in sorted(groups.items()):
            if s != study:
                continue
            e, surv, lo, hi = survival(arm.first_hits, arm.episodes,
                                       [len(r) for r in arm.returns])
            line, = ax.step(e, surv, where="post", label=f"{label} ({sum(arm.any_hit)}/"
                                                         f"{len(arm.seeds)})")
            ax.fill_between(e, lo, hi, step="post", alpha=0.15, color=line.get_color())
        ax.set_title(study, fontsize=9)
        ax.set_xlabel("training episode")
        ax.set_ylim(-0.02, 1.02)
    axes[0][0].set_ylabel("seeds without a flag hit")
    axes[0][-1].legend(fontsize=6, loc="lower left")
    steps = sorted({a.steps for a in groups.values()})
    seeds = sorted({len(a.seeds) for a in groups.values()})
    fig.suptitle(f"First flag hit, train-sweep {sweep}: {steps[-1]:,} steps, "
                 f"{'/'.join(map(str, seeds))} seeds per arm; bands: 95% Wilson", fontsize=9)
    fig.tight_layout()
    return paths + save(fig, out, f"{sweep}_first_hit")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_figures.exploration_outcomes",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--store", required=True)
    parser.add_argument("--sweep", default="exploration-power")
    parser.add_argument("--out", default="docs/figures")
    parser.add_argument("--csv-dir", default="docs/results")
    args = parser.parse_args(argv)
    from lab.validation import InputError
    try:
        for p in draw(args.store, args.sweep, args.out, args.csv_dir):
            print(p)
    except InputError as err:
        print("error: " + " ".join(str(err).split()), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

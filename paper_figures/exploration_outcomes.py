"""The exploration study's outcome measures, from the training episodes; reads only.

Per (study = engine power level, arm), from every seed's training episode returns
(``pets.sweep_results.training_episodes``; a flag hit is a positive return, ``pets.outcomes``):

* the training episode of the first flag hit, drawn as a survival curve (the fraction of
  seeds without a hit after e episodes, with 95% Wilson bands) over the episodes every seed
  completed (a run of S steps completes at least floor(S / 999) episodes);
* the fraction of seeds with any hit, with its 95% Wilson interval, and the mean number of
  episodes before the first hit (the area under the survival curve, ``episodes_before_hit``);
* each PETS-SAC arm against ε-uniform and held ε-uniform at the same level: the differences of
  the any-hit fractions and of the mean episodes before a hit, each with its 95% percentile
  bootstrap interval (seeds resampled per arm, 10,000 resamples, ``pets.outcomes.
  difference_ci``).

Three sources, one result: the finished runs of a train-sweep in a store (``--sweep``); the
runs of a sweep file, every one finished in the store (``--sweep-file``: the committed form, its
CSV and figure named after the file's stem); or a committed episodes CSV (``--csv``: redraws
the figure without the store). Writes STEM_episodes.csv (every training episode: study, label,
run_id, seed, steps, step, episode, episode_return, hit; the file from which every first-hit
claim can be checked) into CSV_DIR and STEM_first_hit.png/.pdf into OUT, and prints both tables
(``outcome_table``, ``comparison_table``: the ``first-hit`` and ``first-hit-differences``
blocks of ``paper_figures.doc_tables``).

    python -m paper_figures.exploration_outcomes --store results/exploration.sqlite \\
        --sweep-file docs/results/sweeps/exploration_power_0022.toml
    python -m paper_figures.exploration_outcomes \\
        --csv docs/results/exploration_power_0022_episodes.csv
"""
from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple, Optional

import numpy as np

from lab.validation import UsageError
from pets.outcomes import difference_ci, episodes_before_hit, first_hit, survival, wilson
from pets.sweep_results import EpisodeRow, curve_label, training_episodes

__all__ = ["Arm", "arms", "outcome_rows", "comparisons", "outcome_table", "comparison_table",
           "sweep_file_episodes", "finished_episodes", "read_csv", "write_csv", "figure",
           "redraw", "main", "MAX_EPISODE",
           "COLUMNS", "PETS", "CONTROLS"]

MAX_EPISODE = 999   # MountainCarContinuous's time limit
COLUMNS = ("study", "label", "run_id", "seed", "steps", "step", "episode", "episode_return",
           "hit")
# Label prefixes of the arms compared: every PETS-SAC arm against both per-step controls.
PETS = ("PETS-SAC",)
CONTROLS = ("eps-uniform 0.4", "held eps")


class Arm(NamedTuple):
    """One (study, label): per seed, its training episode returns in order."""

    study: str
    label: str
    seeds: tuple
    returns: tuple          # per seed, a tuple of returns
    steps: int              # the sweep's budget of its runs

    @property
    def first_hits(self) -> list[Optional[int]]:
        return [first_hit(r[:self.episodes]) for r in self.returns]

    @property
    def any_hit(self) -> list[int]:
        return [int(f is not None) for f in self.first_hits]

    @property
    def before_hit(self) -> np.ndarray:
        """(seeds,): episodes before the first hit, of ``episodes`` (``episodes_before_hit``)."""
        return episodes_before_hit(self.first_hits, self.episodes)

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
    """Per arm: seeds, any-hit count and fraction with its Wilson interval, the median
    first-hit episode over the seeds that hit, and the mean episodes before a hit."""
    out = []
    for (study, label), arm in sorted(groups.items()):
        k, n = sum(arm.any_hit), len(arm.seeds)
        lo, hi = wilson(k, n)
        hit = sorted(f for f in arm.first_hits if f is not None)
        out.append(dict(study=study, label=label, seeds=n, episodes=arm.episodes, hit_seeds=k,
                        hit_fraction=k / n, wilson_lo=lo, wilson_hi=hi,
                        median_first_hit=hit[len(hit) // 2] if hit else None,
                        before_hit=float(arm.before_hit.mean())))
    return out


def comparisons(groups: dict, pets=PETS, controls=CONTROLS) -> list[dict]:
    """Per study, every arm whose label starts with one of ``pets`` against every arm whose
    label starts with one of ``controls``: the differences (PETS - control) of the any-hit
    fractions and of the mean episodes before a hit, each with its bootstrap interval."""
    out = []
    for (study, label), arm in sorted(groups.items()):
        if not label.startswith(pets):
            continue
        for (s2, other), ctrl in sorted(groups.items()):
            if s2 == study and other.startswith(controls):
                d, lo, hi = difference_ci(arm.any_hit, ctrl.any_hit)
                e, elo, ehi = difference_ci(arm.before_hit, ctrl.before_hit)
                out.append(dict(study=study, arm=label, control=other, difference=d, lo=lo,
                                hi=hi, before_hit_difference=e, before_hit_lo=elo,
                                before_hit_hi=ehi))
    return out


def outcome_table(groups: dict) -> list[str]:
    """Markdown rows of ``outcome_rows``."""
    rows = ["| level | arm | seeds with a hit | fraction [95% Wilson] | median first-hit episode "
            "| mean episodes before a hit (of E) |", "|---|---|---|---|---|---|"]
    for r in outcome_rows(groups):
        median = "-" if r["median_first_hit"] is None else str(r["median_first_hit"])
        rows.append(f"| {r['study']} | {r['label']} | {r['hit_seeds']} of {r['seeds']} | "
                    f"{r['hit_fraction']:.2f} [{r['wilson_lo']:.2f}, {r['wilson_hi']:.2f}] | "
                    f"{median} | {r['before_hit']:.1f} (of {r['episodes']}) |")
    return rows


def comparison_table(groups: dict) -> list[str]:
    """Markdown rows of ``comparisons``: the bootstrap endpoints to two decimals for a
    fraction and one for episodes (across bootstrap seeds they move by about 0.01 and 0.1)."""
    rows = ["| level | PETS-SAC arm | control | any-hit fraction, difference [95% bootstrap] "
            "| episodes before a hit, difference [95% bootstrap] |", "|---|---|---|---|---|"]
    for c in comparisons(groups):
        rows.append(f"| {c['study']} | {c['arm']} | {c['control']} | {c['difference']:+.2f} "
                    f"[{c['lo']:+.2f}, {c['hi']:+.2f}] | {c['before_hit_difference']:+.1f} "
                    f"[{c['before_hit_lo']:+.1f}, {c['before_hit_hi']:+.1f}] |")
    return rows


def _finished(status: dict, run_id: str, steps: int) -> bool:
    """Whether ``Store.run_status()`` holds run ``run_id`` done, all ``steps`` of it."""
    state = status.get(run_id)
    return state is not None and state[0] == "done" and state[1] >= steps


def sweep_file_episodes(store, path) -> list[EpisodeRow]:
    """The training episodes of every run of sweep file ``path``, each of which must be
    finished in ``store`` (a one-line ``UsageError`` names the first that is not)."""
    from pets.config import run_id_of
    from pets.results import Store, episode_returns_until
    from pets.sweepfile import load_path

    sweep = load_path(path)
    runs = [(spec, cfg, run_id_of(cfg)) for spec in sweep.runs for cfg in [spec.config()]]
    with Store(store, readonly=True) as db:
        status = db.run_status()
        rows = []
        for spec, cfg, rid in runs:
            if not _finished(status, rid, cfg.steps):
                done = sum(_finished(status, r, c.steps) for _, c, r in runs)
                raise UsageError(f"--sweep-file: run {rid} ({spec.label}, seed {spec.seed}) is "
                                 f"not finished in {store} ({done} of {len(runs)} runs "
                                 f"are): train it with lmclsvi train-sweep {path} --store "
                                 f"{store}")
            label = curve_label(spec.label, spec.study, cfg.env)
            rows += [EpisodeRow(sweep.name, spec.study, cfg.env, label, rid, spec.seed,
                                cfg.steps, step, ret)
                     for step, ret in episode_returns_until(db.db, rid, cfg.steps)]
    return sorted(rows, key=lambda r: (r.study, r.label, r.seed, r.step))


def finished_episodes(store, sweep: str) -> tuple[list[EpisodeRow], int]:
    """The training episodes of train-sweep ``sweep``'s finished runs, and how many of its
    started runs are left out (a run in flight has no outcome yet)."""
    from pets.results import Store

    rows = training_episodes(store, sweep)
    with Store(store, readonly=True) as db:
        status = db.run_status()
    done = {r.run_id for r in rows if _finished(status, r.run_id, r.steps)}
    return [r for r in rows if r.run_id in done], len({r.run_id for r in rows} - done)


def write_csv(rows: list[EpisodeRow], path: Path) -> Path:
    """Every training episode, numbered per seed from 1 (``COLUMNS``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    count = defaultdict(int)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            count[(r.study, r.label, r.seed)] += 1
            w.writerow([r.study, r.label, r.run_id, r.seed, r.steps, r.step,
                        count[(r.study, r.label, r.seed)], repr(r.episode_return),
                        int(r.episode_return > 0)])
    return path


def read_csv(path) -> list[EpisodeRow]:
    """The ``EpisodeRow``s of an episodes CSV (``write_csv``); one-line ``UsageError`` for a
    missing file or one without its columns."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"--csv: no file {path}")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or not set(COLUMNS) <= set(rows[0]):
        raise UsageError(f"--csv: {path} is not an episodes CSV (columns needed: "
                         f"{', '.join(COLUMNS)})")
    return [EpisodeRow("", r["study"], "", r["label"], r["run_id"], int(r["seed"]),
                       int(r["steps"]), int(r["step"]), float(r["episode_return"]))
            for r in rows]


def figure(groups: dict, out, name: str, source: str) -> list[Path]:
    """One panel per study: each arm's first-hit survival curve with 95% Wilson bands."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .common import save

    studies = sorted({s for s, _ in groups})
    fig, axes = plt.subplots(1, len(studies), figsize=(max(6.4, 4.6 * len(studies)), 4.2),
                             squeeze=False)
    for ax, study in zip(axes[0], studies):
        for (s, label), arm in sorted(groups.items()):
            if s != study:
                continue
            e, surv, lo, hi = survival(arm.first_hits, arm.episodes,
                                       [len(r) for r in arm.returns])
            line, = ax.step(e, surv, where="post", label=f"{label} ({sum(arm.any_hit)}/"
                                                         f"{len(arm.seeds)})")
            ax.fill_between(e, lo, hi, step="post", alpha=0.12, color=line.get_color())
        ax.set_title(study, fontsize=9)
        ax.set_xlabel("training episode (999 steps)")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=6, loc="upper right")
    axes[0][0].set_ylabel("fraction of seeds without a flag hit")
    steps = sorted({a.steps for a in groups.values()})
    seeds = sorted({len(a.seeds) for a in groups.values()})
    fig.suptitle(f"First flag hit in training, {source}\n{steps[-1]:,} steps, "
                 f"{'/'.join(map(str, seeds))} seeds per arm; bands: 95% Wilson", fontsize=9)
    fig.tight_layout()
    return save(fig, out, f"{name}_first_hit")


def source_note(name: str) -> str:
    """The figure's heading names the committed sweep file, so the figure drawn from the store
    (``--sweep-file``) and the one redrawn from its CSV (``--csv``) are the same."""
    return f"sweep file {name}.toml"


def _name_of(csv_path) -> str:
    """STEM of an episodes CSV STEM_episodes.csv (the figure's and the sweep file's stem)."""
    return Path(csv_path).stem.removesuffix("_episodes")


def redraw(csv_path, out) -> list[Path]:
    """The first-hit figure of a committed episodes CSV STEM_episodes.csv: OUT/STEM_first_hit."""
    name = _name_of(csv_path)
    return figure(arms(read_csv(csv_path)), out, name, source_note(name))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_figures.exploration_outcomes",
                                     description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--sweep", help="a train-sweep's name in --store: its finished runs")
    source.add_argument("--sweep-file", help="a sweep file: its runs, all finished in --store "
                                             "(the CSV and figure take the file's stem)")
    source.add_argument("--csv", help="an episodes CSV: redraw its figure without a store")
    parser.add_argument("--store", default="results/lmclsvi.sqlite",
                        help="the SQLite results store (with --sweep or --sweep-file)")
    parser.add_argument("--out", default="docs/figures", help="figure directory")
    parser.add_argument("--csv-dir", default="docs/results",
                        help="where STEM_episodes.csv goes (not with --csv)")
    args = parser.parse_args(argv)
    from lab.validation import InputError
    try:
        if args.csv:
            rows, csv_path, name = read_csv(args.csv), None, _name_of(args.csv)
            note = source_note(name)
        elif args.sweep_file:
            rows = sweep_file_episodes(args.store, args.sweep_file)
            name = Path(args.sweep_file).stem
            note = source_note(name)
        else:
            (rows, unfinished), name = finished_episodes(args.store, args.sweep), args.sweep
            note = f"train-sweep {args.sweep}"
            if unfinished:
                print(f"note: {unfinished} unfinished runs of {args.sweep} left out",
                      file=sys.stderr)
        if not rows:
            raise UsageError(f"no training episode of {name} is stored")
        if not args.csv:
            csv_path = write_csv(rows, Path(args.csv_dir) / f"{name}_episodes.csv")
        groups = arms(rows)
        paths = figure(groups, args.out, name, note) + ([csv_path] if csv_path else [])
    except (InputError, ValueError) as err:     # ValueError: a CSV of runs cut short
        print("error: " + " ".join(str(err).split()), file=sys.stderr)
        return 2
    print("\n".join(outcome_table(groups)) + "\n\n" + "\n".join(comparison_table(groups)))
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())

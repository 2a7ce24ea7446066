"""Redraw every committed deep-RL figure from its committed CSV and sweep file.

Each figure ``docs/figures/STEM.png`` (and ``.pdf``) is drawn from ``docs/results/STEM.csv``,
whose runs are exactly those of ``docs/results/sweeps/STEM.toml``
(``tests/test_deep_figure_sources.py`` checks that by run id): retraining that sweep file
(``lmclsvi train-sweep docs/results/sweeps/STEM.toml --store S``) regenerates the CSV, and this
command the figure, with its heading (env, steps, network size, seeds) taken from the sweep file.

    python -m paper_figures.committed            # every figure (make figures-deep)
    python -m paper_figures.committed STEM ...   # some of them

CSVs without a figure (``NO_FIGURE``: tables only) are skipped; action-diversity CSVs
(``DIVERSITY``) are drawn by ``pets_action_diversity``, and the exact-regret ones
(``EXACT_REGRET``: the RL test bed as a deep task) by ``testbed_deep``. A sweep file whose runs
also left ``docs/results/STEM_episodes.csv`` (their training episodes: an exploration study)
has a second figure, ``STEM_first_hit``, drawn from it by ``exploration_outcomes``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS, FIGURES, SWEEPS = ROOT / "docs/results", ROOT / "docs/figures", ROOT / "docs/results/sweeps"
# The ablations are a table of final returns (docs/deep-rl.md), not a figure.
NO_FIGURE = {"mbpo_ip_ablations_InvertedPendulum-v5"}
DIVERSITY = {"pomp_fig4_reduced_Hopper-v5"}
EXACT_REGRET = {"testbed_deep"}
# Figures of CSVs that no training run made (no sweep file), each with the command that
# redraws it from its CSV.
WITHOUT_RUNS = {"exploration_calibration": "python -m paper_figures.exploration_calibration"}

__all__ = ["stems", "redraw", "main"]


FIRST_HIT = "_first_hit"


def stems() -> list[str]:
    """Every committed figure's stem: a sweep file with a CSV, less ``NO_FIGURE``, and
    STEM_first_hit for one with an episodes CSV."""
    sweeps = [p.stem for p in SWEEPS.glob("*.toml")]
    return sorted([s for s in sweeps if (RESULTS / f"{s}.csv").is_file() and s not in NO_FIGURE]
                  + [s + FIRST_HIT for s in sweeps if (RESULTS / f"{s}_episodes.csv").is_file()])



def _diversity(stem: str) -> list[Path]:
    from pets.config import jsonable
    from pets.sweepfile import load_path

    from . import pets_action_diversity as div
    from .pets_learning_curves import describe

    sweep = load_path(SWEEPS / f"{stem}.toml")
    configs = [jsonable(r.config()) for r in sweep.runs]
    data = div.load_csv(RESULTS / f"{stem}.csv")
    seeds = len({r.seed for r in data.values()})
    note = (f"trained: {describe(configs[0]['env'], configs)}, {seeds} seeds per curve\n"
            f"sweep file {sweep.name}")
    return div.plot(data, FIGURES, stem, note)


def redraw(stem: str) -> list[Path]:
    """Draw one committed figure; returns its paths (PNG, PDF)."""
    if stem in DIVERSITY:
        return _diversity(stem)
    episodes = RESULTS / f"{stem.removesuffix(FIRST_HIT)}_episodes.csv"
    if stem.endswith(FIRST_HIT) and episodes.is_file():
        from .exploration_outcomes import redraw as first_hit
        return first_hit(episodes, FIGURES)
    if stem in EXACT_REGRET:
        from . import testbed_deep
        table, context = testbed_deep.rows(RESULTS / f"{stem}.csv")
        return testbed_deep.figure(table, context, FIGURES)
    from .train_sweep import draw_csv

    paths = []
    for figure in draw_csv(RESULTS / f"{stem}.csv", SWEEPS / f"{stem}.toml", FIGURES):
        paths += figure.paths
    return paths


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("stems", nargs="*", help=f"figures to redraw (default: all: "
                                            f"{', '.join(stems())})")
    args = p.parse_args(argv)
    unknown = sorted(set(args.stems) - set(stems()))
    if unknown:
        print(f"error: no committed figure {unknown[0]!r} (figures: {', '.join(stems())})",
              file=sys.stderr)
        return 2
    for stem in args.stems or stems():
        for path in redraw(stem):
            print(path.relative_to(ROOT))
    if not args.stems:               # the figures without runs, from their CSVs
        from .exploration_calibration import draw as calibration
        for path in calibration(RESULTS / "exploration_calibration.csv", FIGURES):
            print(path.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main())

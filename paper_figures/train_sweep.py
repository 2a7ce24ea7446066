"""``lmclsvi figures deep --sweep NAME``: every figure of a ``lmclsvi train-sweep`` from the
store; reads only.

One figure per (study, env) of the sweep (``pets.sweep_results``: the presets' figures
are one study per task, or one study whose ``env`` list is the tasks), one curve per agent
label of the sweep file (``PETS-MBPO``, ``PETS-MBPO[n_chains=10]``, not run ids), drawn by
the learning-curve figure's own plotter (``pets_learning_curves.plot``): every seed; mean ±
std; the interquartile mean with rliable's 95% stratified-bootstrap CI over seeds. Written as
OUT/SWEEP_STUDY_ENV.png and .pdf; each figure's summary table (final IQM [CI], per-seed
returns) is returned for printing.
"""
from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from pets.sweep_results import evaluations

from .pets_learning_curves import group_curves, plot, summary

__all__ = ["Figure", "draw"]


class Figure(NamedTuple):
    study: str
    env: str
    paths: list          # PNG, PDF
    runs: int            # runs with at least one evaluation
    table: list[str]     # Markdown rows (pets_learning_curves.summary)


def draw(store: str | Path, sweep: str, out: str | Path) -> list[Figure]:
    """Draw every figure of train-sweep ``sweep`` into ``out``; one-line ``InputError`` for a
    missing store, an unknown sweep or one with no evaluation (nothing written then)."""
    rows = evaluations(store, sweep)
    by_figure = group_curves(((r.study, r.env), r.label, r.run_id, r.step, r.mean_return)
                             for r in rows)
    figures = []
    for (study, env), curves in by_figure.items():
        if not curves:        # its runs share no evaluation step yet
            continue
        paths = plot(env, curves, Path(out), name=f"{sweep}_{study}", note=f"train-sweep {sweep}, study {study}")
        runs = len({r.run_id for r in rows if (r.study, r.env) == (study, env)})
        figures.append(Figure(study, env, paths, runs, summary(curves)))
    return figures

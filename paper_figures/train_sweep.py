"""``lmclsvi figures deep``: every figure of a ``lmclsvi train-sweep``, from the store or from the
CSV it wrote; reads only.

One figure per (study, env) of the sweep (``pets.sweep_results``: the presets' figures
are one study per task, or one study whose ``env`` list is the tasks), one curve per agent
label of the sweep file (``PETS-MBPO``, ``PETS-MBPO[n_chains=10]``, not run ids), drawn by
the learning-curve figure's own plotter (``pets_learning_curves.plot``): every seed; mean ±
sample std; the interquartile mean with its 95% bootstrap CI from 5 seeds on, else the
per-seed range (``deep_stats``). The heading states the env, the steps, the network size and
the seeds of the runs.

* ``draw(store, sweep, out, csv_dir)``: OUT/SWEEP_STUDY_ENV.png and .pdf, and beside each
  figure in CSV_DIR its evaluations as SWEEP_STUDY_ENV.csv (``EvalRow``'s columns), which
  re-plot without the store;
* ``draw_csv(csv, sweep_file, out)``: the same figure from such a CSV (or an older one with
  the columns env, label, run_id, seed, step, mean_return) and the sweep file whose runs made
  it (for the heading's budget and network), written as OUT/<the CSV's stem>.png and .pdf.

Each figure's summary table (final IQM [interval], per-seed returns) is returned for printing.
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import NamedTuple, Optional

from lab.validation import UsageError
from pets.sweep_results import COLUMNS, evaluations, run_configs

from .pets_learning_curves import describe, group_curves, plot, summary, write_csv

__all__ = ["Figure", "draw", "draw_csv", "read_csv"]


class Figure(NamedTuple):
    study: str
    env: str
    paths: list          # PNG, PDF
    runs: int            # runs with at least one evaluation
    table: list[str]     # Markdown rows (pets_learning_curves.summary)
    csv: Optional[Path] = None


def _heading(sweep: str, study: str, env: str, configs: list[dict], curves: dict) -> str:
    seeds = sorted({returns.shape[0] for _, returns in curves.values()})
    n = str(seeds[0]) if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
    plural = "" if n == "1" else "s"
    where = f"sweep {sweep}" if study == sweep else f"train-sweep {sweep}, study {study}"
    return f"{describe(env, configs)}, {n} seed{plural} per curve ({where})"


def draw(store: str | Path, sweep: str, out: str | Path,
         csv_dir: str | Path | None = None, solved_at: float | None = None) -> list[Figure]:
    """Draw every figure of train-sweep ``sweep`` into ``out`` and write its CSV into
    ``csv_dir`` (default ``out``); ``solved_at``: the return that counts as solving the task
    (a column of the table). One-line ``InputError`` for a missing store, an unknown sweep
    or one with no evaluation (nothing written then)."""
    rows = evaluations(store, sweep)
    configs = run_configs(store, [r.run_id for r in rows])
    by_figure = group_curves(((r.study, r.env), r.label, r.run_id, r.step, r.mean_return)
                             for r in rows)
    figures = []
    for (study, env), curves in by_figure.items():
        if not curves:        # its runs share no evaluation step yet
            continue
        mine = [r for r in rows if (r.study, r.env) == (study, env)]
        ids = {r.run_id for r in mine}
        note = _heading(sweep, study, env, [configs[i] for i in sorted(ids)], curves)
        paths = plot(env, curves, Path(out), name=f"{sweep}_{study}", note=note)
        table_csv = write_csv(mine, Path(csv_dir or out) / f"{sweep}_{study}_{env}.csv",
                              COLUMNS)
        figures.append(Figure(study, env, paths, len(ids), summary(curves, solved_at),
                              table_csv))
    return figures


def read_csv(path: str | Path) -> list[dict]:
    """The rows of a figure's CSV (strings as written); one-line ``UsageError`` for a missing
    file or one without the evaluation columns."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"--csv: no file {path}")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    need = {"env", "label", "run_id", "seed", "step", "mean_return"}
    if not rows or not need <= set(rows[0]):
        raise UsageError(f"--csv: {path} is not a figure's evaluation CSV (columns needed: "
                         f"{', '.join(sorted(need))})")
    return rows


def draw_csv(csv_path: str | Path, sweep_file: str | Path, out: str | Path,
             solved_at: float | None = None) -> list[Figure]:
    """Re-plot a figure from its CSV; ``sweep_file`` (the TOML whose runs made it, or a
    preset's name) gives the heading's budget and network. One-line ``UsageError`` if the
    CSV's runs are not the sweep file's runs (checked by run id)."""
    from pets.cli_sweep import load_sweep
    from pets.config import jsonable, run_id_of

    rows = read_csv(csv_path)
    sweep = load_sweep(str(sweep_file))
    configs = {}
    for run in sweep.runs:
        cfg = run.config()
        configs[run_id_of(cfg)] = jsonable(cfg)
    missing = sorted({r["run_id"] for r in rows} - set(configs))
    if missing:
        raise UsageError(f"--sweep-file: {sweep_file} does not make run {missing[0]} of "
                         f"{csv_path} ({len(missing)} of its runs are not the file's)")
    study = lambda r: r.get("study") or sweep.name  # noqa: E731  (older CSVs: one figure)
    curves_by = group_curves(((study(r), r["env"]), r["label"], r["run_id"], int(r["step"]),
                              float(r["mean_return"])) for r in rows)
    figures = []
    for (name, env), curves in curves_by.items():
        ids = sorted({r["run_id"] for r in rows if (study(r), r["env"]) == (name, env)})
        note = _heading(sweep.name, name, env, [configs[i] for i in ids], curves)
        paths = plot(env, curves, Path(out), name=Path(csv_path).stem, note=note, exact=True)
        figures.append(Figure(name, env, paths, len(ids), summary(curves, solved_at),
                              Path(csv_path)))
    return figures

"""The evaluation curves of a ``lmclsvi train-sweep``, read from the store; writes nothing.

``pets_sweep_runs(sweep, label, seed, study, run_id, steps)`` says which runs make up a
sweep, ``pets_runs`` holds each run's env, ``pets_evals(run_id, step, mean_return, ...)`` its
deterministic evaluations (``pets.results`` owns the tables and their SQL). This module reads
them through ``lab.store.open_for_reading`` (no file created or changed, not even
``-wal``/``-shm``); ``lmclsvi results export --train-sweep`` and ``lmclsvi figures deep`` in
``paper_figures`` both read through here, so both see the same rows.

A sweep's stored label is ``STUDY:LABEL[k=v,...]`` (``pets.sweepfile``: the agent entry's
label, then the grid keys of the study and the entry). A figure is one (study, env) pair, as
the presets define their figures (one study per task, or one study whose ``env`` list is the
tasks); its curves are the labels without the study prefix and without the ``env=...`` grid
key (every curve of one figure has that env), e.g. ``tasks:SAC[env=Hopper-v5]`` -> figure
(tasks, Hopper-v5), curve ``SAC``; ``n:PETS-MBPO[n_chains=10]`` -> curve
``PETS-MBPO[n_chains=10]``.

Only the evaluations up to the sweep's own budget are the sweep's (``step <= steps``): a run
that a longer sweep extended keeps its later evaluations for that sweep.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import NamedTuple

from lab.cli import CommandExtension, open_csv
from lab.store import open_for_reading
from lab.validation import UsageError

from . import results

__all__ = ["EvalRow", "EpisodeRow", "COLUMNS", "train_sweeps", "curve_label", "evaluations",
           "training_episodes", "run_configs",
           "EXPORT"]


class EvalRow(NamedTuple):
    """One stored evaluation of one run of a sweep (the CSV's columns, in order).

    ``mean_return`` is the mean over the evaluation's episodes (``pets_evals``; the
    per-episode returns stay in the store).
    """

    sweep: str
    study: str
    env: str
    label: str
    run_id: str
    seed: int
    step: int
    mean_return: float


COLUMNS = EvalRow._fields


def train_sweeps(db) -> list[str]:
    """The names of the train-sweeps a store connection holds (sorted; none without the
    deep side's tables)."""
    return results.sweep_names(db)


def curve_label(stored: str, study: str, env: str) -> str:
    """The curve a run of figure (study, env) belongs to: ``stored`` less ``STUDY:`` and the
    ``env=ENV`` grid item (grid items are ``k=v`` joined by commas in brackets; env names
    hold no comma, and no other value can contain ``env=``)."""
    label = stored[len(study) + 1:] if stored.startswith(study + ":") else stored
    item = f"env={env}"
    for old, new in ((f"[{item}]", ""), (f"[{item},", "["), (f",{item}]", "]"),
                     (f",{item},", ",")):
        if old in label:
            return label.replace(old, new, 1)
    return label


def evaluations(store: str | Path, sweep: str) -> list[EvalRow]:
    """Every evaluation of every run of train-sweep ``sweep`` up to the sweep's budget,
    ordered by study, env, curve label, seed, step.

    Raises (one line each, ``InputError``): ``StoreError`` for a missing path or a file that
    is not a store; ``UsageError`` for a sweep name the store does not hold (naming those it
    does) and for a sweep with no evaluation yet.
    """
    db = open_for_reading(store)
    try:
        known = train_sweeps(db)
        if sweep not in known:
            held = (f"train-sweeps there: {', '.join(known)}" if known
                    else "it holds no train-sweep")
            raise UsageError(f"--sweep: no train-sweep {sweep!r} in {store} ({held})")
        members = results.sweep_members(db, sweep)
        rows = []
        for study, env, label, run_id, seed, steps in members:
            curve = curve_label(label, study, env)
            for step, ret in results.evals_until(db, run_id, steps):
                rows.append(EvalRow(sweep, study, env, curve, run_id, seed, step, ret))
        n_listed = results.sweep_size(db, sweep)
    finally:
        db.close()
    if not rows:
        raise UsageError(f"--sweep: train-sweep {sweep!r} in {store} has no finished evaluation "
                         f"yet ({n_listed} runs listed, {len(members)} started); train it first "
                         f"(lmclsvi train-sweep FILE|PRESET --store {store})")
    rows.sort(key=lambda r: (r.study, r.env, r.label, r.seed, r.step))
    return rows


def run_configs(store: str | Path, run_ids) -> dict[str, dict]:
    """``{run_id: config dict}`` (the stored ``config_json``) of the given runs."""
    return {rid: results.run_config(store, rid) for rid in sorted(set(run_ids))}


def _add_export(parser):
    """``--train-sweep NAME`` on ``lmclsvi results export``; returns the function that runs it."""
    parser.add_argument("--train-sweep", default=None, metavar="NAME",
                        help="export the evaluation curves of this lmclsvi train-sweep "
                             "(its name in the store: a preset's or the TOML's name) instead "
                             "of theory runs, one row per (run, evaluation): "
                             + ", ".join(COLUMNS) + "; --label keeps one curve")
    return _export


def _export(args) -> int | None:
    """The curves as CSV: the columns of the committed CSVs under docs/results/ (env, label,
    run_id, seed, step, mean_return), after the sweep and its study as the theory export starts
    with the sweep. Reads the store only. None when ``--train-sweep`` is not given."""
    if args.train_sweep is None:
        return None
    if args.sweep is not None:
        raise UsageError("--sweep names a theory sweep, --train-sweep a deep-RL one; give one")
    rows = evaluations(args.store, args.train_sweep)
    if args.label is not None:
        labels = sorted({r.label for r in rows})
        rows = [r for r in rows if r.label == args.label]
        if not rows:
            raise UsageError(f"--label: no curve {args.label!r} in train-sweep "
                             f"{args.train_sweep!r} (curves: {'; '.join(labels)})")
    with open_csv(args.csv) as fh:
        writer = csv.writer(fh)
        writer.writerow(COLUMNS)
        writer.writerows([*r[:-1], repr(float(r.mean_return))] for r in rows)
    print(f"wrote {len(rows)} evaluations of {len({r.run_id for r in rows})} runs of train-sweep "
          f"{args.train_sweep!r} to {args.csv}")
    return 0


# ``lmclsvi results export --train-sweep`` (entry point of ``lmclsvi.results_export``).
EXPORT = CommandExtension("; with --train-sweep a deep-RL sweep's evaluation curves", _add_export)


class EpisodeRow(NamedTuple):
    """One stored training episode of one run of a sweep."""

    sweep: str
    study: str
    env: str
    label: str
    run_id: str
    seed: int
    steps: int          # the sweep's budget of the run
    step: int           # the step the episode ended at
    episode_return: float


def training_episodes(store: str | Path, sweep: str) -> list[EpisodeRow]:
    """Every training episode of every run of train-sweep ``sweep`` up to the sweep's budget,
    ordered by study, label, seed, step (``UsageError`` for an unknown sweep)."""
    db = open_for_reading(store)
    try:
        if sweep not in train_sweeps(db):
            raise UsageError(f"--sweep: no train-sweep {sweep!r} in {store}")
        rows = [EpisodeRow(sweep, study, env, curve_label(label, study, env), rid, seed, steps,
                           step, ret)
                for study, env, label, rid, seed, steps in results.sweep_members(db, sweep)
                for step, ret in results.episode_returns_until(db, rid, steps)]
    finally:
        db.close()
    return sorted(rows, key=lambda r: (r.study, r.label, r.seed, r.step))

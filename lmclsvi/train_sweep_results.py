"""The evaluation curves of a ``lmclsvi train-sweep``, read from the store; writes nothing.

The deep side writes these tables (``pets.store``): ``pets_sweep_runs(sweep, label, seed,
study, run_id, steps)`` says which runs make up a sweep, ``pets_runs`` holds each run's env,
``pets_evals(run_id, step, mean_return, ...)`` its deterministic evaluations. This module only
reads them, through ``lmclsvi.store.open_for_reading`` (no file created or changed, not even
``-wal``/``-shm``), and imports nothing of ``pets`` (imports go one way: ``lmclsvi results
export`` is a built-in command; ``lmclsvi figures deep`` in ``paper_figures`` reads through
here too, so both see the same rows).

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

from pathlib import Path
from typing import NamedTuple

from .store import open_for_reading
from lab.validation import UsageError

__all__ = ["EvalRow", "COLUMNS", "train_sweeps", "curve_label", "evaluations", "run_configs"]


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
_TABLES = {"pets_sweep_runs", "pets_runs", "pets_evals"}


def train_sweeps(db) -> list[str]:
    """The names of the train-sweeps a store connection holds (sorted; none without the
    deep side's tables)."""
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if not _TABLES <= tables:
        return []
    return [r[0] for r in db.execute("SELECT DISTINCT sweep FROM pets_sweep_runs ORDER BY sweep")]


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
        members = db.execute(
            "SELECT s.study, r.env, s.label, s.run_id, s.seed, s.steps FROM pets_sweep_runs s "
            "JOIN pets_runs r USING (run_id) WHERE s.sweep = ?", (sweep,)).fetchall()
        rows = []
        for study, env, label, run_id, seed, steps in members:
            curve = curve_label(label, study, env)
            for step, ret in db.execute("SELECT step, mean_return FROM pets_evals WHERE "
                                        "run_id = ? AND step <= ? ORDER BY step", (run_id, steps)):
                rows.append(EvalRow(sweep, study, env, curve, run_id, seed, step, ret))
        n_listed = db.execute("SELECT COUNT(*) FROM pets_sweep_runs WHERE sweep = ?",
                              (sweep,)).fetchone()[0]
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
    import json

    db = open_for_reading(store)
    try:
        return {rid: json.loads(cfg) for rid in sorted(set(run_ids)) for (cfg,) in db.execute(
            "SELECT config_json FROM pets_runs WHERE run_id = ?", (rid,))}
    finally:
        db.close()

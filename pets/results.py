"""The deep side's tables in the SQLite results store (stdlib ``sqlite3``, WAL), and every SQL
statement that touches them: ``Store`` writes a run's rows; the functions below it read them
for the sweep export, the figures and ``pets.diversity``.

Tables (their own, next to whatever else the store holds; declared to ``lab.store`` as
``TABLES``):

* ``pets_runs(run_id PK, config_hash, agent, env, seed, config_json, status, steps_done,
  created, updated)`` — one row per run; ``status`` is running, done or failed (diverged);
* ``pets_metrics(run_id, step, name, value)`` — training scalars (losses, α, episode
  returns, steps/s), primary key ``(run_id, step, name)``;
* ``pets_evals(run_id, step, mean_return, std_return, returns_json)`` — deterministic
  evaluations (policy mean, ``eval_episodes`` episodes), primary key ``(run_id, step)``;
* ``pets_sweep_runs(sweep, label, seed, study, run_id, steps)`` — which runs make up a
  ``lmclsvi train-sweep`` (``pets.sweep``), primary key ``(sweep, label, seed)``; a run (one
  ``run_id``) may belong to several sweeps, and is computed once;
* ``pets_diversity(run_id, rollout, step, height)`` — Figure 4's rollouts from one state
  (``pets.diversity``), primary key ``(run_id, rollout, step)``.

Claims of runs being trained by a sweep are the file's ``claims`` rows
(``lab.store.claim_keys``, keyed by run id), as the theory side's tasks are.

Every write is its own committed transaction, so a killed run loses nothing it logged; a
resumed run first deletes the rows logged after its checkpoint (``truncate_after``) and
then writes them again, identically.
"""
from __future__ import annotations

import contextlib
import json
import sqlite3
import time
from pathlib import Path

from lab import store as lab_store
from lab.store import open_for_reading

__all__ = ["Store", "TABLES", "sweep_names", "sweep_members", "sweep_size", "evals_until",
           "all_evals", "record_diversity", "diversity_runs", "run_config"]

# The tables this module owns (``lab.store.TABLES_GROUP``): every pets_* table.
TABLES = ("pets_*",)

_SCHEMA = """
CREATE TABLE IF NOT EXISTS pets_runs (
    run_id TEXT PRIMARY KEY, config_hash TEXT NOT NULL, agent TEXT NOT NULL,
    env TEXT NOT NULL, seed INTEGER NOT NULL, config_json TEXT NOT NULL,
    status TEXT NOT NULL, steps_done INTEGER NOT NULL, created REAL NOT NULL,
    updated REAL NOT NULL);
CREATE TABLE IF NOT EXISTS pets_metrics (
    run_id TEXT NOT NULL, step INTEGER NOT NULL, name TEXT NOT NULL, value REAL,
    PRIMARY KEY (run_id, step, name));
CREATE TABLE IF NOT EXISTS pets_evals (
    run_id TEXT NOT NULL, step INTEGER NOT NULL, mean_return REAL NOT NULL,
    std_return REAL NOT NULL, returns_json TEXT NOT NULL, PRIMARY KEY (run_id, step));
CREATE TABLE IF NOT EXISTS pets_sweep_runs (
    sweep TEXT NOT NULL, label TEXT NOT NULL, seed INTEGER NOT NULL, study TEXT NOT NULL,
    run_id TEXT NOT NULL, steps INTEGER NOT NULL, PRIMARY KEY (sweep, label, seed));
"""


class Store(lab_store.Store):
    """The deep side's view of the results store at ``path``: the ``pets_*`` tables.

    ``readonly=True`` for reading (exports, figures, dry runs), the default for writing
    (``train``, ``train-sweep``): ``lab.store.Store`` says what each opens and refuses.
    """

    SCHEMA = _SCHEMA
    REQUIRED = ("pets_runs", "pets_sweep_runs")

    def __init__(self, path: str | Path, readonly: bool = False):
        super().__init__(path, readonly)
        self._nested = False

    @contextlib.contextmanager
    def _tx(self):
        """One transaction; inside ``replay`` the whole batch is one (nested ones join it)."""
        if self._nested:
            yield
            return
        with self.transaction("every row committed before it is kept"):
            yield

    def replay(self, ops: list[tuple[str, tuple]]) -> None:
        """Apply recorded calls ``[(method name, args)]`` (``pets.sweep.Recorder``) in one
        transaction: what a worker's run logged, written by the sweep process."""
        allowed = {"start_run", "truncate_after", "delete_eval", "log_metrics", "log_eval",
                   "set_progress", "add_to_sweep"}
        with self._tx():
            self._nested = True
            try:
                for name, args in ops:
                    if name not in allowed:
                        raise ValueError(f"cannot replay {name!r}")
                    getattr(self, name)(*args)
            finally:
                self._nested = False

    def add_to_sweep(self, rows: list[tuple]) -> None:
        """Rows ``(sweep, label, seed, study, run_id, steps)`` of ``pets_sweep_runs``."""
        with self._tx():
            self.db.executemany("INSERT OR REPLACE INTO pets_sweep_runs VALUES (?,?,?,?,?,?)",
                                rows)

    def run_status(self) -> dict[str, tuple[str, int, dict]]:
        """run_id -> (status, steps_done, config) of every run in the store."""
        if not self.has_tables:
            return {}
        return {r: (status, done, json.loads(cfg)) for r, status, done, cfg in self.db.execute(
            "SELECT run_id, status, steps_done, config_json FROM pets_runs")}

    def speeds(self) -> list[tuple[str, float]]:
        """(config_json, median steps/s of its logged windows) of every run that logged any."""
        if not self.has_tables:
            return []
        rows = self.db.execute(
            "SELECT r.config_json, m.value FROM pets_metrics m JOIN pets_runs r USING (run_id) "
            "WHERE m.name = 'steps_per_sec' ORDER BY r.run_id, m.step").fetchall()
        by_config: dict[str, list[float]] = {}
        for cfg, value in rows:
            by_config.setdefault(cfg, []).append(value)
        return [(cfg, sorted(vals)[len(vals) // 2]) for cfg, vals in by_config.items()]

    def start_run(self, run_id: str, config_hash: str, agent: str, env: str, seed: int,
                  config: dict) -> None:
        now = time.time()
        with self._tx():
            self.db.execute(
                "INSERT INTO pets_runs VALUES (?,?,?,?,?,?,?,?,?,?) ON CONFLICT(run_id) DO "
                "UPDATE SET status='running', updated=excluded.updated",
                (run_id, config_hash, agent, env, seed, json.dumps(config, sort_keys=True),
                 "running", 0, now, now))

    def truncate_after(self, run_id: str, step: int) -> None:
        """Delete what a run logged after ``step`` (before resuming from there)."""
        with self._tx():
            self.db.execute("DELETE FROM pets_metrics WHERE run_id=? AND step>?", (run_id, step))
            self.db.execute("DELETE FROM pets_evals WHERE run_id=? AND step>?", (run_id, step))

    def delete_eval(self, run_id: str, step: int) -> None:
        """Delete the evaluation at ``step`` (a final evaluation that a resumed run redoes
        later, at its new last step)."""
        with self._tx():
            self.db.execute("DELETE FROM pets_evals WHERE run_id=? AND step=?", (run_id, step))

    def log_metrics(self, run_id: str, step: int, metrics: dict) -> None:
        rows = [(run_id, step, k, float(val)) for k, val in metrics.items()]
        with self._tx():
            self.db.executemany("INSERT OR REPLACE INTO pets_metrics VALUES (?,?,?,?)", rows)

    def log_eval(self, run_id: str, step: int, returns: list[float]) -> None:
        import numpy as np

        r = np.asarray(returns, dtype=np.float64)
        with self._tx():
            self.db.execute("INSERT OR REPLACE INTO pets_evals VALUES (?,?,?,?,?)",
                            (run_id, step, float(r.mean()), float(r.std()),
                             json.dumps([float(x) for x in r])))

    def set_progress(self, run_id: str, steps_done: int, status: str) -> None:
        with self._tx():
            self.db.execute("UPDATE pets_runs SET steps_done=?, status=?, updated=? "
                            "WHERE run_id=?", (steps_done, status, time.time(), run_id))


# -- reading (no file created or changed: ``lab.store.open_for_reading``) ----------------------

_SWEEP_TABLES = {"pets_sweep_runs", "pets_runs", "pets_evals"}


def sweep_names(db: sqlite3.Connection) -> list[str]:
    """The names of the train-sweeps a store connection holds (sorted; none without the
    deep side's tables)."""
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if not _SWEEP_TABLES <= tables:
        return []
    return [r[0] for r in db.execute("SELECT DISTINCT sweep FROM pets_sweep_runs ORDER BY sweep")]


def sweep_members(db: sqlite3.Connection, sweep: str) -> list[tuple]:
    """``[(study, env, label, run_id, seed, steps)]``: the started runs of train-sweep
    ``sweep`` (those with a ``pets_runs`` row)."""
    return db.execute(
        "SELECT s.study, r.env, s.label, s.run_id, s.seed, s.steps FROM pets_sweep_runs s "
        "JOIN pets_runs r USING (run_id) WHERE s.sweep = ?", (sweep,)).fetchall()


def evals_until(db: sqlite3.Connection, run_id: str, steps: int) -> list[tuple[int, float]]:
    """``[(step, mean_return)]`` of run ``run_id`` up to ``steps``, by step."""
    return db.execute("SELECT step, mean_return FROM pets_evals WHERE run_id = ? AND step <= ? "
                      "ORDER BY step", (run_id, steps)).fetchall()


def sweep_size(db: sqlite3.Connection, sweep: str) -> int:
    """How many (label, seed) runs train-sweep ``sweep`` lists."""
    return db.execute("SELECT COUNT(*) FROM pets_sweep_runs WHERE sweep = ?",
                      (sweep,)).fetchone()[0]


def all_evals(store: str | Path) -> list[tuple[str, str, str, int, dict, list]]:
    """``[(run_id, agent, env, seed, config, [(step, mean_return)])]``: every stored run with
    its evaluations, runs by env, agent, seed and evaluations by step."""
    db = open_for_reading(store)
    try:
        runs = db.execute("SELECT run_id, agent, env, seed, config_json FROM pets_runs "
                          "ORDER BY env, agent, seed").fetchall()
        return [(run_id, agent, env, seed, json.loads(cfg), db.execute(
                    "SELECT step, mean_return FROM pets_evals WHERE run_id=? ORDER BY step",
                    (run_id,)).fetchall())
                for run_id, agent, env, seed, cfg in runs]
    finally:
        db.close()


def run_config(store: str | Path, run_id: str) -> dict | None:
    """The stored config (``config_json``) of run ``run_id``; None if the store has no such run."""
    db = open_for_reading(store)
    try:
        row = db.execute("SELECT config_json FROM pets_runs WHERE run_id=?", (run_id,)).fetchone()
    finally:
        db.close()
    return None if row is None else json.loads(row[0])


def record_diversity(store: str | Path, run_id: str, heights) -> None:
    """Replace the run's rows of ``pets_diversity`` with ``heights`` (rollouts, steps), NaN
    stored as NULL (one transaction)."""
    import numpy as np

    # Store refuses a file that is not a results store.
    with Store(store) as s, s.transaction("nothing in it was changed") as db:
        db.execute("CREATE TABLE IF NOT EXISTS pets_diversity (run_id TEXT NOT NULL, "
                   "rollout INTEGER NOT NULL, step INTEGER NOT NULL, height REAL, "
                   "PRIMARY KEY (run_id, rollout, step))")
        db.execute("DELETE FROM pets_diversity WHERE run_id=?", (run_id,))
        db.executemany("INSERT INTO pets_diversity VALUES (?,?,?,?)",
                       [(run_id, r, t, None if np.isnan(h) else float(h))
                        for (r, t), h in np.ndenumerate(heights)])


def diversity_runs(store: str | Path) -> dict[str, tuple[list, tuple | None]]:
    """``{run_id: (rows, run)}`` for every run with ``pets_diversity`` rows: ``rows`` its
    ``(rollout, step, height)`` (height None after a termination), ``run`` its ``(agent,
    seed, config)`` or None for a run the store no longer lists; runs by id."""
    db = open_for_reading(store)
    out = {}
    try:
        for (run_id,) in db.execute("SELECT DISTINCT run_id FROM pets_diversity "
                                    "ORDER BY run_id").fetchall():
            rows = db.execute("SELECT rollout, step, height FROM pets_diversity WHERE run_id=?",
                              (run_id,)).fetchall()
            run = db.execute("SELECT agent, seed, config_json FROM pets_runs WHERE run_id=?",
                             (run_id,)).fetchone()
            out[run_id] = (rows, None if run is None else (run[0], run[1], json.loads(run[2])))
    finally:
        db.close()
    return out


def episode_returns_until(db: sqlite3.Connection, run_id: str,
                          steps: int) -> list[tuple[int, float]]:
    """``[(step, return)]`` of run ``run_id``'s training episodes that ended by ``steps``
    (the ``train/episode_return`` metric), by step."""
    return db.execute("SELECT step, value FROM pets_metrics WHERE run_id = ? AND step <= ? AND "
                      "name = 'train/episode_return' ORDER BY step", (run_id, steps)).fetchall()

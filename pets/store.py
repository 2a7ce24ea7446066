"""The deep side's tables in the SQLite results store (stdlib ``sqlite3``, WAL).

Tables (their own, next to whatever else the store holds):

* ``pets_runs(run_id PK, config_hash, agent, env, seed, config_json, status, steps_done,
  created, updated)`` — one row per run; ``status`` is running, done or failed (diverged);
* ``pets_metrics(run_id, step, name, value)`` — training scalars (losses, α, episode
  returns, steps/s), primary key ``(run_id, step, name)``;
* ``pets_evals(run_id, step, mean_return, std_return, returns_json)`` — deterministic
  evaluations (policy mean, ``eval_episodes`` episodes), primary key ``(run_id, step)``;
* ``pets_sweep_runs(sweep, label, seed, study, run_id, steps)`` — which runs make up a
  ``lmclsvi train-sweep`` (``pets.sweep``), primary key ``(sweep, label, seed)``; a run (one
  ``run_id``) may belong to several sweeps, and is computed once.

Claims of runs being trained by a sweep are the store's ``claims`` rows
(``lmclsvi.store.claim_keys``, keyed by run id), as the theory side's tasks are.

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

from lab.faults import write_failure
from lmclsvi.store import claim_keys, open_for_reading, open_for_writing, release_keys

__all__ = ["Store"]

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


class Store:
    """A connection to the results store at ``path`` (created with its parents)."""

    def __init__(self, path: str | Path, readonly: bool = False):
        path = Path(path)
        self.path = path
        self._nested = False
        if readonly:  # creates and changes no file (lmclsvi.store.open_for_reading)
            self.db = open_for_reading(path)
            tables = {r[0] for r in self.db.execute(
                "SELECT name FROM sqlite_master WHERE type='table'")}
            self.has_tables = {"pets_runs", "pets_sweep_runs"} <= tables
            return
        # lmclsvi.store's one way in: refuses a file that is not a results store, WAL, meta.
        self.db = open_for_writing(path)
        self.db.isolation_level = ""    # this module's `with self._tx():` transactions
        with self._committed():
            self.db.executescript(_SCHEMA)
        self.has_tables = True

    @contextlib.contextmanager
    def _committed(self):
        """One transaction (``with self.db``: committed, or rolled back on error). A write
        the machine refuses (a full disk, a file-size limit) raises ``faults.WriteFailed``:
        the transaction is rolled back, everything committed before it stays."""
        try:
            with self.db:
                yield
        except sqlite3.Error as err:
            raise (write_failure(self.path, err, "every row committed before it is kept")
                   or err) from None

    @contextlib.contextmanager
    def _tx(self):
        """One transaction; inside ``replay`` the whole batch is one (nested ones join it)."""
        if self._nested:
            yield
            return
        with self._committed():
            yield

    def replay(self, ops: list[tuple[str, tuple]]) -> None:
        """Apply recorded calls ``[(method name, args)]`` (``pets.sweep.Recorder``) in one
        transaction: what a worker's run logged, written by the sweep process."""
        allowed = {"start_run", "truncate_after", "delete_eval", "log_metrics", "log_eval",
                   "set_progress", "add_to_sweep"}
        with self._committed():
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

    @contextlib.contextmanager
    def _autocommit(self):
        """The connection in autocommit mode, as ``lmclsvi.store``'s claim functions expect
        (they manage their own transactions); this module's mode is restored after."""
        self.db.commit()
        level, self.db.isolation_level = self.db.isolation_level, None
        try:
            yield self.db
        finally:
            self.db.isolation_level = level

    def claim(self, run_ids: list[str]) -> list[str]:
        """Claim runs for this sweep process (``lmclsvi.store.claim_keys``)."""
        try:
            with self._autocommit() as db:
                return claim_keys(db, list(run_ids))
        except sqlite3.Error as err:
            raise (write_failure(self.path, err, "no run was started") or err) from None

    def release(self, run_ids: list[str] | None = None) -> None:
        """Drop this process's claims of ``run_ids`` (all of them when None). On a disk that
        refuses the write they stay, and lapse when this process exits."""
        try:
            with self._autocommit() as db:
                release_keys(db, run_ids)
        except sqlite3.Error as err:
            if write_failure(self.path, err, "") is None:
                raise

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

    def evals(self, run_id: str) -> list[tuple[int, float, float]]:
        cur = self.db.execute("SELECT step, mean_return, std_return FROM pets_evals WHERE "
                              "run_id=? ORDER BY step", (run_id,))
        return cur.fetchall()

    def metrics(self, run_id: str, name: str | None = None) -> list[tuple]:
        if name is None:
            q = ("SELECT step, name, value FROM pets_metrics WHERE run_id=? ORDER BY step, name",
                 (run_id,))
        else:
            q = ("SELECT step, value FROM pets_metrics WHERE run_id=? AND name=? ORDER BY step",
                 (run_id, name))
        return self.db.execute(*q).fetchall()

    def close(self) -> None:
        self.db.close()

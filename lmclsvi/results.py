"""The theory side's table in the results file: ``runs``, one row per run, and every SQL
statement that touches it.

A *run* is one (MDP, agent config, K) setting with one seed. Rows of a task (all its seeds,
vmapped together) are written in one transaction when the task finishes, so a killed sweep
loses only the tasks in flight and a resumed one skips every finished (config hash, seed).
The file itself (``meta``, claims, the refusal of a file that is not a store, read
snapshots) is ``lab.store``'s; other sides keep their own tables in the same file.
Per-episode arrays are stored as ``.npy`` bytes (exact float64, bit for bit).
"""

from __future__ import annotations

import hashlib
import io
import json
import time
from pathlib import Path
from typing import Any, Iterable, NamedTuple

import numpy as np

from lab import store as lab_store
from lab.store import DEFAULT_PATH, StoreError, forget_claims

# The tables this module owns (``lab.store.TABLES_GROUP``).
TABLES = ("runs",)
_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY,
    config_hash TEXT NOT NULL,
    seed INTEGER NOT NULL,
    sweep TEXT NOT NULL,
    label TEXT NOT NULL,
    family TEXT NOT NULL,
    mdp_params TEXT NOT NULL,
    agent_config TEXT NOT NULL,
    agent TEXT NOT NULL,
    mode TEXT NOT NULL,
    n_states INTEGER NOT NULL,
    feature_dim INTEGER NOT NULL,
    action_dim INTEGER NOT NULL,
    horizon INTEGER NOT NULL,
    n_episodes INTEGER NOT NULL,
    v_star REAL NOT NULL,
    gap_bound REAL NOT NULL,
    final_regret REAL NOT NULL,
    seconds REAL NOT NULL,
    package_version TEXT NOT NULL,
    finished_at REAL NOT NULL,
    regret BLOB NOT NULL,
    diagnostics BLOB NOT NULL,
    UNIQUE (config_hash, seed)
);
CREATE INDEX IF NOT EXISTS runs_by_sweep ON runs (sweep, label);
"""


class RunRecord(NamedTuple):
    """One stored run. ``regret`` (K,), ``diagnostics`` name -> array (None where the reader
    asked for none: ``Store.runs(diagnostics=False)``); the rest as columns."""

    config_hash: str
    seed: int
    sweep: str
    label: str
    family: str
    mdp_params: dict
    agent_config: dict
    n_states: int
    feature_dim: int
    action_dim: int
    horizon: int
    n_episodes: int
    v_star: float
    gap_bound: float
    seconds: float
    package_version: str
    regret: np.ndarray
    diagnostics: dict | None

    @property
    def agent(self) -> str:
        return self.agent_config["agent"]

    @property
    def cumulative_regret(self) -> np.ndarray:
        return np.cumsum(self.regret)


def config_hash(family: str, mdp_params: dict, agent_config: dict, n_episodes: int,
                study: str = "", batch: tuple[int, ...] = ()) -> str:
    """sha256 of the canonical JSON of everything that determines a run except its seed.

    The study name is part of it: the same setting in two studies of a sweep is stored twice
    (each study reads as a self-contained experiment). ``batch``: the instance seeds of a task
    that runs several instances in one program (``runner.run_instances``), whose last bits
    depend on the batch; absent (and so the hash unchanged) for a one-instance task.
    """
    fields = {"family": family, "mdp": mdp_params, "agent": agent_config,
              "episodes": int(n_episodes), "study": study}
    if batch:
        fields["batch"] = [int(s) for s in batch]
    payload = json.dumps(fields, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def _to_bytes(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(array), allow_pickle=False)
    return buf.getvalue()


def _from_bytes(blob: bytes) -> np.ndarray:
    return np.load(io.BytesIO(blob), allow_pickle=False)


def _diagnostics_bytes(diagnostics: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in diagnostics.items()})
    return buf.getvalue()


def _diagnostics_from(blob: bytes) -> dict:
    with np.load(io.BytesIO(blob), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


class Store(lab_store.Store):
    """The theory side's view of the results store at ``path``: the ``runs`` table.

    ``readonly=True`` for reading (``results``, ``report``, figures), the default for writing
    (``sweep``, ``demo``): ``lab.store.Store`` says what each opens and refuses. Reads and
    writes are safe across processes (WAL); writes happen only in ``add_task`` and
    ``claim``/``release``.
    """

    SCHEMA = _SCHEMA
    REQUIRED = TABLES

    def __init__(self, path: str | Path = DEFAULT_PATH, readonly: bool = False):
        super().__init__(path, readonly)

    # -- writing ----------------------------------------------------------------------------

    def add_task(self, records: Iterable[RunRecord]) -> None:
        """Write every seed of one task atomically (all rows or none), and drop its claim.

        A write the machine refuses (a full disk, a file-size limit) rolls the task back and
        raises ``faults.WriteFailed``; every task committed before it stays whole. Writing a
        task again replaces its rows (``UNIQUE (config_hash, seed)``), never duplicates them.
        """
        rows = [self._row(r) for r in records]
        with self.transaction("every task committed before it is kept") as db:
            forget_claims(db, {r[0] for r in rows})
            db.executemany(
                "INSERT OR REPLACE INTO runs (config_hash, seed, sweep, label, family, "
                "mdp_params, agent_config, agent, mode, n_states, feature_dim, action_dim, "
                "horizon, n_episodes, v_star, gap_bound, final_regret, seconds, "
                "package_version, finished_at, regret, diagnostics) "
                "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)", rows)

    @staticmethod
    def _row(r: RunRecord) -> tuple:
        return (r.config_hash, int(r.seed), r.sweep, r.label, r.family,
                json.dumps(r.mdp_params, sort_keys=True), json.dumps(r.agent_config, sort_keys=True),
                r.agent_config["agent"], r.agent_config["mode"], r.n_states, r.feature_dim,
                r.action_dim, r.horizon, r.n_episodes, r.v_star, r.gap_bound,
                float(np.sum(r.regret)), r.seconds, r.package_version, time.time(),
                _to_bytes(np.asarray(r.regret, dtype=np.float64)), _diagnostics_bytes(r.diagnostics))

    # -- reading ----------------------------------------------------------------------------

    def finished(self) -> set[tuple[str, int]]:
        """Every stored (config_hash, seed)."""
        if not self.has_tables:
            return set()
        return set(self.db.execute("SELECT config_hash, seed FROM runs").fetchall())

    def runs(self, sweep: str | None = None, diagnostics: bool = True,
             **where: Any) -> list[RunRecord]:
        """Stored runs, optionally filtered by sweep and by column equality (``agent=...``).

        ``diagnostics=False`` leaves every run's diagnostic arrays unread (``diagnostics`` is
        then None): they are most of a store's bytes (the per-episode kappa, J, t* of every
        step), and what reads only the regret (``lmclsvi report``) need not decode them.
        """
        clauses, args = [], []
        if sweep is not None:
            clauses.append("sweep = ?")
            args.append(sweep)
        for column, value in where.items():
            if column not in ("family", "agent", "label", "mode", "config_hash", "seed"):
                raise StoreError(f"cannot filter runs by {column!r}")
            clauses.append(f"{column} = ?")
            args.append(value)
        if not self.has_tables:
            return []
        sql = ("SELECT config_hash, seed, sweep, label, family, mdp_params, agent_config, n_states, "
               "feature_dim, action_dim, horizon, n_episodes, v_star, gap_bound, seconds, "
               "package_version, regret, " + ("diagnostics" if diagnostics else "NULL") +
               " FROM runs")
        if clauses:
            sql += " WHERE " + " AND ".join(clauses)
        sql += " ORDER BY id"
        out = []
        for row in self.db.execute(sql, args):
            (h, seed, sw, label, family, mdp, agent, S, d, m, H, K, v, gap, secs, ver,
             regret, diag) = row
            out.append(RunRecord(h, seed, sw, label, family, json.loads(mdp), json.loads(agent),
                                 S, d, m, H, K, v, gap, secs, ver, _from_bytes(regret),
                                 None if diag is None else _diagnostics_from(diag)))
        return out

    def summary(self) -> list[tuple]:
        """(sweep, label, family, agent, n runs, K) grouped, for ``results ls``."""
        if not self.has_tables:
            return []
        return self.db.execute(
            "SELECT sweep, label, family, agent, COUNT(*), MAX(n_episodes), SUM(seconds) FROM runs "
            "GROUP BY sweep, label, family, agent ORDER BY sweep, label").fetchall()

"""The results store: one embedded SQLite file (stdlib ``sqlite3``, WAL), one row per run.

A *run* is one (MDP, agent config, K) setting with one seed. Rows of a task (all its seeds,
vmapped together) are written in one transaction when the task finishes, so a killed sweep
loses only the tasks in flight and a resumed one skips every finished (config hash, seed).

The file carries a ``meta`` table with ``schema_version``; a file that is not a store, or a
store of another schema version, is refused with one line and never written to
(``check_file``). Read commands open it so that no file is created or changed; write commands
go through ``open_for_writing``, as the deep-RL side's ``pets_*`` tables (``pets.store``) in
the same file do. A ``claims`` row per task being run lets two sweeps on one store split the
work (``Store.claim``).
Per-episode arrays are stored as ``.npy`` bytes (exact float64, bit for bit).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import socket
import sqlite3
import tempfile
import time
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, NamedTuple

import numpy as np

from lab.faults import write_failure
from lab.validation import InputError

SCHEMA_VERSION = 1
DEFAULT_PATH = Path("results") / "lmclsvi.sqlite"
_SQLITE_HEADER = b"SQLite format 3\x00"

_META = "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)"
# The tables of this side; the deep-RL side's are named pets_* (pets.store).
_TABLES = ("meta", "runs", "claims")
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
CREATE TABLE IF NOT EXISTS claims (
    config_hash TEXT PRIMARY KEY,
    host TEXT NOT NULL,
    pid INTEGER NOT NULL,
    claimed_at REAL NOT NULL
);
"""


class StoreError(InputError):
    """The path is not a usable store (wrong file, other schema); nothing was written."""


class RunRecord(NamedTuple):
    """One stored run. ``regret`` (K,), ``diagnostics`` name -> array; the rest as columns."""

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
    diagnostics: dict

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


def package_version() -> str:
    try:
        return metadata.version("lmclsvi")
    except metadata.PackageNotFoundError:   # pragma: no cover - running from a source tree
        return "0+unknown"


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


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this host (signal 0 checks without signalling)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:            # it exists, under another user
        return True
    return True


def _readonly_connect(path: Path) -> sqlite3.Connection:
    """A connection that can neither write ``path`` nor create files next to it.

    ``mode=ro`` alone still creates the ``-wal`` / ``-shm`` files of a WAL database that no one
    has open, so when there is no ``-wal`` file (no writer, nothing uncheckpointed) the file is
    opened ``immutable``; when there is one, a writer may be active and ``mode=ro`` reads its
    committed transactions through the files that already exist.
    """
    wal = path.with_name(path.name + "-wal")
    flag = "mode=ro" if wal.exists() else "immutable=1"
    return sqlite3.connect(f"{path.absolute().as_uri()}?{flag}", uri=True, timeout=60.0)


def _writable_folder(path: Path) -> None:
    """The store's folder exists or can be made, and SQLite can create its ``-wal`` there."""
    ancestor = next(a for a in (path.absolute().parent, *path.absolute().parents) if a.exists())
    if not ancestor.is_dir():
        raise StoreError(f"cannot create a results store at {path}: {ancestor} is a file")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise StoreError(f"cannot write a results store at {path}: the folder {ancestor} is not "
                         f"writable")


def check_file(path: str | Path, writing: bool) -> bool:
    """Refuse, without changing any byte, a path that is not ours to read (or write).

    Reading needs an existing results store. Writing also accepts a path with no file yet (its
    folder writable). Ours means: an SQLite file whose ``meta`` table holds this
    ``schema_version`` and whose tables are all the store's (``runs``, ``claims``) or the
    deep-RL side's (``pets_*``). A zero-byte file, another application's SQLite file, a text
    file, a folder are refused with one line saying which. Returns whether the file exists.
    """
    path = Path(path)
    if not path.exists():
        if not writing:
            raise StoreError(f"no results store at {path}")
        _writable_folder(path)
        return False
    if path.is_dir():
        raise StoreError(f"{path} is a directory, not a results store")
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(_SQLITE_HEADER))
    except OSError as err:
        raise StoreError(f"cannot read {path}: {err.strerror}") from None
    if not head:
        raise StoreError(f"{path} is an empty file, not a results store; refusing to touch it "
                         f"(remove it, or name a path that does not exist yet)")
    if head != _SQLITE_HEADER:
        raise StoreError(f"{path} is not a results store (not an SQLite file); refusing to "
                         f"touch it")
    try:
        db = _readonly_connect(path)
    except sqlite3.Error as err:
        raise StoreError(f"cannot open {path} ({err})") from None
    try:
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if "meta" not in tables:
            raise StoreError(f"{path} is an SQLite file but not a results store (tables: "
                             f"{', '.join(sorted(tables)) or 'none'}; no meta table); refusing "
                             f"to touch it")
        row = db.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        found = row[0] if row else "none"
        if found != str(SCHEMA_VERSION):
            raise StoreError(f"{path} has store schema version {found}, this lmclsvi reads "
                             f"version {SCHEMA_VERSION}; refusing to touch it")
        foreign = sorted(t for t in tables - set(_TABLES) if not t.startswith("pets_"))
        if foreign:
            raise StoreError(f"{path} is an SQLite file but not a results store (foreign "
                             f"tables: {', '.join(foreign)}); refusing to touch it")
    except sqlite3.Error as err:
        # Reading a WAL store maps its -shm file, which a full disk can refuse.
        raise (write_failure(path, err, "nothing in it was changed")
               or StoreError(f"{path} is not a results store ({err})")) from None
    finally:
        db.close()
    if writing and not os.access(path, os.W_OK):
        raise StoreError(f"cannot write {path}: the file is read-only")
    if writing:
        _writable_folder(path)
    return True


def _init_meta(db: sqlite3.Connection) -> None:
    """Write ``meta`` (schema version, creation time) in one transaction; idempotent."""
    db.execute("BEGIN IMMEDIATE")
    db.execute(_META)
    db.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
    db.execute("INSERT OR IGNORE INTO meta VALUES ('created_at', ?)", (repr(time.time()),))
    db.execute("COMMIT")


def _create(path: Path) -> None:
    """Make a new store at ``path`` that no other process can ever see half made.

    ``sqlite3.connect`` creates a zero-byte file, and the header and the ``meta`` table come in
    later writes; a second process opening the path in between (two sweeps started together on
    a new store) would find an empty file or one with no ``meta`` table, and ``check_file``
    rightly refuses both. So the store is built under a temporary name in the same folder and
    hard-linked into place: ``os.link`` fails if ``path`` exists, so of several processes
    creating one store exactly one file wins and the others open it. Where the file system has
    no hard links, ``os.replace`` is the fallback (a lost race there replaces a store that
    is a few milliseconds old and still holds no runs).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".new")
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        db = sqlite3.connect(str(tmp), timeout=60.0, isolation_level=None)
        try:
            # meta first, in rollback-journal mode: its pages are in the file when COMMIT
            # returns, and a write the disk refuses raises here. (In WAL mode they would
            # reach the file only when close() folds the WAL in, which reports no error: a
            # full disk then left a zero-byte store that every later command refuses.)
            _init_meta(db)
            mode = db.execute("PRAGMA journal_mode=WAL").fetchone()[0]  # kept in the header
        finally:
            db.close()
        with open(tmp, "rb") as fh:
            whole = fh.read(len(_SQLITE_HEADER)) == _SQLITE_HEADER
        if mode != "wal" or not whole:
            raise StoreError(f"cannot create a results store at {path}: the new file did not "
                             f"take (journal mode {mode!r}); no store was created")
        try:
            os.link(tmp, path)
        except FileExistsError:
            pass                                    # another process created it first
        except OSError:
            if not path.exists():
                os.replace(tmp, path)
    except (sqlite3.Error, OSError) as err:
        raise (write_failure(path, err, "no store was created")
               or StoreError(f"cannot create a results store at {path}: "
                             f"{getattr(err, 'strerror', None) or err}")) from None
    finally:
        for leftover in (tmp, *(tmp.with_name(tmp.name + x) for x in ("-wal", "-shm", "-journal"))):
            leftover.unlink(missing_ok=True)


def open_for_writing(path: str | Path) -> sqlite3.Connection:
    """``check_file(path, writing=True)``, then a WAL connection with ``meta`` in place; a
    path with no file yet gets a new store made atomically (``_create``).

    The one way any side (this store, ``pets.store``) opens the results file for writing, so
    both refuse the same files and both mark the file as a store.
    """
    path = Path(path)
    if not check_file(path, writing=True):
        _create(path)
    db = sqlite3.connect(str(path), timeout=60.0, isolation_level=None)
    try:
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=NORMAL")
        _init_meta(db)
    except sqlite3.Error as err:
        db.close()
        raise (write_failure(path, err, "nothing in it was changed")
               or StoreError(f"cannot write {path} ({err})")) from None
    return db


def open_for_reading(path: str | Path) -> sqlite3.Connection:
    """``check_file(path, writing=False)``, then a connection that creates or changes no file
    (for the readers of either side: reports, figures), reading one snapshot."""
    check_file(path, writing=False)
    try:
        db = _readonly_connect(Path(path))
        # One read transaction for the connection's life: every query of a command (a
        # report's, a figure's) sees the same snapshot, whole tasks or none, however many
        # tasks a sweep commits meanwhile (WAL readers never block the writer).
        db.isolation_level = None
        db.execute("BEGIN")
        return db
    except sqlite3.Error as err:
        raise StoreError(f"cannot open {path} ({err})") from None


_CLAIMS = """CREATE TABLE IF NOT EXISTS claims (
    config_hash TEXT PRIMARY KEY,
    host TEXT NOT NULL,
    pid INTEGER NOT NULL,
    claimed_at REAL NOT NULL
)"""


def claim_keys(db: sqlite3.Connection, keys: list[str]) -> list[str]:
    """Claim the keys no live process has claimed; return those now ours (in ``keys`` order).

    ``db`` is a connection in autocommit mode (``isolation_level=None``) to a store. Two
    sweep processes on one store split its work this way instead of both running all of it:
    the theory side claims tasks by config hash, the deep side (``pets.store``) runs by run
    id. A claim is (host, pid); one whose process is gone (killed, even with kill -9) is
    stale and taken over, so a resumed sweep is never blocked. Claims across hosts are not
    checked for liveness: SQLite's WAL needs every process on one host anyway (the Ray
    executor's workers never touch the store; only the driver does).
    """
    me = (socket.gethostname(), os.getpid())
    db.execute(_CLAIMS)
    db.execute("BEGIN IMMEDIATE")
    try:
        for h, host, pid in db.execute("SELECT config_hash, host, pid FROM claims").fetchall():
            if host == me[0] and not _alive(pid):
                db.execute("DELETE FROM claims WHERE config_hash = ?", (h,))
        db.executemany("INSERT OR IGNORE INTO claims VALUES (?, ?, ?, ?)",
                       [(h, *me, time.time()) for h in keys])
        ours = {r[0] for r in db.execute(
            "SELECT config_hash FROM claims WHERE host = ? AND pid = ?", me)}
        db.execute("COMMIT")
    except BaseException:
        _rollback(db)
        raise
    return [h for h in keys if h in ours]


def _rollback(db: sqlite3.Connection) -> None:
    """ROLLBACK if a transaction is still open: after a failed COMMIT (a full disk) SQLite
    may have rolled back itself, and a second ROLLBACK would hide the first error."""
    if db.in_transaction:
        try:
            db.execute("ROLLBACK")
        except sqlite3.Error:
            pass


def release_keys(db: sqlite3.Connection, keys: Iterable[str] | None = None) -> None:
    """Drop this process's claims: of ``keys``, or all of them (autocommit ``db``)."""
    me = (socket.gethostname(), os.getpid())
    if not db.execute("SELECT 1 FROM sqlite_master WHERE name = 'claims'").fetchone():
        return                             # never made (its creation failed): nothing claimed
    if keys is None:
        db.execute("DELETE FROM claims WHERE host = ? AND pid = ?", me)
    else:
        db.executemany("DELETE FROM claims WHERE config_hash = ? AND host = ? AND pid = ?",
                       [(k, *me) for k in keys])


class Store:
    """The SQLite results store at ``path``.

    ``create=True`` (writing: ``sweep``, ``demo``): the file is created if absent; an existing
    file must be a store (``check_file``). ``create=False`` (reading: ``results``, ``report``,
    figures): the file must be a store, and it is opened so that no file is created or
    changed. Use as a context manager or call ``close``. Reads and writes are safe across
    processes (WAL); writes happen only in ``add_task`` and ``claim``/``release``.
    """

    def __init__(self, path: str | Path = DEFAULT_PATH, create: bool = True):
        self.path = Path(path)
        self.readonly = not create
        if self.readonly:
            self._db = open_for_reading(self.path)     # autocommit off: one snapshot
        else:
            self._db = open_for_writing(self.path)
            try:
                self._db.executescript(_SCHEMA)
            except sqlite3.Error as err:
                self._db.close()
                raise (write_failure(self.path, err, "nothing in it was changed")
                       or StoreError(f"cannot write {self.path} ({err})")) from None
        tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        self._has_runs = "runs" in tables      # a file the deep-RL side made holds no runs yet

    def close(self) -> None:
        self._db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- writing ----------------------------------------------------------------------------

    def _writing(self) -> None:
        if self.readonly:
            raise StoreError(f"{self.path} was opened read-only")

    def add_task(self, records: Iterable[RunRecord]) -> None:
        """Write every seed of one task atomically (all rows or none), and drop its claim.

        A write the machine refuses (a full disk, a file-size limit) rolls the task back and
        raises ``faults.WriteFailed``; every task committed before it stays whole. Writing a
        task again replaces its rows (``UNIQUE (config_hash, seed)``), never duplicates them.
        """
        self._writing()
        rows = [self._row(r) for r in records]
        try:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.execute("DELETE FROM claims WHERE config_hash IN (%s)"
                                 % ",".join("?" * len({r[0] for r in rows})),
                                 sorted({r[0] for r in rows}))
                self._db.executemany(
                    "INSERT OR REPLACE INTO runs (config_hash, seed, sweep, label, family, "
                    "mdp_params, agent_config, agent, mode, n_states, feature_dim, action_dim, "
                    "horizon, n_episodes, v_star, gap_bound, final_regret, seconds, "
                    "package_version, finished_at, regret, diagnostics) "
                    "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)", rows)
                self._db.execute("COMMIT")
            except BaseException:
                _rollback(self._db)
                raise
        except sqlite3.Error as err:
            raise (write_failure(self.path, err, "every task committed before it is kept")
                   or err) from None

    @staticmethod
    def _row(r: RunRecord) -> tuple:
        return (r.config_hash, int(r.seed), r.sweep, r.label, r.family,
                json.dumps(r.mdp_params, sort_keys=True), json.dumps(r.agent_config, sort_keys=True),
                r.agent_config["agent"], r.agent_config["mode"], r.n_states, r.feature_dim,
                r.action_dim, r.horizon, r.n_episodes, r.v_star, r.gap_bound,
                float(np.sum(r.regret)), r.seconds, r.package_version, time.time(),
                _to_bytes(np.asarray(r.regret, dtype=np.float64)), _diagnostics_bytes(r.diagnostics))

    def claim(self, config_hashes: Iterable[str]) -> list[str]:
        """Claim the tasks no live process has claimed; return the hashes now ours
        (``claim_keys``)."""
        self._writing()
        try:
            return claim_keys(self._db, list(config_hashes))
        except sqlite3.Error as err:
            raise (write_failure(self.path, err, "no task was started") or err) from None

    def release(self) -> None:
        """Drop every claim of this process (its unfinished tasks go back to the pool). On a
        disk that refuses the write, the claims stay and lapse when this process exits
        (``claim_keys`` takes over claims of dead processes)."""
        if not self.readonly:
            try:
                release_keys(self._db)
            except sqlite3.Error as err:
                if write_failure(self.path, err, "") is None:
                    raise

    # -- reading ----------------------------------------------------------------------------

    def finished(self) -> set[tuple[str, int]]:
        """Every stored (config_hash, seed)."""
        if not self._has_runs:
            return set()
        return set(self._db.execute("SELECT config_hash, seed FROM runs").fetchall())

    def runs(self, sweep: str | None = None, **where: Any) -> list[RunRecord]:
        """Stored runs, optionally filtered by sweep and by column equality (``agent=...``)."""
        clauses, args = [], []
        if sweep is not None:
            clauses.append("sweep = ?")
            args.append(sweep)
        for column, value in where.items():
            if column not in ("family", "agent", "label", "mode", "config_hash", "seed"):
                raise StoreError(f"cannot filter runs by {column!r}")
            clauses.append(f"{column} = ?")
            args.append(value)
        if not self._has_runs:
            return []
        sql = ("SELECT config_hash, seed, sweep, label, family, mdp_params, agent_config, n_states, "
               "feature_dim, action_dim, horizon, n_episodes, v_star, gap_bound, seconds, "
               "package_version, regret, diagnostics FROM runs")
        if clauses:
            sql += " WHERE " + " AND ".join(clauses)
        sql += " ORDER BY id"
        out = []
        for row in self._db.execute(sql, args):
            (h, seed, sw, label, family, mdp, agent, S, d, m, H, K, v, gap, secs, ver,
             regret, diag) = row
            out.append(RunRecord(h, seed, sw, label, family, json.loads(mdp), json.loads(agent),
                                 S, d, m, H, K, v, gap, secs, ver, _from_bytes(regret),
                                 _diagnostics_from(diag)))
        return out

    def summary(self) -> list[tuple]:
        """(sweep, label, family, agent, n runs, K) grouped, for ``results ls``."""
        if not self._has_runs:
            return []
        return self._db.execute(
            "SELECT sweep, label, family, agent, COUNT(*), MAX(n_episodes), SUM(seconds) FROM runs "
            "GROUP BY sweep, label, family, agent ORDER BY sweep, label").fetchall()

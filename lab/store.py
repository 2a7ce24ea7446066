"""The results file: one embedded SQLite file (stdlib ``sqlite3``, WAL) that both sides share.

This is the file layer only: opening the file (``open_for_reading``, ``open_for_writing``),
its ``meta`` table with ``schema_version``, the refusal of a file that is not a store
(``check_file``), and the ``claims`` rows through which two sweep processes on one store
split the work (``claim_keys``). It never names a side's tables: each side declares the
tables it owns through the ``lmclsvi.tables`` entry-point group (``name = "pkg.mod:TABLES"``,
a tuple of table names or ``fnmatch`` patterns), and that side's results module holds
their SQL.

A file that is not a store, a store of another schema version, or one holding tables no side
declares is refused with one line and never written to. Read commands open it so that no
file is created or changed; write commands go through ``open_for_writing``.
"""

from __future__ import annotations

import contextlib
import fnmatch
import functools
import os
import socket
import sqlite3
import tempfile
import time
from importlib import metadata
from pathlib import Path
from typing import Iterable

from lab.faults import write_failure
from lab.validation import InputError

SCHEMA_VERSION = 1
DEFAULT_PATH = Path("results") / "lmclsvi.sqlite"
# Entry-point group through which each side declares the tables it owns in the file.
TABLES_GROUP = "lmclsvi.tables"
_SQLITE_HEADER = b"SQLite format 3\x00"

_META = "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)"
# The file layer's own tables.
_OWN_TABLES = ("meta", "claims")


class StoreError(InputError):
    """The path is not a usable store (wrong file, other schema); nothing was written."""




def package_version() -> str:
    try:
        return metadata.version("lmclsvi")
    except metadata.PackageNotFoundError:   # pragma: no cover - running from a source tree
        return "0+unknown"




@functools.cache
def _declared_tables() -> tuple[str, ...]:
    """The file layer's tables and every side's (``TABLES_GROUP``): names or patterns."""
    patterns = list(_OWN_TABLES)
    for entry in metadata.entry_points(group=TABLES_GROUP):
        patterns.extend(entry.load())
    return tuple(patterns)


def _foreign(tables: set[str]) -> list[str]:
    """The tables of ``tables`` that no side declares, sorted."""
    patterns = _declared_tables()
    return sorted(t for t in tables if not any(fnmatch.fnmatchcase(t, p) for p in patterns))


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
    ``schema_version`` and whose tables are all declared (the file layer's ``meta`` and
    ``claims``, and those of ``TABLES_GROUP``). A zero-byte file, another application's SQLite file, a text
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
        foreign = _foreign(tables)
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

    The one way any side opens the results file for writing, so every side refuses the same
    files and marks the file as a store.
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
    the theory side claims tasks by config hash, the deep side runs by run id. A claim is
    (host, pid); one whose process is gone (killed, even with kill -9) is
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
        rollback(db)
        raise
    return [h for h in keys if h in ours]


def rollback(db: sqlite3.Connection) -> None:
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


def create_claims(db: sqlite3.Connection) -> None:
    """The ``claims`` table, if it is not there yet (in the caller's transaction, if any)."""
    db.execute(_CLAIMS)


def forget_claims(db: sqlite3.Connection, keys: Iterable[str]) -> None:
    """Drop the claims of ``keys``, whoever holds them: the work they named is stored (run
    inside the transaction that stores it)."""
    keys = sorted(set(keys))
    db.execute("DELETE FROM claims WHERE config_hash IN (%s)" % ",".join("?" * len(keys)), keys)


class Store:
    """A connection to the results store at ``path``: the base of each side's ``Store``, which
    adds its tables' SQL (``SCHEMA``, the reads and writes).

    ``readonly=True`` (``results``, ``report``, figures, dry runs): the file must be a store;
    it is opened so that no file is created or changed (``open_for_reading``: one snapshot).
    ``readonly=False`` (sweeps, ``demo``, ``train``): created if absent, an existing file must
    be a store (``open_for_writing``), and the side's ``SCHEMA`` and the ``claims`` table are
    made. ``has_tables``: every table of ``REQUIRED`` is there (a file the other side made
    holds none of this side's rows yet). A context manager, or call ``close``.
    """

    SCHEMA = ""                      # the side's CREATE statements
    REQUIRED: tuple[str, ...] = ()   # tables a reader needs to find any of its rows

    def __init__(self, path: str | Path = DEFAULT_PATH, readonly: bool = False):
        self.path = Path(path)
        self.readonly = readonly
        if readonly:
            self.db = open_for_reading(self.path)
        else:
            self.db = open_for_writing(self.path)          # autocommit
            try:
                self.db.executescript(self.SCHEMA)
                create_claims(self.db)
            except sqlite3.Error as err:
                self.db.close()
                raise (write_failure(self.path, err, "nothing in it was changed")
                       or StoreError(f"cannot write {self.path} ({err})")) from None
        tables = {r[0] for r in self.db.execute(
            "SELECT name FROM sqlite_master WHERE type='table'")}
        self.has_tables = set(self.REQUIRED) <= tables

    def close(self) -> None:
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _writing(self) -> None:
        if self.readonly:
            raise StoreError(f"{self.path} was opened read-only")

    @contextlib.contextmanager
    def transaction(self, kept: str):
        """One write transaction (``BEGIN IMMEDIATE`` ... ``COMMIT``; the connection is in
        autocommit mode otherwise): all of it or, on any error, none. A write the machine
        refuses (a full disk, a file-size limit) raises ``faults.WriteFailed`` saying
        ``kept`` (what stays: e.g. "every task committed before it is kept")."""
        self._writing()
        try:
            self.db.execute("BEGIN IMMEDIATE")
            try:
                yield self.db
                self.db.execute("COMMIT")
            except BaseException:
                rollback(self.db)
                raise
        except sqlite3.Error as err:
            raise (write_failure(self.path, err, kept) or err) from None

    def claim(self, keys: Iterable[str]) -> list[str]:
        """Claim the work (task hashes, run ids) no live process has claimed; return the keys
        now ours (``claim_keys``). A refused write: ``faults.WriteFailed``, nothing started."""
        self._writing()
        try:
            return claim_keys(self.db, list(keys))
        except sqlite3.Error as err:
            raise (write_failure(self.path, err, "nothing was started") or err) from None

    def release(self, keys: Iterable[str] | None = None) -> None:
        """Drop this process's claims of ``keys`` (all of them when None): their unfinished
        work goes back to the pool. On a disk that refuses the write the claims stay, and
        lapse when this process exits (``claim_keys`` takes over a dead process's claims)."""
        if self.readonly:
            return
        try:
            release_keys(self.db, keys)
        except sqlite3.Error as err:
            if write_failure(self.path, err, "") is None:
                raise

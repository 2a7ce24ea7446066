"""Faults that come from the machine, not from the input: signals and writes that fail.

Both command lines (``lmclsvi``, ``python -m pets``) and every side's writers use this one
module, so that a Ctrl-C, a batch scheduler's SIGTERM and a full disk read the same wherever
they land.

Interrupts. ``with trap_signals():`` (each command line's ``main``) makes SIGTERM behave
as Ctrl-C does: either raises ``Interrupted`` (a ``KeyboardInterrupt``) in the main thread,
so each command's ``except KeyboardInterrupt`` says in one line what was kept, and
``exit_status`` gives 128 + the signal's number (130 for SIGINT, 143 for SIGTERM). From the
first signal on, a second SIGINT or SIGTERM ends the process at once (``os._exit``): what is
left is what kill -9 leaves, which the store (one transaction per task or interval) and the
checkpoints (written under a temporary name, then renamed) are built to survive. A handler's
exception can be swallowed: a signal that lands while Python runs a finalizer or a garbage-
collection callback (JAX registers one) raises where Python only reports the exception to
``sys.unraisablehook``. So the first signal is also remembered, ``raise_pending()``, which the
loops call between units of work (an executor's results, a training step), raises it again, and
the hook stays silent about a swallowed ``Interrupted`` (no "Exception ignored" traceback in
the middle of the one-line message). SIGXFSZ is
ignored, so that a write past a file-size limit (``ulimit -f``) fails with EFBIG and is
reported like a full disk instead of killing the process without a word.

Writes. ``write_failure(path, err, kept)`` turns the error of a write that the machine
refused (ENOSPC: the disk is full; EDQUOT: a quota; EFBIG: the file-size limit; SQLite's
SQLITE_FULL and its write I/O errors, which is how SQLite reports the first three) into a
``WriteFailed``: one line naming the path, the cause and what was kept. The command lines
print it as ``error: ...`` with exit status 1, not 2: the input was fine, the machine ran out
(status 2 means "change what you typed"; here the same command succeeds once space is free).

Sizes. ``machine_memory()`` and ``human_bytes()`` serve the checks that refuse, up front, a
budget the machine cannot hold (``lmclsvi.runner.check_memory``, ``lmclsvi.sweep.check_budget``,
``pets.replay.check_memory``).
"""
from __future__ import annotations

import contextlib
import errno
import os
import signal
import sys
import threading
from pathlib import Path

__all__ = ["Interrupted", "WriteFailed", "trap_signals", "raise_pending", "exit_status",
           "write_failure", "machine_memory", "human_bytes"]

class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` says which (``exit_status``: 128 + it)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class WriteFailed(Exception):
    """A write the machine refused (disk full, quota, file-size limit, I/O error): one line
    naming the path and what was kept; exit status 1."""


def exit_status(err: BaseException) -> int:
    """130 for Ctrl-C (a bare ``KeyboardInterrupt`` too), 143 for SIGTERM."""
    return 128 + getattr(err, "signum", signal.SIGINT)


def _second(signum, frame):
    print(f"{signal.Signals(signum).name} again: exiting now", file=sys.stderr, flush=True)
    os._exit(128 + signum)


# The first signal's number while ``trap_signals`` is active (see the module docstring).
_pending: int | None = None


def _first(signum, frame):
    global _pending
    _pending = signum
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _second)
    raise Interrupted(signum)


def raise_pending() -> None:
    """Raise ``Interrupted`` if a trapped signal arrived (its handler's own exception may have
    been swallowed by a finalizer); a no-op otherwise. Cheap: call it between units of work."""
    if _pending is not None:
        raise Interrupted(_pending)


def _quiet_about_interrupts(previous):
    """A ``sys.unraisablehook`` that drops a swallowed ``Interrupted`` (``raise_pending`` raises
    it again) and passes everything else to ``previous``."""
    def hook(unraisable):
        if not isinstance(unraisable.exc_value, Interrupted):
            previous(unraisable)
    return hook


@contextlib.contextmanager
def trap_signals():
    """While inside, the handlers described in the module docstring; the previous ones are
    restored on the way out (a test calling ``main`` in-process keeps pytest's). Main thread
    only: elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    wanted = {signal.SIGINT: _first, signal.SIGTERM: _first}
    if hasattr(signal, "SIGXFSZ"):
        wanted[signal.SIGXFSZ] = signal.SIG_IGN
    global _pending
    _pending = None
    before = {s: signal.signal(s, h) for s, h in wanted.items()}
    hook, sys.unraisablehook = sys.unraisablehook, _quiet_about_interrupts(sys.unraisablehook)
    try:
        yield
    finally:
        for s, h in before.items():
            signal.signal(s, h)
        sys.unraisablehook = hook
        _pending = None


def _file_size_limit() -> int | None:
    try:
        import resource
    except ImportError:                    # pragma: no cover - not on POSIX
        return None
    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    return None if soft == resource.RLIM_INFINITY else soft


def _cause(path: Path, err: BaseException) -> str | None:
    """Why a write to ``path`` failed, in words, if the machine refused it; None otherwise."""
    import sqlite3

    code = getattr(err, "errno", None)
    if isinstance(err, sqlite3.Error):
        name = getattr(err, "sqlite_errorname", "") or ""
        if name == "SQLITE_FULL":
            code = errno.ENOSPC
        elif name.startswith("SQLITE_IOERR"):
            # SQLite maps ENOSPC to SQLITE_FULL and every other failed write (EFBIG, EDQUOT,
            # EIO) to an I/O error; the file-size limit is the one of those we can see.
            limit = _file_size_limit()
            if limit is not None:
                return (f"the file-size limit (ulimit -f, {limit:,} bytes) is reached "
                        f"({name})")
            return f"the disk refused the write ({name}: an I/O error, a quota or a full disk)"
        else:
            return None
    if code == errno.ENOSPC:
        return "the disk is full (ENOSPC)"
    if code == errno.EDQUOT:
        return "the disk quota is exceeded (EDQUOT)"
    if code == errno.EFBIG:
        limit = _file_size_limit()
        return ("the file-size limit " + (f"(ulimit -f, {limit:,} bytes) " if limit else "")
                + "is reached (EFBIG)")
    if code == errno.EIO:
        return "the disk reported an I/O error (EIO)"
    return None


def write_failure(path: str | Path, err: BaseException, kept: str) -> WriteFailed | None:
    """The ``WriteFailed`` for ``err`` raised by a write to ``path`` ("cannot write PATH:
    CAUSE; KEPT"), or None when ``err`` is not the machine refusing a write (the caller
    then handles it as before)."""
    cause = _cause(Path(path), err)
    if cause is None:
        return None
    return WriteFailed(f"cannot write {path}: {cause}; {kept}")


def machine_memory() -> int | None:
    """Physical memory of this machine in bytes (None where the OS does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not on POSIX
        return None


def human_bytes(n: float) -> str:
    """1234567 -> '1.23 MB' (powers of 1000)."""
    for unit in ("bytes", "KB", "MB", "GB", "TB"):
        if n < 1000:
            return f"{n:,.0f} {unit}" if unit == "bytes" else f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"

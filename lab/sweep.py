"""The sweep-running skeleton both sides share: where and how a sweep runs (``SweepSettings``),
which sweep a command names (``load_sweep``), and the claims that let two sweep processes on
one store split the work (``run_claimed``).

A side's sweep kind (``lmclsvi.sweep``, ``pets.sweep``) says what is left to do in a store
(resume: every finished unit is skipped) and how a unit runs; both run on ``lab.executor``'s
executors, and both ``run_sweep``s take the store as ``StoreArg``: its path, or a store of the
side's kind already open for writing.
"""
from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path
from typing import Callable, Iterator, Mapping, Optional, TypeVar, Union

from lab.store import DEFAULT_PATH
from lab.validation import ConfigError, UsageError

__all__ = ["SweepSettings", "load_sweep", "run_claimed", "opened", "StoreArg"]

S = TypeVar("S")
# What a side's ``run_sweep`` takes: the store's path, or that side's store open for writing.
StoreArg = Union[str, Path, object]


@dataclasses.dataclass(frozen=True)
class SweepSettings:
    """Where and how a sweep command runs (its options are generated from these fields; a
    side's subclass documents them for its command).

    Attributes:
        store: the SQLite results store (created if absent; an existing file must be a store).
        executor: "local" (processes on this machine) or "ray" (a Ray cluster).
        address: Ray cluster address (``ray start --head`` prints it), for executor "ray"
            only; none: start a local Ray instance.
        workers: parallel units of work (integer >= 1): processes, or Ray CPUs when starting
            Ray locally.
    """

    store: str = str(DEFAULT_PATH)
    executor: str = "local"
    address: Optional[str] = None
    workers: int = 1

    def __post_init__(self):
        from lab.executor import check_executor
        if not isinstance(self.store, str) or not self.store or "\0" in self.store:
            raise ConfigError(f"store must be a file path, got {self.store!r}")
        check_executor(self.executor, self.workers, self.address)


def load_sweep(spec: str, presets: Mapping, preset: Callable, load_path: Callable):
    """The sweep ``spec`` names: ``preset(spec)`` for a name of ``presets``, else the sweep
    file at path ``spec`` (``load_path``); one line naming the presets for neither."""
    if spec in presets:
        return preset(spec)
    if not Path(spec).is_file():
        raise UsageError(f"no preset or sweep file {spec!r} (presets: {', '.join(presets)})")
    return load_path(spec)


@contextlib.contextmanager
def opened(store: StoreArg, open_store: Callable[[Path], S]) -> Iterator[S]:
    """``store`` itself when it is an open store, else ``open_store(path)``, closed after."""
    if not isinstance(store, (str, Path)):
        yield store
        return
    made = open_store(Path(store))
    try:
        yield made
    finally:
        made.close()


def run_claimed(store, todo: dict, run: Callable[[dict], None]) -> dict:
    """Claim the keys of ``todo`` (key -> unit of work) that no live process has claimed
    (``store.claim``), ``run`` the units now ours (key -> unit, in ``todo``'s order), and
    release every claim of this process on the way out, done or not (``store.release``): a
    unit another sweep process holds is left to it, and a killed process's claims lapse.
    Returns the units run."""
    ours = set(store.claim(list(todo)))
    mine = {key: unit for key, unit in todo.items() if key in ours}
    try:
        run(mine)
    finally:
        store.release()
    return mine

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
import sys
from pathlib import Path
from typing import Callable, Iterator, Mapping, Optional, TypeVar, Union

from lab import faults
from lab.store import DEFAULT_PATH
from lab.validation import ConfigError, HelpFormatter, UsageError, add_options, option_values

__all__ = ["SweepSettings", "load_sweep", "run_claimed", "opened", "StoreArg", "SweepCommand"]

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


class SweepCommand:
    """The skeleton of a sweep command (``lmclsvi sweep``, ``lmclsvi train-sweep``): a side
    subclasses it with its settings class, how it names sweeps and what each step does, and
    ``register`` adds the command; ``__call__(args, extra)`` is the command's handler.

    The order is the contract: the options, the whole sweep and the store are checked
    (``check``) before anything is printed and before the store is created or changed; a dry
    run (``--dry-run``) prints the plan and writes nothing; a run prints what it did
    (``run``); an interrupt (Ctrl-C, SIGTERM) and a refused write (a full disk) say what was
    kept (``kept``) and how to resume.
    """

    name = ""                          # the command's word
    settings_class: type = SweepSettings

    def load(self, spec: str):
        """The sweep ``spec`` names (a preset or a sweep file): ``load_sweep``'s answer."""
        raise NotImplementedError

    def check(self, sweep, settings, dry_run: bool):
        """Refuse all that can be refused, writing nothing; returns what ``dry_run`` and
        ``run`` need (what the store holds)."""
        raise NotImplementedError

    def dry_run(self, sweep, settings, state, args) -> None:
        """Print the plan (what is left and what it costs)."""
        raise NotImplementedError

    def run(self, sweep, settings, state, progress: bool) -> str:
        """Run what is left; returns the closing line."""
        raise NotImplementedError

    def kept(self, sweep, settings) -> str:
        """What a stopped sweep left in the store (read again: another process may write)."""
        raise NotImplementedError

    def register(self, sub, help: str, description: str, **parser_options):
        """Add the command to an argparse subparsers object: the sweep, the settings' options
        (generated from ``settings_class``), ``--dry-run`` and ``--no-progress``."""
        parser = sub.add_parser(self.name, help=help, description=description,
                                formatter_class=HelpFormatter, **parser_options)
        parser.add_argument("sweep", help="a preset name or a .toml sweep file")
        fields = add_options(parser, self.settings_class, title="where and how")
        parser.add_argument("--dry-run", action="store_true",
                            help="print the grid and what it will cost, run nothing, write "
                                 "nothing")
        parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
        parser.set_defaults(run=self, sweep_fields=fields)
        return parser

    def __call__(self, args, extra) -> int:
        if extra:
            raise UsageError(f"{self.name}: unexpected argument {extra[0]!r}")
        settings = self.settings_class(**option_values(args, args.sweep_fields))
        sweep = self.load(args.sweep)
        state = self.check(sweep, settings, args.dry_run)
        if args.dry_run:
            self.dry_run(sweep, settings, state, args)
            return 0
        try:
            done = self.run(sweep, settings, state, progress=not args.no_progress)
        except KeyboardInterrupt as err:           # Ctrl-C or SIGTERM (lab.faults)
            print(f"interrupted: {self.kept(sweep, settings)}; rerun the same command to "
                  f"resume", file=sys.stderr)
            return faults.exit_status(err)
        except faults.WriteFailed as err:
            raise faults.WriteFailed(f"{err} ({self.kept(sweep, settings)}); free space and "
                                     f"rerun the same command to resume") from None
        print(done)
        return 0

"""``lmclsvi train-sweep``: a deep-RL study (a TOML file or a preset) run into the store,
resumable, locally or on Ray (extra 'deep'; Ray: extra 'distributed').

    lmclsvi train-sweep FILE|PRESET --store S [--executor local|ray] [--address HOST:PORT]
                        [--workers N] [--dry-run]

``register(subparsers)`` adds it (entry point ``train-sweep`` of ``lmclsvi.commands``).
Errors are one line (``InputError``), exit 2; everything that can be refused (options, the
whole sweep file, the store, the stored runs' settings) is refused before any work and before
the store is created. ``--dry-run`` writes nothing.
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Optional

from lab import faults
from lab import sweep as sweep_settings
from lab.store import check_file
from lab.validation import ConfigError, HelpFormatter, UsageError, add_options, \
    integer, number, option_values

__all__ = ["register", "TrainSweepSettings", "load_sweep", "cmd_train_sweep"]


@dataclasses.dataclass(frozen=True)
class TrainSweepSettings(sweep_settings.SweepSettings):
    """Where and how ``lmclsvi train-sweep`` runs (its options are generated from these fields).

    Attributes:
        store: the SQLite results store (created if absent; an existing file must be a store);
            checkpoints go to the folder STORE-STEM-checkpoints beside it.
        executor: "local" (processes on this machine) or "ray" (a Ray cluster).
        address: Ray cluster address (``ray start --head`` prints it), for executor "ray"
            only; none: start a local Ray instance.
        workers: runs trained at once (integer >= 1): processes, or Ray CPUs when starting
            Ray locally.
        cpus_per_run: the CPUs each run asks Ray for (number > 0).
        gpus_per_run: the GPUs each run asks Ray for (number >= 0); none: 1 where the Ray
            cluster has GPUs, else 0.
        calibrate_steps: for --dry-run, learning steps of a short calibration run per setting
            whose speed the store does not hold (integer >= 0; 0: stored speeds only).
    """

    cpus_per_run: float = 1.0
    gpus_per_run: Optional[float] = None
    calibrate_steps: int = 200

    def __post_init__(self):
        super().__post_init__()
        number("", "cpus_per_run", self.cpus_per_run)
        if self.cpus_per_run <= 0:
            raise ConfigError(f"cpus_per_run must be a finite number > 0, got {self.cpus_per_run!r}")
        number("", "gpus_per_run", self.gpus_per_run, optional=True)
        if self.gpus_per_run is not None and self.gpus_per_run < 0:
            raise ConfigError(f"gpus_per_run must be a finite number >= 0 or none, got "
                              f"{self.gpus_per_run!r}")
        integer("", "calibrate_steps", self.calibrate_steps, 0, 100_000)


def register(sub) -> None:
    """Add ``train-sweep`` to an argparse subparsers object."""
    from .sweep_presets import PRESETS
    parser = sub.add_parser(
        "train-sweep", formatter_class=HelpFormatter, allow_abbrev=False,
        help="run a deep-RL study (TOML file or figure preset) into the store, resumably",
        description="Train every (env, agent, fields) x seeds run of a sweep into the SQLite "
                    "store, each checkpointed every checkpoint_every steps. Re-running the "
                    "same command resumes every unfinished run from its checkpoint and skips "
                    "finished ones, so a killed sweep (even kill -9) loses at most one "
                    "checkpoint interval per run in flight. Presets: "
                    + ", ".join(PRESETS) + " (pets/sweep_presets.py says what each runs). "
                    "The file format is in the README and in pets/sweepfile.py.")
    parser.add_argument("sweep", help="a preset name or a .toml sweep file")
    fields = add_options(parser, TrainSweepSettings, title="where and how")
    parser.add_argument("--dry-run", action="store_true",
                        help="print the grid and its projected wall time, run nothing, write "
                             "nothing")
    parser.add_argument("--no-progress", action="store_true")
    parser.set_defaults(run=cmd_train_sweep, train_sweep_fields=fields)


def load_sweep(spec: str):
    """The preset (``pets.sweep_presets.PRESETS``) or sweep file ``spec`` names."""
    from .sweep_presets import PRESETS, preset
    from .sweepfile import load_path
    return sweep_settings.load_sweep(spec, PRESETS, preset, load_path)


def _hours(seconds: Optional[float]) -> str:
    if seconds is None:
        return "?"
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"


def _stored(path: str):
    """(run status, stored speeds) read from an existing store without writing; empty if none."""
    from .results import Store
    if not Path(path).exists():
        return {}, []
    store = Store(path, readonly=True)          # refuses a file that is not a store
    try:
        return store.run_status(), store.speeds()
    finally:
        store.close()


def cmd_train_sweep(args, extra) -> int:
    from . import sweep as runner
    if extra:
        raise UsageError(f"unexpected argument {extra[0]!r}")
    settings = TrainSweepSettings(**option_values(args, args.train_sweep_fields))
    deep = load_sweep(args.sweep)
    if not args.dry_run:
        check_file(settings.store, writing=True)
    status, speeds = _stored(settings.store)
    plan = runner.plan(deep, status)            # refuses runs stored with other settings
    runner.check_budget(plan)                   # refuses buffers this machine cannot hold
    print(f"train-sweep {deep.name}: {deep.n_runs} runs ({len(deep.unique())} distinct), "
          f"{len(plan.done)} done and {len(plan.failed)} failed in {settings.store}, "
          f"{len(plan.todo)} to train")
    if args.dry_run:
        from . import cost
        _print_plan(cost.projection(plan, cost.stored_speeds(speeds), settings.calibrate_steps),
                    settings)
        return 0
    try:
        done = runner.run_sweep(deep, settings.store, settings.executor, settings.workers,
                                settings.address, settings.cpus_per_run, settings.gpus_per_run,
                                progress=not args.no_progress)
    except KeyboardInterrupt as err:           # Ctrl-C or SIGTERM (lab.faults)
        print(f"interrupted: {_kept(deep, settings.store)}; rerun the same command to resume",
              file=sys.stderr)
        return faults.exit_status(err)
    except faults.WriteFailed as err:
        raise faults.WriteFailed(f"{err} ({_kept(deep, settings.store)}); free space and rerun "
                                 f"the same command to resume") from None
    print(f"done: {len(done.todo)} runs trained or resumed; results in {settings.store}")
    return 0


def _kept(deep, store: str) -> str:
    """What a stopped sweep left: runs done, runs that resume from a checkpoint (or, where
    the store cannot even be read now, as on a full disk, that what was committed is kept)."""
    from lab.validation import InputError

    from . import sweep as runner
    try:
        the_plan = runner.plan(deep, _stored(store)[0])
    except (InputError, faults.WriteFailed):
        return "every interval committed before it is kept"
    ckdir = runner.checkpoint_dir_for(store)
    resumable = sum((ckdir / f"{rid}.pkl").exists() for rid in the_plan.todo)
    return (f"{len(the_plan.done)} of {len(deep.unique())} runs done, {resumable} more resume "
            f"from their checkpoints, {len(the_plan.todo) - resumable} from step 0")


def _print_plan(rows, settings) -> None:
    """One line per setting (its seeds together): steps left, speed, projected time per run
    and what it is made of; then the total, compilation included."""
    groups: dict[str, list] = {}
    for spec, left, cost, source, compile_s in rows:
        groups.setdefault(spec.label, []).append((spec, left, cost, source, compile_s))
    print(f"  {'label':<44} {'env':<21} {'runs':>4} {'steps left':>10} {'steps/s':>8} "
          f"{'per run':>9}  {'of which evals / model':>22}  speed")
    for i, (label, group) in enumerate(groups.items()):
        if i == 100:
            print(f"  ... and {len(groups) - 100} more settings")
            break
        spec, left, cost, source, compile_s = group[0]
        sps = f"{left / cost.train:.1f}" if cost and cost.train > 0 else "?"
        parts = f"{_hours(cost.evals)} / {_hours(cost.model)}" if cost else ""
        extra = f", compile {compile_s:.0f} s" if compile_s is not None else ""
        print(f"  {label[:44]:<44} {spec.config().env:<21} {len(group):>4} {left:>10,} "
              f"{sps:>8} {_hours(cost.total if cost else None):>9}  {parts:>22}  {source}{extra}")
    known = [r for r in rows if r[2] is not None]
    unknown = len(rows) - len(known)
    if not known:
        print(f"projected: unknown ({unknown} runs, no stored speed; --calibrate-steps N "
              f"measures one)")
        return
    runs = sum(r[2].total for r in known)
    # Agents are cached per process: a setting compiles once in each worker that runs it.
    compiles = sum(g[0][4] * min(settings.workers, len(g)) for g in groups.values()
                   if g[0][4] is not None)
    evals, model = sum(r[2].evals for r in known), sum(r[2].model for r in known)
    print(f"projected: {_hours(runs + compiles)} for {len(known)} runs (evaluations "
          f"{_hours(evals)}, model rounds {_hours(model)}, compilation {_hours(compiles)}), "
          f"~{_hours((runs + compiles) / settings.workers)} with {settings.workers} worker(s)"
          + (f"; {unknown} runs without a measured speed" if unknown else "")
          + f". Speeds: the store's logged steps/s for the same settings (compilation not "
            f"included), else a {settings.calibrate_steps}-step calibration at this machine's "
            f"present load (evaluations counted at the time limit: an upper bound; refits at "
            f"the calibration's epochs, which small data sets need more of); not foreseen: "
            f"another load, or workers beyond the cores")

"""``lmclsvi train-sweep``: a deep-RL study (a TOML file or a preset) run into the store,
resumable, locally or on Ray (extra 'deep'; Ray: extra 'distributed').

    lmclsvi train-sweep FILE|PRESET --store S [--executor local|ray] [--address HOST:PORT]
                        [--workers N] [--dry-run [--calibrate]]

``register(subparsers)`` adds it (entry point ``train-sweep`` of ``lmclsvi.commands``).
Errors are one line (``InputError``), exit 2; everything that can be refused (options, the
whole sweep file, the store, the stored runs' settings) is refused before any work and before
the store is created. ``--dry-run`` writes nothing and answers in seconds from the store's
logged speeds (``pets.cost``); ``--dry-run --calibrate`` also times a short run of each setting
the store holds no speed for.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Optional

from lab import faults
from lab import sweep as sweep_settings
from lab.store import check_file
from lab.validation import ConfigError, InputError, integer, number

__all__ = ["register", "TrainSweepSettings", "load_sweep", "TrainSweep"]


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
        calibrate_steps: for --dry-run --calibrate, learning steps of a short calibration run
            per setting whose speed the store does not hold (integer >= 1).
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
        integer("", "calibrate_steps", self.calibrate_steps, 1, 100_000)


def register(sub) -> None:
    """Add ``train-sweep`` to an argparse subparsers object."""
    from .sweep_presets import PRESETS
    parser = TrainSweep().register(
        sub, allow_abbrev=False,
        help="run a deep-RL study (TOML file or figure preset) into the store, resumably",
        description="Train every (env, agent, fields) x seeds run of a sweep into the SQLite "
                    "store, each checkpointed every checkpoint_every steps. Re-running the "
                    "same command resumes every unfinished run from its checkpoint and skips "
                    "finished ones, so a killed sweep (even kill -9) loses at most one "
                    "checkpoint interval per run in flight. Presets: "
                    + ", ".join(PRESETS) + " (pets/sweep_presets.py says what each runs). "
                    "The file format is in the README and in pets/sweepfile.py.")
    parser.add_argument("--calibrate", action="store_true",
                        help="with --dry-run: time a short run (--calibrate-steps) of each "
                             "setting the store holds no speed for (minutes: it compiles "
                             "and trains); without it the dry run answers in seconds")


def load_sweep(spec: str):
    """The preset (``pets.sweep_presets.PRESETS``) or sweep file ``spec`` names."""
    from .sweep_presets import PRESETS, preset
    from .sweepfile import load_path
    return sweep_settings.load_sweep(spec, PRESETS, preset, load_path)


def _stored(path: str):
    """(run status, stored speeds) read from an existing store without writing; empty if none."""
    from .results import Store
    if not Path(path).exists():
        return {}, []
    with Store(path, readonly=True) as store:          # refuses a file that is not a store
        return store.run_status(), store.speeds()


class TrainSweep(sweep_settings.SweepCommand):
    """``lmclsvi train-sweep``: the deep kind on ``lab.sweep.SweepCommand``'s skeleton; a unit
    of work is a run, resumed from its checkpoint."""

    name = "train-sweep"
    settings_class = TrainSweepSettings

    def load(self, spec):
        return load_sweep(spec)

    def check(self, deep, settings, dry_run):
        """The plan (refuses runs stored with other settings, and buffers this machine cannot
        hold) and the store's logged speeds."""
        from . import sweep as runner
        if not dry_run:
            check_file(settings.store, writing=True)
        status, speeds = _stored(settings.store)
        plan = runner.plan(deep, status)
        runner.check_budget(plan)
        print(f"train-sweep {deep.name}: {deep.n_runs} runs ({len(deep.unique())} distinct), "
              f"{len(plan.done)} done and {len(plan.failed)} failed in {settings.store}, "
              f"{len(plan.todo)} to train")
        return plan, speeds

    def dry_run(self, deep, settings, state, args):
        from . import cost
        plan, speeds = state
        steps = settings.calibrate_steps if args.calibrate else 0
        rows = cost.projection(plan, cost.stored_speeds(speeds), steps)
        print(cost.format_projection(rows, settings.workers, steps))

    def run(self, deep, settings, state, progress):
        from . import sweep as runner
        done = runner.run_sweep(deep, settings.store, settings.executor, settings.workers,
                                settings.address, settings.cpus_per_run, settings.gpus_per_run,
                                progress=progress)
        return f"done: {len(done.todo)} runs trained or resumed; results in {settings.store}"

    def kept(self, deep, settings):
        """What a stopped sweep left: runs done, runs that resume from a checkpoint (or, where
        the store cannot even be read now, as on a full disk, that what was committed is
        kept)."""
        from . import sweep as runner
        try:
            the_plan = runner.plan(deep, _stored(settings.store)[0])
        except (InputError, faults.WriteFailed):
            return "every interval committed before it is kept"
        ckdir = runner.checkpoint_dir_for(settings.store)
        resumable = sum((ckdir / f"{rid}.pkl").exists() for rid in the_plan.todo)
        return (f"{len(the_plan.done)} of {len(deep.unique())} runs done, {resumable} more "
                f"resume from their checkpoints, {len(the_plan.todo) - resumable} from step 0")

"""``train`` subcommand: SAC / PETS-SAC on Gymnasium MuJoCo, options generated from the configs.

``register(subparsers)`` adds ``train`` to an argparse subparsers object (``lmclsvi train``,
through the ``lmclsvi.commands`` entry point); ``main(argv)`` is the same command standalone
(``python -m pets train ...``).

Every field of ``TrainConfig`` and its sub-configs (``pets.config.SUB_CONFIGS``: SAC, Langevin,
Thompson, MBPO, dynamics) is an option ``--field-name`` whose help is the field's docstring
entry (``lab.validation``, the generator the theory side's ``lmclsvi run`` uses too). Precedence: defaults < ``--preset
paper`` < explicit options. Tuples are comma-separated (``--hidden 256,256``), optional fields
take ``none``. ``--seeds 0,1,2`` runs the seeds one after another (each with its own
environment, so they cannot share one compiled program as the theory side's do).
Bad input exits 2 with one line naming the field.
"""
from __future__ import annotations

import argparse
import sys

from lab import faults
from lab.cli import refuse_extra, run_program
from lab.validation import (ConfigError, HelpFormatter, Parser, add_options,
                            option_values, seed_list)

__all__ = ["register", "main", "build_parser"]

_SPECIAL = ("seed", "progress")  # handled by --seeds/--seed and --no-progress


def _configs():
    from .config import SUB_CONFIGS, TrainConfig

    return (TrainConfig,) + tuple(cls for _, cls in SUB_CONFIGS)


_EPILOG = """examples:
  python -m pets train --agent sac --env Hopper-v5 --steps 100000 --seed 0
  python -m pets train --agent pets-sac --env Hopper-v5 --preset paper --action-search dbas \\
      --steps 150000 --seeds 0,1,2 --checkpoint-every 10000
  python -m pets train --agent pets-pomp --env Walker2d-v5 --preset paper --action-search dbas
  python -m pets train ... --resume      # continue from the latest checkpoint, exactly

Metrics and evaluations go to the SQLite store (--store), tables pets_runs, pets_metrics,
pets_evals; figures read them (paper_figures/pets_*.py).
"""


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``train`` subcommand to an argparse subparsers object; returns its parser.

    The handler is ``args.run(args, extra) -> exit status``; bad input raises an
    ``lab.validation.InputError`` (one line) for the caller to print.
    """
    parser = subparsers.add_parser(
        "train", help="train SAC, MBPO, POMP or their PETS versions on a Gymnasium MuJoCo "
                      "task (extra 'deep')",
        description="Train SAC, MBPO or POMP, or PETS over any of them (Algorithm 1, with Adam "
                    "or DBAS action search), on a Gymnasium MuJoCo v5 task; deterministic "
                    "evaluations and metrics go to the SQLite store.",
        epilog=_EPILOG, formatter_class=HelpFormatter, allow_abbrev=False)
    parser.add_argument("--seeds", default=None, metavar="S[,S]",
                        help="comma-separated seeds, run one after another (default: --seed)")
    parser.add_argument("--seed", default="0", help="seed of a single run (default 0)")
    parser.add_argument("--resume", action="store_true",
                        help="continue each run from its checkpoint if there is one")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    kinds = {}
    for cls in _configs():
        kinds.update(add_options(parser, cls, skip=_SPECIAL))
    parser.set_defaults(run=cmd_train, pets_kinds=kinds)
    return parser


def _seeds(args) -> tuple[int, ...]:
    text = args.seed if args.seeds is None else args.seeds
    parts = [s.strip() for s in text.split(",")]
    try:
        seeds = [int(s) for s in parts]
    except ValueError:
        raise ConfigError(f"--seeds must be comma-separated integers, got {text!r}") from None
    return seed_list("--seeds" if args.seeds is not None else "--seed", seeds)


def cmd_train(args, extra=()) -> int:
    from .config import make_config, run_id_of
    from .train import train

    refuse_extra(extra, "train")
    fields = option_values(args, args.pets_kinds)
    if args.no_progress:
        fields["progress"] = False
    configs = [make_config(**fields, seed=s) for s in _seeds(args)]  # validate all first
    for i, cfg in enumerate(configs):
        try:
            result = train(cfg, resume=args.resume)
        except KeyboardInterrupt as err:       # Ctrl-C or SIGTERM (lab.faults)
            kept = getattr(err, "kept", f"run {run_id_of(cfg)} stopped before its first "
                                             f"step; its checkpoint and rows are as they were")
            print(f"interrupted: {kept}; {i} of {len(configs)} seeds finished before it",
                  file=sys.stderr)
            return faults.exit_status(err)
        last = (f"eval {result.evals[-1][1]:.1f} ± {result.evals[-1][2]:.1f} at step "
                f"{result.evals[-1][0]}" if result.evals else "no evaluation")
        print(f"{result.run_id}: {result.steps} steps, {last}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .cli_sweep import register as register_sweep

    parser = Parser(prog="python -m pets", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    register(sub)
    register_sweep(sub)          # python -m pets train-sweep: the same as lmclsvi train-sweep
    return parser


def main(argv: list[str] | None = None) -> int:
    """``python -m pets ARGV``, with the error handling and exit codes of ``lmclsvi``."""
    return run_program(build_parser, argv)

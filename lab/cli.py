"""The ``lmclsvi`` command line.

    lmclsvi mdp list                                   the families and their parameters
    lmclsvi mdp describe NAME [--seed N] [--PARAM V]   plan one instance and summarise it
    lmclsvi mdp check NAME [--PARAM V] [--examples N | --seconds S]
                                                       property-test the family's claims
    lmclsvi run --family NAME --agent NAME[,NAME] --episodes K --seeds N [options]
                                                       run agents, print a regret table, plot
    lmclsvi sweep PRESET_OR_FILE [--store PATH] [--executor local|ray] [--workers N]
    lmclsvi results ls|show|export, lmclsvi report   (export --train-sweep NAME: deep-RL curves)
and the subcommands other packages register (``lmclsvi --help`` lists them), e.g.
    lmclsvi check        Appendix C, claim by claim (proofs_check)
    lmclsvi train        deep-RL SAC / PETS-SAC on Gymnasium MuJoCo (pets, extra 'deep')
    lmclsvi train-sweep  deep-RL studies (TOML or figure presets), resumable, local or Ray (pets)
    lmclsvi figures      figures from the store; lmclsvi demo: what ``make demo`` runs
                         (paper_figures)

Bad input exits with status 2 and one line naming the field and its allowed range.
"""

# The ``lmclsvi`` program's ``main``: the top-level parser, the subcommands every package adds
# through the ``lmclsvi.commands`` entry points (the theory side's included), the one-line
# error handling and the exit codes. It names no side: what it runs is in the entry points.

from __future__ import annotations

import argparse
import os
import sys
from importlib import metadata
from typing import Callable, NamedTuple

from lab import faults
from lab.validation import HelpFormatter, InputError, Parser, UsageError

# Packages add subcommands through this entry-point group: ``name = "pkg.mod:register"`` in
# their pyproject.toml, where ``register(subparsers)`` adds the subcommand ``name``.
COMMANDS_GROUP = "lmclsvi.commands"
# The order of the program's listing (``lmclsvi --help``): these commands first, in this
# order, then the others by name (entry points come sorted by name).
LISTED_FIRST = ("mdp", "run", "sweep", "results", "report")
# Error classes of packages below the experiment layer (which cannot derive from
# ``InputError``) that are bad input all the same: ``name = "pkg:ErrorClass"``.
INPUT_ERRORS_GROUP = "lmclsvi.input_errors"


class CommandExtension(NamedTuple):
    """Options another package adds to a command, through an entry-point group the command
    names (``extensions``).

    ``help`` is appended to the command's one-line help; ``add(parser)`` adds the options and
    returns ``run(args) -> int | None``: the exit status when its options were given (the
    command then does nothing else), None otherwise.
    """

    help: str
    add: Callable


def extensions(group: str) -> list[CommandExtension]:
    """The ``CommandExtension``s of entry-point group ``group``, in the group's order."""
    return [entry.load() for entry in metadata.entry_points(group=group)]


def open_csv(path: str):
    """``path`` opened for writing a CSV; one line naming ``--csv`` if it cannot be."""
    try:
        return open(path, "w", newline="")
    except OSError as err:
        raise UsageError(f"--csv: cannot write {path}: {err.strerror}") from None


def _plugins(command: str | None):
    """The ``lmclsvi.commands`` entry points to register for ``command``: only its own when
    one has that name (so ``lmclsvi mdp list`` loads no other package's commands,
    ``lmclsvi train`` only pets'), all of them otherwise (``--help``, a typo: the listing
    names every command)."""
    entries = sorted(metadata.entry_points(group=COMMANDS_GROUP), key=_listing_place)
    named = [e for e in entries if e.name == command]
    return named or entries


def _listing_place(entry) -> tuple:
    first = entry.name in LISTED_FIRST
    return (not first, LISTED_FIRST.index(entry.name) if first else 0, entry.name)


def _register_plugin(sub, entry) -> None:
    """``entry``'s ``register(sub)``; a plugin whose packages are missing becomes a stub
    command that says which extra to install."""
    try:
        entry.load()(sub)
    except ImportError as err:
        extra = f"the '{entry.extras[0]}' extra" if entry.extras else "packages that are missing"
        hint = f": pip install 'lmclsvi[{entry.extras[0]}]'" if entry.extras else ""
        message = f"lmclsvi {entry.name} needs {extra} ({err}){hint}"

        def refuse(args, extra_args):
            raise UsageError(message)
        sub.add_parser(entry.name, add_help=False, help=f"(not installed: {extra})") \
            .set_defaults(run=refuse)


def build_parser(command: str | None = None) -> Parser:
    """The ``lmclsvi`` parser for ``command``: just that command when it is known, so each
    command imports only what it needs (``mdp list`` no JAX); every command otherwise
    (``--help``, a typo), so the listing names them all."""
    parser = Parser(prog="lmclsvi", description=__doc__, formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for entry in _plugins(command):
        _register_plugin(sub, entry)
    return parser


def _command(argv: list[str]) -> str | None:
    """The subcommand word of ``argv`` (the main parser's only option is --help)."""
    return next((a for a in argv if not a.startswith("-")), None)


def _input_errors() -> tuple[type, ...]:
    return tuple(entry.load() for entry in metadata.entry_points(group=INPUT_ERRORS_GROUP))


def main(argv: list[str] | None = None) -> int:
    """Run ``lmclsvi ARGV`` (``run_program``: bad input one line, exit 2; a refused write one
    line, exit 1; Ctrl-C and SIGTERM 130 and 143); a bad MDP of a package below this layer
    (``lmclsvi.input_errors`` entry points) is bad input too."""
    argv = sys.argv[1:] if argv is None else list(argv)
    return run_program(lambda: build_parser(_command(argv)), argv, _input_errors)


def refuse_extra(extra: list[str], command: str = "") -> None:
    """The one-line refusal of arguments a command's parser did not know (``args.run``'s
    ``extra``, for commands that take none): ``UsageError``, exit 2 under ``run_program``."""
    if extra:
        raise UsageError(f"{command + ': ' if command else ''}unrecognized arguments: "
                         f"{' '.join(extra)}")


def run_program(build: Callable[[], argparse.ArgumentParser], argv: list[str] | None,
                input_errors: Callable[[], tuple[type, ...]] = tuple) -> int:
    """The one skeleton of every command line (``lmclsvi``, ``python -m pets``, ``python -m
    proofs_check``): parse ``argv`` with ``build()``'s parser and call ``args.run(args,
    extra)`` under ``faults.trap_signals``, so that

    * an ``InputError`` (or one of ``input_errors()``, looked up only when something is
      raised) is one line ``error: ...``, exit 2;
    * a write the machine refused (``faults.WriteFailed``: a full disk) is one line, exit 1;
    * Ctrl-C and SIGTERM print ``interrupted`` and exit 130 and 143 (commands that know what
      was kept say so themselves first);
    * a reader that left (``lmclsvi mdp list | head``) is exit 141, not a traceback.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    with faults.trap_signals():
        try:
            args, extra = build().parse_known_args(argv)
            return args.run(args, extra)
        except InputError as err:
            print(_one_line(err), file=sys.stderr)  # always one line
            return 2
        except faults.WriteFailed as err:
            print(_one_line(err), file=sys.stderr)
            return 1
        except KeyboardInterrupt as err:
            print("interrupted", file=sys.stderr)
            return faults.exit_status(err)
        except BrokenPipeError:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 141
        except Exception as err:
            if not isinstance(err, input_errors()):
                raise
            print(_one_line(err), file=sys.stderr)
            return 2


def _one_line(err: BaseException) -> str:
    return "error: " + " ".join(str(err).splitlines())


if __name__ == "__main__":
    sys.exit(main())

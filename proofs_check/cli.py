"""``lmclsvi check [--quick] [--only NAME[,NAME]] [--report DIR] [--strict]``.

Runs the checks of Appendix C, prints a table (check, measured, bound, verdict) and writes
DIR/report.md and DIR/report.json. Exit status: 0 when every check ran, whatever the
verdicts; 1 with --strict when some claim fails; 2 on bad input (one line on stderr).
``register(subparsers)`` adds the subcommand to another argparse program; ``main(argv)``
is ``python -m proofs_check``.
"""

from __future__ import annotations

import argparse
import sys
import time

from lab.cli import run_program
from lab.validation import Parser, UsageError, output_dir

DESCRIPTION = __doc__.split("\n\n")[1]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="smaller runs and fewer samples (under 5 minutes on 2 cores)")
    parser.add_argument("--only", action="append", metavar="NAME[,NAME]",
                        help="run only these checks: keys (c1, c3, c5, c8, c11, ...) or names "
                             "('Prop. C.1'); repeatable or comma-separated")
    parser.add_argument("--report", metavar="DIR", default="results/proofs_check",
                        help="directory for report.md and report.json (default "
                             "results/proofs_check)")
    parser.add_argument("--strict", action="store_true",
                        help="exit 1 if any claim fails")
    parser.add_argument("--list", action="store_true", help="list the checks and exit")


def run_command(args, extra=None) -> int:
    """Entry point of the subcommand (``args.run(args, extra)`` in lmclsvi's CLI)."""
    import proofs_check
    from . import report

    if extra:
        raise UsageError(f"check: unexpected argument {extra[0]!r}")
    if args.list:
        for c in proofs_check.CHECKS:
            print(f"{c.key:24s} {c.name}")
        return 0
    output_dir("--report", args.report)      # before the checks run, not after
    only = None
    if args.only:
        only = [s for entry in args.only for s in entry.split(",")]
    try:
        proofs_check.select(only)
    except ValueError as err:
        raise UsageError(f"check: --only: {err}") from None
    start = time.perf_counter()
    verdicts = proofs_check.run_checks(
        quick=args.quick, only=only,
        progress=lambda name: print(f"[{time.perf_counter() - start:6.1f} s] {name} ...",
                                    file=sys.stderr, flush=True))
    print(report.table(verdicts))
    md, js = report.write(verdicts, args.report, args.quick)
    print(f"report: {md} and {js.name} ({time.perf_counter() - start:.0f} s)")
    if args.strict and any(v.verdict == "fails" for v in verdicts):
        return 1
    return 0


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``check`` subcommand to an argparse subparsers object.

    Sets ``run=run_command`` (called as ``args.run(args, extra)``) and ``func`` (the same)
    as defaults. Bad input raises ``lab.validation.UsageError`` (an ``InputError``) for the
    caller to print as one line with exit status 2.
    """
    p = subparsers.add_parser("check", help="numerical checks of Appendix C, with verdicts",
                              description=DESCRIPTION)
    add_arguments(p)
    p.set_defaults(run=run_command, func=run_command)
    return p


def build_parser() -> argparse.ArgumentParser:
    """The standalone program ``python -m proofs_check`` (the ``check`` subcommand's options)."""
    parser = Parser(prog="python -m proofs_check", description=DESCRIPTION)
    add_arguments(parser)
    parser.set_defaults(run=run_command)
    return parser


def main(argv: list[str] | None = None) -> int:
    """``python -m proofs_check ARGV``, with the error handling and exit codes of ``lmclsvi``."""
    return run_program(build_parser, argv)


if __name__ == "__main__":
    sys.exit(main())

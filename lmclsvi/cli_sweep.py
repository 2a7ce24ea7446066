"""Subcommands for sweeps and their results: ``sweep``, ``results``, ``report``.

    lmclsvi sweep PRESET_OR_FILE [--store PATH] [--executor local|ray] [--address ADDR] [--workers N]
    lmclsvi results ls|show|export [--store PATH] [--sweep NAME] [--label L] [--csv FILE]
    lmclsvi report [--store PATH] [--sweep NAME] [--json]
    (``lmclsvi figures theory`` reads the same store; it is registered by ``paper_figures``.)

``register_sweep``, ``register_results`` and ``register_report`` add them (entry points of
``lmclsvi.commands``); other packages add export kinds to ``results export`` through the
``EXPORTS_GROUP`` entry points (``lab.cli.CommandExtension``). Errors are ``InputError``s
(``StoreError``, ``SweepFileError``, ``UsageError``): one line, exit 2.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

from lab import sweep as sweep_settings
from lab.cli import extensions, open_csv
from lab.store import DEFAULT_PATH
from lab.validation import HelpFormatter, UsageError

from .results import Store

# Entry-point group of the export kinds other packages add to ``results export``.
EXPORTS_GROUP = "lmclsvi.results_export"


def register_sweep(sub) -> None:
    """Add ``sweep`` to an argparse subparsers object."""
    TheorySweep().register(
        sub, help="run a preset or a TOML sweep file into the results store",
        description="Run every (MDP, agent, K) x seeds setting of a sweep into the SQLite store. "
                    "Re-running the same sweep skips finished runs, so an interrupted sweep "
                    "(even kill -9) resumes where it stopped, losing only the runs in flight. "
                    "Presets: smoke (<1 min), demo, quick (<10 min on 2 cores), paper (the full "
                    "study; its projected cost is printed first), testbed-rl (the regret study "
                    "on the RL test bed, pl-rotated, about 30 min on 2 cores), testbed (the "
                    "bandit-like test bed, 20-40 min) and their -smoke versions, and "
                    "testbed-rl-theory (theory mode there: hours). The sweep-file format is in "
                    "docs/theory.md (\"Sweeps, the results store, ...\") and in "
                    "lmclsvi/sweepfile.py.")


def register_results(sub) -> None:
    """Add ``results`` (ls, show, export) to an argparse subparsers object."""
    formatter = HelpFormatter
    exports = extensions(EXPORTS_GROUP)
    results = sub.add_parser("results", help="list, show or export stored runs",
                             formatter_class=formatter)
    rsub = results.add_subparsers(dest="results_command", required=True)
    for name, helptext in (("ls", "one line per setting"), ("show", "per-run details"),
                           ("export", "every run, one row per (run, episode), as CSV"
                                      + "".join(e.help for e in exports))):
        p = rsub.add_parser(name, help=helptext)
        _store_arg(p)
        p.add_argument("--sweep", default=None)
        p.add_argument("--label", default=None)
        if name == "export":
            p.add_argument("--csv", required=True, help="output file")
            p.set_defaults(other_exports=[e.add(p) for e in exports])
        p.set_defaults(run={"ls": cmd_results_ls, "show": cmd_results_show,
                            "export": cmd_results_export}[name])


def register_report(sub) -> None:
    """Add ``report`` to an argparse subparsers object."""
    formatter = HelpFormatter
    report = sub.add_parser("report", formatter_class=formatter,
                            help="regret, exponents in T/d/H with CIs, ratio to the bound",
                            description="Per agent x family: final cumulative regret with bootstrap "
                                        "CIs over seeds, the exponent of regret in T (tail fit), "
                                        "in d and H across the sweep at fixed K, each beside "
                                        "Theorem C.10's (T 0.5; d 1.5 and H 2.0 at fixed K since "
                                        "T = KH), and whether Regret / (d^1.5 H^1.5 sqrt T) is "
                                        "non-increasing.")
    _store_arg(report)
    report.add_argument("--sweep", default=None)
    report.add_argument("--json", action="store_true", help="print JSON instead of the table")
    report.set_defaults(run=cmd_report)


def _store_arg(parser) -> None:
    parser.add_argument("--store", default=str(DEFAULT_PATH),
                        help=f"the SQLite results store (default {DEFAULT_PATH})")


def load_sweep(spec: str):
    """The preset (``lmclsvi.presets.PRESETS``) or sweep file ``spec`` names."""
    from .presets import PRESETS, preset
    from .sweepfile import load_path
    return sweep_settings.load_sweep(spec, PRESETS, preset, load_path)


@dataclasses.dataclass(frozen=True)
class SweepSettings(sweep_settings.SweepSettings):
    """Where and how ``lmclsvi sweep`` runs (its options are generated from these fields).

    Attributes:
        store: the SQLite results store (created if absent; an existing file must be a store).
        executor: "local" (processes on this machine) or "ray" (a Ray cluster).
        address: Ray cluster address (``ray start --head`` prints it), for executor "ray"
            only; none: start a local Ray instance.
        workers: parallel tasks (integer >= 1): processes, or Ray CPUs when starting locally.
    """


# Dry runs list at most this many tasks (the counts cover all of them).
_LISTED = 50


def _list_tasks(tasks) -> None:
    for t in tasks[:_LISTED]:
        print(f"  {t.label:<40} {t.family:<10} K={t.n_episodes} seeds={len(t.seeds)}")
    if len(tasks) > _LISTED:
        print(f"  ... and {len(tasks) - _LISTED} more")


class TheorySweep(sweep_settings.SweepCommand):
    """``lmclsvi sweep``: the theory kind on ``lab.sweep.SweepCommand``'s skeleton; a unit of
    work is a task (one setting, its seeds vmapped), stored whole or not at all."""

    name = "sweep"
    settings_class = SweepSettings

    def load(self, spec):
        return load_sweep(spec)

    def check(self, sweep, settings, dry_run):
        """The pending tasks, read without writing; refuses a grid this machine cannot hold."""
        from .sweep import check_budget, pending_tasks
        self._pending = None
        if Path(settings.store).exists():  # refused before the store is created or changed
            with Store(settings.store, readonly=True) as store:
                todo = pending_tasks(sweep, store)
        else:
            todo = list(sweep.tasks)
        check_budget(todo, settings.store)
        return todo

    def _header(self, sweep, settings, todo) -> None:
        from .sweep import projected_cost
        print(f"sweep {sweep.name}: {projected_cost(sweep)}")
        print(f"{len(sweep.tasks) - len(todo)} of {len(sweep.tasks)} tasks already in "
              f"{settings.store}")

    def dry_run(self, sweep, settings, todo, args):
        self._header(sweep, settings, todo)
        _list_tasks(todo)

    def run(self, sweep, settings, todo, progress):
        from .sweep import pending_tasks, run_sweep
        with Store(settings.store) as store:
            todo = pending_tasks(sweep, store)
            self._pending = len(todo)
            self._header(sweep, settings, todo)
            n = run_sweep(sweep, store, settings.executor, settings.workers, settings.address,
                          progress=progress)
            left = len(pending_tasks(sweep, store))
        others = f"; {left} tasks being run by another sweep on this store" if left else ""
        return f"done: {n} tasks run{others}; results in {settings.store}"

    def kept(self, sweep, settings):
        from .sweep import pending_tasks
        if self._pending is None:          # stopped before the pending tasks were known
            return "0 tasks stored this time; every task committed before it is kept"
        with Store(settings.store, readonly=True) as store:
            left = len(pending_tasks(sweep, store))
        return f"{self._pending - left} tasks stored this time, {left} left"


def cmd_results_ls(args, extra) -> int:
    _no_extra(extra)
    with Store(args.store, readonly=True) as store:
        rows = store.summary()
    print(f"{'sweep':<10} {'label':<40} {'family':<10} {'agent':<20} {'runs':>4} {'K':>6} {'seconds':>8}")
    for sweep, label, family, agent, n, K, secs in rows:
        if args.sweep and sweep != args.sweep or args.label and label != args.label:
            continue
        print(f"{sweep:<10} {label[:40]:<40} {family:<10} {agent:<20} {n:>4} {K:>6} {secs:>8.1f}")
    return 0


def cmd_results_show(args, extra) -> int:
    _no_extra(extra)
    with Store(args.store, readonly=True) as store:
        runs = store.runs(sweep=args.sweep, **({"label": args.label} if args.label else {}))
    for r in runs:
        print(f"{r.sweep} {r.label} seed={r.seed} hash={r.config_hash} family={r.family} "
              f"S={r.n_states} d={r.feature_dim} m={r.action_dim} H={r.horizon} K={r.n_episodes} "
              f"V*={r.v_star:.6f} regret={r.regret.sum():.6f} seconds={r.seconds:.2f} "
              f"version={r.package_version}")
    return 0


def cmd_results_export(args, extra) -> int:
    _no_extra(extra)
    for export in args.other_exports:   # another package's kind, when its option is given
        code = export(args)
        if code is not None:
            return code
    with Store(args.store, readonly=True) as store:
        runs = store.runs(sweep=args.sweep, **({"label": args.label} if args.label else {}))
    with open_csv(args.csv) as fh:
        writer = csv.writer(fh)
        writer.writerow(["sweep", "label", "config_hash", "seed", "family", "agent", "mode",
                         "n_states", "feature_dim", "action_dim", "horizon", "n_episodes",
                         "episode", "regret", "cumulative_regret", "mdp_params", "agent_config"])
        for r in runs:
            cum = r.cumulative_regret
            mdp, agent = json.dumps(r.mdp_params, sort_keys=True), json.dumps(r.agent_config, sort_keys=True)
            for k in range(r.n_episodes):
                writer.writerow([r.sweep, r.label, r.config_hash, r.seed, r.family, r.agent,
                                 r.agent_config["mode"], r.n_states, r.feature_dim, r.action_dim,
                                 r.horizon, r.n_episodes, k + 1, repr(float(r.regret[k])),
                                 repr(float(cum[k])), mdp, agent])
    print(f"wrote {len(runs)} runs to {args.csv}")
    return 0


def cmd_report(args, extra) -> int:
    from . import analysis
    _no_extra(extra)
    with Store(args.store, readonly=True) as store:     # the report reads no diagnostics
        runs = store.runs(sweep=args.sweep, diagnostics=False)
    if not runs:
        raise UsageError(f"no runs in {args.store}" + (f" for sweep {args.sweep!r}" if args.sweep else ""))
    rep = analysis.report(runs)
    print(json.dumps(rep, indent=2) if args.json else analysis.format_report(rep))
    return 0


def _no_extra(extra) -> None:
    if extra:
        raise UsageError(f"unexpected argument {extra[0]!r}")

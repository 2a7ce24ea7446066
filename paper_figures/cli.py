"""``lmclsvi figures theory|deep`` and ``lmclsvi demo``: the subcommands that draw from the store.

They live here, not in ``lmclsvi``, because they import ``paper_figures`` (which imports
``lmclsvi``): ``lmclsvi`` discovers them through the ``lmclsvi.commands`` entry points
(``register_figures`` and ``register_demo``), so imports go one way.

    lmclsvi figures theory [--store PATH] [--sweep NAME] [--out DIR] [--only N,...]
    lmclsvi figures deep --sweep NAME [--store PATH] [--out DIR]
    lmclsvi demo [--store PATH] [--out DIR]
"""

from __future__ import annotations

import time
from pathlib import Path

from lab.store import DEFAULT_PATH
from lab.validation import HelpFormatter, UsageError, output_dir


def register_figures(sub) -> None:
    """Add ``figures`` (subcommands ``theory`` and ``deep``) to a subparsers object."""
    figures = sub.add_parser("figures", help="draw figures from the store",
                             formatter_class=HelpFormatter)
    fsub = figures.add_subparsers(dest="figures_command", required=True)
    theory = fsub.add_parser("theory", help="the theory figures (PNG and PDF)")
    theory.add_argument("--store", default=str(DEFAULT_PATH),
                        help=f"the SQLite results store (default {DEFAULT_PATH})")
    theory.add_argument("--sweep", default=None)
    theory.add_argument("--out", default="results/figures")
    theory.add_argument("--csv-dir", default=None,
                        help="where the CSV of figure 7's curves goes (default: --out)")
    theory.add_argument("--only", default=None, metavar="N[,N...]",
                        help="draw only these figures (numbers 1-7, comma-separated; "
                             "default: every figure whose study is in the store)")
    theory.set_defaults(run=cmd_figures_theory)
    deep = fsub.add_parser(
        "deep", help="every figure of a deep-RL train-sweep (PNG and PDF) and its CSV",
        formatter_class=HelpFormatter,
        description="Draw every figure of a `lmclsvi train-sweep` from the store (--sweep): "
                    "one per (study, environment), one curve per agent label, three panels "
                    "(every seed; mean +- sample std; IQM with its 95%% bootstrap CI over "
                    "seeds from 5 seeds on, else the per-seed range), headed by the env, "
                    "steps, network size and seeds, as OUT/SWEEP_STUDY_ENV.png and .pdf with "
                    "the figure's evaluations as SWEEP_STUDY_ENV.csv in --csv-dir; print each "
                    "figure's final IQM table. Or re-plot one figure from such a CSV (--csv) "
                    "with the sweep file whose runs made it (--sweep-file). Reads only.")
    source = deep.add_mutually_exclusive_group(required=True)
    source.add_argument("--sweep", metavar="NAME",
                        help="the train-sweep's name in the store (a preset's, e.g. "
                             "fig2-reduced, or the TOML file's name)")
    source.add_argument("--csv", metavar="FILE",
                        help="re-plot the figure of this CSV (needs --sweep-file)")
    deep.add_argument("--sweep-file", metavar="TOML",
                      help="with --csv: the sweep file (or preset name) whose runs the CSV holds")
    deep.add_argument("--store", default=str(DEFAULT_PATH),
                      help=f"the SQLite results store (default {DEFAULT_PATH})")
    deep.add_argument("--out", default="results/figures", help="figure directory")
    deep.add_argument("--csv-dir", default=None,
                      help="with --sweep: where each figure's CSV goes (default: --out)")
    deep.add_argument("--solved-at", type=float, default=None, metavar="RETURN",
                      help="a final return at or above which a seed counts as solving the "
                           "task (adds the fraction of seeds that do to the table)")
    deep.set_defaults(run=cmd_figures_deep)


def register_demo(sub) -> None:
    """Add ``demo`` (what ``make demo`` runs) to a subparsers object."""
    demo = sub.add_parser(
        "demo", help="what `make demo` runs: the demo sweep, its report and its figure",
        description="Describe the test bed's first instance, run the 'demo' sweep preset "
                    "(Algorithm 3 against greedy, eps-greedy and random on two test-bed "
                    "instances) into the results store, print the report and draw the "
                    "regret-against-T figure with its crossovers into OUT.")
    demo.add_argument("--out", default="results/figures/demo", help="figure directory")
    demo.add_argument("--store", default=str(DEFAULT_PATH), help="results store")
    demo.set_defaults(run=cmd_demo)


def _no_extra(extra) -> None:
    if extra:
        raise UsageError(f"unexpected argument {extra[0]!r}")


def cmd_figures_theory(args, extra) -> int:
    from lmclsvi.results import Store

    from .theory import draw

    _no_extra(extra)
    output_dir("--out", args.out)
    if args.csv_dir is not None:
        output_dir("--csv-dir", args.csv_dir)
    only = None
    if args.only is not None:
        from .theory import FIGURES
        only = [n.strip() for n in args.only.split(",")]
        unknown = [n for n in only if n not in FIGURES]
        if unknown:
            raise UsageError(f"--only must name figures among {', '.join(FIGURES)}, "
                             f"got {unknown[0]!r}")
    Store(args.store, readonly=True).close()      # a missing or foreign store: one line, now
    for number, paths in draw(args.store, args.out, args.sweep, only=only,
                              csv_dir=args.csv_dir).items():
        print(f"figure {number}: " + (", ".join(map(str, paths)) if paths
                                      else "skipped (its study is not in the store)"))
    return 0


def cmd_figures_deep(args, extra) -> int:
    _no_extra(extra)
    output_dir("--out", args.out)
    from .train_sweep import draw, draw_csv

    if args.csv is not None:
        if args.sweep_file is None:
            raise UsageError("--csv needs --sweep-file, the sweep file whose runs it holds")
        figures = draw_csv(args.csv, args.sweep_file, args.out, args.solved_at)
        source = args.csv
    else:
        if args.sweep_file is not None:
            raise UsageError("--sweep-file goes with --csv; with --sweep the store has the "
                             "runs' configs")
        if args.csv_dir is not None:
            output_dir("--csv-dir", args.csv_dir)
        figures = draw(args.store, args.sweep, args.out, args.csv_dir, args.solved_at)
        source = args.sweep
    for f in figures:
        print(f"{source} / {f.study} / {f.env} ({f.runs} runs): {f.paths[0]}  "
              f"(and {f.paths[1].name}; data {f.csv})")
        print("\n".join(f.table))
    return 0


def cmd_demo(args, extra) -> int:
    """The test bed's first instance, the ``demo`` sweep into the store, its report, figure 7."""
    import synthetic_mdps as sm
    from lmclsvi import analysis
    from lmclsvi.presets import preset
    from lmclsvi.results import Store
    from lmclsvi.sweep import run_sweep
    from synthetic_mdps.summary import format_rows, summarize

    from .testbed import testbed_regret

    _no_extra(extra)
    output_dir("--out", args.out)
    start = time.perf_counter()
    with Store(args.store) as store:       # refused before anything is printed
        sweep = preset("demo")
        first = sweep.tasks[0]
        mdp = first.make_mdp()
        sm.validate(mdp)
        print(f"== the demo's first instance: {mdp.family} {first.mdp_params} (instances "
              f"{', '.join(map(str, first.instance_seeds))}); other families: "
              f"`lmclsvi mdp describe` ==")
        print(format_rows(summarize(mdp)))
        print(f"\n== sweep 'demo': {sweep.description}; {len(sweep.tasks)} agents x "
              f"{len(first.instance_seeds)} instances x {len(first.seeds)} seeds x "
              f"{first.n_episodes} episodes, exact expected regret, into {args.store} (a rerun "
              f"reuses the stored runs) ==")
        run_sweep(sweep, store, progress=True)
        runs = store.runs(sweep="demo")
    print(analysis.format_report(analysis.report(runs)))
    written = testbed_regret(analysis.group_runs(runs), Path(args.out))
    print(f"\nfigure (regret against T, log-log, crossovers marked): {written[0]}"
          f"  (and {written[1].name})")
    print(f"demo took {time.perf_counter() - start:.0f} s")
    return 0

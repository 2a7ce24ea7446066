"""``lmclsvi figures theory|deep`` and ``lmclsvi demo``: the subcommands that draw from the store.

They live here, not in ``lmclsvi``, because they import ``paper_figures`` (which imports
``lmclsvi``): ``lmclsvi`` discovers them through the ``lmclsvi.commands`` entry points
(``register_figures`` and ``register_demo``), so imports go one way.

    lmclsvi figures theory [--store PATH] [--sweep NAME] [--out DIR]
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
    theory.set_defaults(run=cmd_figures_theory)
    deep = fsub.add_parser(
        "deep", help="every figure of a deep-RL train-sweep (PNG and PDF)",
        formatter_class=HelpFormatter,
        description="Draw every figure of a `lmclsvi train-sweep` from the store: one per "
                    "(study, environment), one curve per agent label, three panels (every "
                    "seed; mean +- std; IQM with rliable's 95%% stratified-bootstrap CI over "
                    "seeds), as OUT/SWEEP_STUDY_ENV.png and .pdf, and print each figure's "
                    "final IQM table. Reads the store only (no file created or changed).")
    deep.add_argument("--sweep", required=True, metavar="NAME",
                      help="the train-sweep's name in the store (a preset's, e.g. "
                           "fig2-reduced, or the TOML file's name)")
    deep.add_argument("--store", default=str(DEFAULT_PATH),
                      help=f"the SQLite results store (default {DEFAULT_PATH})")
    deep.add_argument("--out", default="results/figures", help="figure directory")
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
    Store(args.store, create=False).close()      # a missing or foreign store: one line, now
    for number, paths in draw(args.store, args.out, args.sweep, csv_dir=args.csv_dir).items():
        print(f"figure {number}: " + (", ".join(map(str, paths)) if paths
                                      else "skipped (its study is not in the store)"))
    return 0


def cmd_figures_deep(args, extra) -> int:
    _no_extra(extra)
    output_dir("--out", args.out)
    try:
        import rliable  # noqa: F401  (the IQM and its bootstrap; extra 'deep')
    except ImportError:
        raise UsageError("lmclsvi figures deep needs rliable (the 'deep' extra): "
                         "pip install 'lmclsvi[deep]'") from None
    from .train_sweep import draw

    figures = draw(args.store, args.sweep, args.out)
    for f in figures:
        print(f"{args.sweep} / {f.study} / {f.env} ({f.runs} runs): {f.paths[0]}  "
              f"(and {f.paths[1].name})")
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

    from .theory import testbed_regret

    _no_extra(extra)
    output_dir("--out", args.out)
    start = time.perf_counter()
    with Store(args.store, create=True) as store:       # refused before anything is printed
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

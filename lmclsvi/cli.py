"""The theory side's commands of ``lmclsvi`` (the program's ``main`` is ``lab.cli``'s):

    lmclsvi mdp list|describe|check      the families, one instance, their claims
    lmclsvi run --family NAME --agent NAME[,NAME] --episodes K --seeds N [options]
                                         run agents, print a regret table, plot

``register_mdp`` and ``register_run`` add them (entry points ``mdp`` and ``run`` of
``lmclsvi.commands``); the sweep and results commands are ``lmclsvi.cli_sweep``'s.
Bad input exits with status 2 and one line naming the field and its allowed range.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import synthetic_mdps as sm
from synthetic_mdps.core import resolve_params
from synthetic_mdps.hardness import hardness
from synthetic_mdps.summary import format_rows, summarize

from lab import validation as v
from lab.validation import NONE_WORDS, HelpFormatter, UsageError, add_options, option_values

# Family parameters are written with this prefix in every command (``--mdp-n-states 10``), so
# they can never collide with an AgentConfig field of ``lmclsvi run`` (``--lmc-steps 20``).
# The bare form (``--n-states 10``) is accepted as an alias, with a one-line hint.
MDP_PREFIX = "mdp-"
# The fields that ``run`` sets itself rather than through a generated option.
_RUN_OWN_FIELDS = ("agent",)


def _family_overrides(extra: list[str], prefix: str = MDP_PREFIX) -> dict[str, str]:
    """``['--mdp-n-states', '10', '--bandwidth=0.2']`` -> ``{'n_states': '10', 'bandwidth': '0.2'}``.

    ``--mdp-NAME`` is the form; ``--NAME`` is an alias (``_coerce`` prints a one-line hint).
    """
    params, i = _Overrides(), 0
    while i < len(extra):
        token = extra[i]
        if not token.startswith("--") or token == "--":
            raise UsageError(f"unexpected argument {token!r}; family parameters look like "
                             f"--{prefix}name value")
        key, eq, value = token[2:].partition("=")
        if not eq:
            if i + 1 >= len(extra):
                raise UsageError(f"parameter --{key} needs a value")
            i, value = i + 1, extra[i + 1]
        if key.startswith(prefix):
            key = key[len(prefix):]
        else:
            params.aliases.append(key.replace("-", "_"))
        params[key.replace("-", "_")] = value
        i += 1
    return params


class _Overrides(dict):
    """Family parameters by name; ``aliases``: those written without the prefix."""

    def __init__(self):
        super().__init__()
        self.aliases: list[str] = []


def _coerce(name: str, params: dict[str, str], prefix: str = MDP_PREFIX,
            agent_options: bool = False) -> dict[str, float]:
    """Family parameters as numbers, checked against ``name``'s; ``agent_options``: the command
    (``run``) also has agent options, so a bare unknown ``--NAME`` is an unknown option."""
    spec = sm.family_params(name)
    out = {}
    aliases = getattr(params, "aliases", [])
    for key in aliases:
        if agent_options and key not in spec and key not in sm.COMMON_OPTIONS:
            raise UsageError(f"unknown option --{key.replace('_', '-')}; agent settings are "
                             f"listed by --help, family parameters look like --{prefix}name "
                             f"value")
    for key, raw in params.items():
        if key in sm.COMMON_OPTIONS:            # every family's options (a reward_noise spec)
            out[key] = raw
            continue
        if key not in spec:
            written = "" if key in aliases else prefix
            raise UsageError(f"unknown parameter --{written}{key.replace('_', '-')} for family "
                             f"{name!r}; allowed: "
                             f"{', '.join('--' + prefix + k.replace('_', '-') for k in [*spec, *sm.COMMON_OPTIONS])}")
        try:
            out[key] = int(raw) if raw.lstrip("+-").isdigit() else float(raw)
        except ValueError:
            raise UsageError(f"{name}: {spec[key].describe_range(key)}, got {raw!r}") from None
    if aliases:
        # On stdout, first: stderr carries only the one line of an error (bad input found
        # later, e.g. a combination the family refuses, stays one line there).
        resolve_params(name, spec, {k: x for k, x in out.items() if k not in sm.COMMON_OPTIONS})
        bare = aliases[0].replace("_", "-")
        print(f"hint: family parameters are written --{prefix}NAME (--{prefix}{bare}); "
              f"--{bare} is accepted as an alias")
    return out


def _unknown_family(name: str) -> UsageError:
    """'unknown family', with the reason when a plugin of that name was skipped."""
    skipped = [line for line in sm.plugin_errors() if f"family {name!r}" in line]
    return UsageError(f"unknown family {name!r}; "
                      + (skipped[0] if skipped else f"choose one of: {', '.join(sm.FAMILIES)}"))


def cmd_mdp_list(args, extra) -> int:
    if extra:
        raise UsageError(f"unexpected argument {extra[0]!r}")
    for name in sm.FAMILIES:
        first = sm.family_doc(name).strip().splitlines()[0]
        source = sm.family_source(name)
        origin = "" if source.endswith("(built-in)") else f"  [from {source}]"
        print(f"{name}{origin}\n    {first}")
        for key, p in sm.family_params(name).items():
            default = ("required" if p.required else "default derived" if callable(p.default)
                       else f"default {p.default:g}")
            print(f"    --{MDP_PREFIX}{key.replace('_', '-'):<20} [{p.low:g}, {p.high:g}{')' if p.high_open else ']'}"
                  f" {default}: {p.doc}")
    print("every family also takes")
    for key, (default, doc) in sm.COMMON_OPTIONS.items():
        print(f"    --{MDP_PREFIX}{key.replace('_', '-'):<20} default {default}: {doc}")
    for line in sm.plugin_errors():
        print(f"warning: {line}", file=sys.stderr)
    return 0


def cmd_mdp_describe(args, extra) -> int:
    if args.name not in sm.FAMILIES:
        raise _unknown_family(args.name)
    v.in_range("", "epsilon", args.epsilon, 0, 1)
    mdp = sm.make(args.name, seed=args.seed, **_coerce(args.name, _family_overrides(extra)))
    sm.validate(mdp)
    rows = summarize(mdp)
    try:
        diagnostics = hardness(mdp, epsilon=args.epsilon)
    except sm.InvalidMDPError as err:             # e.g. no quadrature for m > 3
        diagnostics = None
        rows.append(("hardness diagnostics", f"not computed: {err}"))
    else:
        rows.extend(diagnostics.rows())
    print(format_rows(rows))
    if args.json is not None:
        record = {"family": mdp.family, "params": dict(mdp.params),
                  "hardness": None if diagnostics is None else diagnostics.as_dict()}
        Path(args.json).write_text(json.dumps(record, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


def _verdict_line(result, width: int) -> str:
    head = f"  {result.claim:<{width}}  "
    if result.error is not None:
        if result.error.startswith("not checked"):
            return f"{head}{result.error} ({result.examples} examples, {result.seconds:.1f} s)"
        return f"{head}{'skipped' if result.examples == 0 else 'error'}: {result.error}"
    worst = f"worst ratio {result.worst.ratio:.6g}" if result.worst is not None else "no ratio"
    covers = ", ".join(f"{kind} {n}" for kind, n in result.covers if n and kind)
    claimed = (f" ({result.checked} with a claim; w: {covers})"
               if result.claim == "pl" else f" (w: {covers})") if covers else ""
    counts = f"{result.examples} examples{claimed}, {result.seconds:.1f} s"
    if result.violation is None:
        return f"{head}holds     {counts}, {worst}"
    v = result.violation
    return f"{head}VIOLATED  {counts}: at {v.where}: {v.text} (ratio {v.ratio:.6g})"


def cmd_mdp_check(args, extra) -> int:
    """Exit 1 when a claim is violated, 0 when none is found, 2 on bad input."""
    import time
    if args.name not in sm.FAMILIES:
        raise _unknown_family(args.name)
    if args.examples is not None and args.seconds is not None:
        raise UsageError("give --examples or --seconds, not both")
    if args.examples is not None:
        v.integer("", "examples", args.examples, 1)
    if args.seconds is not None:
        v.positive("", "seconds", args.seconds)
    v.integer("", "hypothesis_seed", args.hypothesis_seed, 0, v.SEED_MAX)
    fixed = _coerce(args.name, _family_overrides(extra))
    try:
        from synthetic_mdps import testing
    except ImportError as err:
        raise UsageError(f"lmclsvi mdp check needs hypothesis ({err})") from None
    # Fixed parameters are checked before the search: a bad value is one line, exit 2.
    resolve_params(args.name, sm.family_params(args.name), fixed)
    from . import jax64  # noqa: F401  (float64 and the persistent compilation cache)
    examples = testing.DEFAULT_EXAMPLES if args.examples is None and args.seconds is None \
        else args.examples
    budget = f"{args.seconds:g} s per claim" if args.seconds is not None \
        else f"{examples} examples per claim"
    caps = ", ".join(f"{k}<={c}" for k, c in testing.SMALL.items()
                     if k in sm.family_params(args.name) and k not in fixed)
    print(f"mdp check {args.name}: {budget}, Hypothesis seed {args.hypothesis_seed}"
          + (f"; fixed {', '.join(f'{k}={x:g}' for k, x in fixed.items())}" if fixed else "")
          + (f"; sizes drawn up to {caps}" if caps else ""))
    start = time.perf_counter()
    results = testing.check_family(args.name, fixed, max_examples=examples or 0,
                                   seconds=args.seconds, seed=args.hypothesis_seed)
    width = max(len(r.claim) for r in results)
    for result in results:
        print(_verdict_line(result, width))
    violated = [r.claim for r in results if r.violation is not None]
    print(f"{len(violated)} violated ({', '.join(violated) or 'none'}); "
          f"{time.perf_counter() - start:.1f} s")
    return 1 if violated else 0


# ---------------------------------------------------------------------------------------------
# lmclsvi run: options generated from AgentConfig, a regret table, a plot.

def _add_agent_options(parser) -> dict[str, object]:
    """One ``--field-name`` option per ``AgentConfig`` field (except ``agent``)."""
    from .config import AgentConfig
    return add_options(
        parser, AgentConfig, skip=_RUN_OWN_FIELDS,
        title="agent settings (the fields of lmclsvi.AgentConfig; applied to every --agent)",
        description=f"An optional field takes '{NONE_WORDS[0]}' (or '{NONE_WORDS[1]}') for None: "
                    f"the paper's rule in theory mode,\nthe runner's default for that field in "
                    f"tuned mode.")


def _agent_names(values: list[str] | None) -> list[str]:
    """``['lmc-lsvi,random', 'eps-greedy']`` -> ``['lmc-lsvi', 'random', 'eps-greedy']``."""
    from .config import AGENTS, AgentConfig
    names = []
    for value in values or [AgentConfig.agent]:
        for name in value.split(","):
            name = name.strip()
            if not name:
                raise UsageError("agent must be a non-empty name; "
                                 f"choose from: {', '.join(AGENTS)}")
            if name not in names:
                names.append(name)
    return names


def _plot(results: dict, path: Path, title: str) -> list[Path]:
    from lmclsvi.plotting import plot_cumulative_regret   # matplotlib only when plotting
    return plot_cumulative_regret(results, path, title)


def _title(mdp) -> str:
    return (f"{mdp.family} (instance seed {mdp.params['seed']}, S={mdp.n_states}, "
            f"d={mdp.feature_dim}, m={mdp.action_dim}, H={mdp.horizon})")


@dataclasses.dataclass(frozen=True)
class RunSettings:
    """What ``lmclsvi run`` runs, besides the agents' own settings.

    Attributes:
        family: MDP family (``lmclsvi mdp list``).
        mdp_seed: instance seed of the MDP (integer >= 0).
        episodes: episodes K (integer >= 1).
        seeds: number of agent seeds N (integer >= 1); all of them run in one compiled program.
        seed_offset: agent seeds are S, S+1, ..., S+N-1 (integer >= 0, S+N-1 < 2^32).
        out: directory for the plot (created when the plot is written).
    """

    family: str = "pl-bump"
    mdp_seed: int = 0
    episodes: int = 200
    seeds: int = 3
    seed_offset: int = 0
    out: str = "results"

    def __post_init__(self):
        v.choice("", "family", self.family, sm.FAMILIES)
        v.integer("", "mdp_seed", self.mdp_seed, 0, v.SEED_MAX)
        v.integer("", "episodes", self.episodes, 1)
        v.integer("", "seeds", self.seeds, 1, v.SEED_MAX + 1)
        v.integer("", "seed_offset", self.seed_offset, 0, v.SEED_MAX + 1 - self.seeds)
        v.output_dir("out", self.out)


def cmd_run(args, extra) -> int:
    from . import compare
    from .config import AgentConfig
    settings = RunSettings(**option_values(args, args.run_fields))
    params = _coerce(settings.family, _family_overrides(extra), agent_options=True)
    fields = option_values(args, args.agent_fields)
    configs = [AgentConfig(agent=name, **fields) for name in _agent_names(args.agent)]
    mdp = sm.make(settings.family, seed=settings.mdp_seed, **params)
    sm.validate(mdp)
    seeds = list(range(settings.seed_offset, settings.seed_offset + settings.seeds))
    results = compare.run_agents(mdp, configs, settings.episodes, seeds, progress=not args.no_progress)
    print(compare.format_table(results, settings.family))
    if not args.no_plot:
        stem = f"regret_{settings.family}_{'+'.join(c.agent for c in configs)}_K{settings.episodes}"
        written = _plot(results, Path(settings.out) / stem, _title(mdp))
        print("plot: " + ", ".join(str(p) for p in written))
    return 0


def register_mdp(sub) -> None:
    """Add ``mdp`` (list, describe, check) to an argparse subparsers object."""
    mdp = sub.add_parser("mdp", help="synthetic linear MDPs: list families, describe instances, "
                                     "check their claims")
    mdp_sub = mdp.add_subparsers(dest="mdp_command", required=True)
    mdp_sub.add_parser("list", help="families and their parameters").set_defaults(run=cmd_mdp_list)
    describe = mdp_sub.add_parser(
        "describe", help="plan one instance exactly and summarise it",
        description="Plan one instance exactly and print its sizes, V*_1, gap_bound and the "
                    "measured and analytic PL / Lipschitz constants, and its exact hardness "
                    "diagnostics (synthetic_mdps.hardness: the regret of always-centre, the "
                    "best fixed and per-step actions, the myopic and uniform policies, the "
                    "eps-greedy floor, the spread of a* over states). Family parameters are "
                    "given as --mdp-NAME VALUE (see `lmclsvi mdp list`; --NAME is an alias).")
    describe.add_argument("name", help=f"family: one of {', '.join(sm.FAMILIES)}")
    describe.add_argument("--seed", type=int, default=0, help="instance seed (default 0)")
    describe.add_argument("--epsilon", type=float, default=0.1,
                          help="epsilon of the eps-greedy floor diagnostic (default 0.1)")
    describe.add_argument("--json", default=None, metavar="PATH",
                          help="also write the hardness diagnostics to this JSON file")
    describe.set_defaults(run=cmd_mdp_describe)
    check = mdp_sub.add_parser(
        "check", help="property-test a family's claims with Hypothesis",
        description="Search, with Hypothesis and a local optimiser, for a counterexample to "
                    "each claim of the family (validity, the certified maximum, the "
                    "gradient-Lipschitz L, and PL where claimed) on instances drawn over its "
                    "parameter ranges; --mdp-NAME VALUE holds a parameter (--NAME is an "
                    "alias). One verdict line per "
                    "claim. Exit 1 when a claim is violated, 0 when none is found, 2 on bad "
                    "input. Needs hypothesis (the dev extra).")
    check.add_argument("name", help=f"family: one of {', '.join(sm.FAMILIES)}")
    check.add_argument("--examples", type=int, default=None,
                       help="examples per claim (default 30)")
    check.add_argument("--seconds", type=float, default=None,
                       help="instead of --examples: search each claim this long")
    check.add_argument("--hypothesis-seed", type=int, default=0,
                       help="seed of the search (default 0)")
    check.set_defaults(run=cmd_mdp_check)


_RUN_EPILOG = """family parameters:
  --mdp-NAME VALUE      any parameter of the chosen family, e.g. --mdp-n-states 10
                        --mdp-horizon 5 (the list, ranges and defaults: `lmclsvi mdp list`;
                        the same form as `lmclsvi mdp describe / check`; --NAME is an alias)

output:
  A table with, per agent, the final cumulative (exact expected) regret, mean ± std over
  seeds, its ratio to d^1.5 H^1.5 sqrt(T) at T = K H, and wall time; a plot of cumulative
  regret vs episode (mean line, min-max band over seeds, the sqrt(T) reference scaled to end at
  the first agent's mean) as OUT/regret_FAMILY_AGENTS_KK.png and .pdf.

examples:
  lmclsvi run --family pl-bump --agent lmc-lsvi,eps-greedy,random --episodes 300 --seeds 3
  lmclsvi run --family pl-bump --agent lmc-lsvi --mode theory --episodes 100 --seeds 2
  lmclsvi run --family chain --mdp-n-states 6 --agent lmc-lsvi --ascent-steps 20 --lmc-steps 30

Bad input (unknown family, agent, option or parameter, a value out of range, theory mode on
a family without PL constants, a diverged sampler) exits 2 with one line naming the field.
"""


def register_run(sub) -> None:
    """Add ``run`` to an argparse subparsers object."""
    from .config import AGENTS, AgentConfig     # JAX: only when `run` is the command
    run = sub.add_parser(
        "run", help="run agents on one synthetic MDP: regret table and plot",
        description="Run one or more agents (Algorithm 3 = lmc-lsvi, or a baseline) on one\n"
                    "synthetic linear MDP for K episodes and N seeds (all seeds in one compiled\n"
                    "program) and measure their exact expected regret; every agent sees the same\n"
                    "MDP and the same seeds.",
        epilog=_RUN_EPILOG, formatter_class=HelpFormatter, allow_abbrev=False)
    run.add_argument("--agent", action="append", metavar="NAME[,NAME]",
                     help=f"agent, repeatable or comma-separated: {', '.join(AGENTS)} "
                          f"(default {AgentConfig.agent}; lmc-lsvi is Algorithm 3)")
    run.add_argument("--no-plot", action="store_true", help="print the table only")
    run.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    run_fields = add_options(run, RunSettings, title="what to run")
    run.set_defaults(run=cmd_run, run_fields=run_fields, agent_fields=_add_agent_options(run))

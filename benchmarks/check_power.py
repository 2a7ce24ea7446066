"""Detection power of ``lmclsvi mdp check``: how often, and how fast, the default search finds
a planted, localised error, and that it flags none of the honest twins.

    nice -n 10 .venv/bin/python benchmarks/check_power.py [--seeds 20] [--area 0.05]
                                     [--rows NAME ...] [--no-panel] [--no-families]

1. The panel (``synthetic_mdps.testing.planted.panel()``): mu claimed 1.5x too large / L
   claimed 1.5x too small on a corner and on an interior disc covering 5% of the box, at m = 1
   and 2, and at one state of S = 20; each with its honest twin (the true, tight constant).
   Every row runs ``check_family(name, seed=s, claims=(claim,))`` at the default budget for
   Hypothesis seeds 0..N-1, in this one process (the JAX programs of a shape compile once).
   Per row: how many seeds found a confirmed violation, the median examples and seconds
   until the first one (search only; shrinking is not counted), the largest seconds of a
   whole search, and the fraction of the box (of the states, for the one-state rows) where
   the planted claim fails (on a 2001-point or 201^2 grid of one instance at a weight with
   kappa > 0).
2. The default ``check_family(name)`` of every built-in and example family,
   Hypothesis seed 0: seconds per claim, the worst ratio, and violations (there must be none).

Writes docs/benchmarks/check_power.json (harness) and prints the markdown table of
docs/user-families.md.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import harness
import lmclsvi.jax64  # noqa: F401  (float64 and the persistent compilation cache)
import synthetic_mdps as sm
from synthetic_mdps import testing
from synthetic_mdps.testing import planted
from synthetic_mdps.testing.points import hessian_norms, lipschitz_limit, pl_scores

FAMILIES = ("pl-bump", "multimodal", "chain", "random", "pl-quadratic", "pl-curved", "bowl",
            "softmax-simplex")


def failing_fraction(row: planted.Planted) -> float:
    """Where the claim of ``row`` fails: a fraction of the box (radial rows) or of the states
    (one-state rows), at one instance (seed 0, d = 4, H = 1), each state x at the weight
    w = (q(x) - p(x)) / |q(x) - p(x)|^2 (kappa = 1 there; near the maximiser a violation is
    within the slack 1e-9 (1 + |Q*|) and does not count)."""
    name = row.family.name
    m = row.family.params["action_dim"].high if "one-state" not in name else 1
    mdp = sm.make(name, seed=0, feature_dim=4, horizon=1, action_dim=m)
    fm = mdp.feature_map
    n = 2001 if m == 1 else 201
    axis = np.linspace(-1, 1, n)
    grid = np.stack(np.meshgrid(*([axis] * m), indexing="ij"), -1).reshape(-1, m)
    fails = []
    for x in range(mdp.n_states):
        w = (fm.q[x] - fm.p[x]) / ((fm.q[x] - fm.p[x]) ** 2).sum()     # kappa(x, w) = 1
        xs = np.full(len(grid), x)
        if row.claim == "pl":
            fails.append(pl_scores(mdp, w, fm.pl_constant(w), fm.maximize(w).values, xs,
                                   grid) > 1)
        else:
            limit = lipschitz_limit(fm.lipschitz_bound(w)[x]) * (1 + 1e-6)
            fails.append(hessian_norms(mdp, w, xs, grid) > limit)
    fails = np.array(fails)
    if "one-state" in name:
        return float(fails.any(axis=1).sum() / mdp.n_states)
    return float(fails.mean())


def power(run: harness.Run, rows, seeds: int) -> None:
    for row in rows:
        name = row.family.name
        found_n, found_s, whole_s, worst = [], [], [], []
        for seed in range(seeds):
            result, = testing.check_family(name, seed=seed, claims=(row.claim,))
            whole_s.append(result.seconds)
            worst.append(result.worst.ratio if result.worst is not None else float("nan"))
            if result.violation is not None:
                found_n.append(result.examples)
                found_s.append(result.found_seconds)
        fraction = failing_fraction(row) if not row.honest else 0.0
        out = run.row("panel", family=name, claim=row.claim, honest=row.honest,
                      error=row.error, seeds=seeds, found=len(found_n),
                      median_examples=statistics.median(found_n) if found_n else None,
                      median_seconds=statistics.median(found_s) if found_s else None,
                      max_search_seconds=max(whole_s), max_worst_ratio=max(worst),
                      failing_fraction=fraction, examples_to_find=found_n)
        print(f"{name:<28} {row.claim:<9} found {out['found']:>2}/{seeds}"
              f"  median examples {out['median_examples']}  median s "
              f"{out['median_seconds'] and round(out['median_seconds'], 2)}"
              f"  max search s {max(whole_s):.1f}  worst ratio {max(worst):.6g}"
              f"  fails on {fraction:.3f}", flush=True)


def families(run: harness.Run) -> None:
    for family in FAMILIES:
        start = time.perf_counter()
        results = testing.check_family(family)
        total = time.perf_counter() - start
        run.row("families", family=family, total_s=total,
                claims={r.claim: dict(seconds=r.seconds, examples=r.examples,
                                      worst=r.worst.ratio if r.worst else None,
                                      violated=r.violation is not None, error=r.error)
                        for r in results})
        print(f"{family:<16} {total:6.1f} s  " + "  ".join(
            f"{r.claim} {r.seconds:.1f} s " + (r.error or ("VIOLATED" if r.violation else
                                                        f"worst {r.worst.ratio:.3g}"))
            for r in results), flush=True)


def markdown(results: dict) -> str:
    lines = ["| planted error | claim | fails on | found (of seeds) | median examples | "
             "median s to find | longest search, s | honest twin: flagged | twin's worst "
             "ratio | twin's longest search, s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    rows = results.get("panel", [])
    twins = {(r["error"], r["claim"]): r for r in rows if r["honest"]}
    for r in rows:
        if r["honest"]:
            continue
        twin = twins.get((r["error"], r["claim"]))
        share = (f"{r['failing_fraction']:.0%} of the states" if "one-state" in r["family"]
                 else f"{r['failing_fraction']:.1%} of the box")
        lines.append(
            f"| {r['error']} | {r['claim']} | {share} | {r['found']} / {r['seeds']} | "
            f"{'' if r['median_examples'] is None else format(r['median_examples'], 'g')} | "
            f"{'' if r['median_seconds'] is None else format(r['median_seconds'], '.2f')} | "
            f"{r['max_search_seconds']:.1f} | "
            + (f"{twin['found']} / {twin['seeds']} | {twin['max_worst_ratio']:.6g} | "
               f"{twin['max_search_seconds']:.1f} |" if twin else "| | |"))
    return "\n".join(lines)


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--seeds", type=int, default=20, help="Hypothesis seeds per row")
    parser.add_argument("--area", type=float, default=planted.AREA,
                        help="fraction of the box the regional errors cover (default 0.05)")
    parser.add_argument("--rows", nargs="*", default=None, metavar="FAMILY",
                        help="only these panel families (default: all)")
    parser.add_argument("--no-families", action="store_true",
                        help="skip part 2 (the default check of every built-in and example "
                             "family)")
    parser.add_argument("--no-panel", action="store_true", help="skip part 1 (the panel)")
    args = parser.parse_args()
    everything = planted.panel(args.area)
    rows = [r for r in everything if args.rows is None or r.family.name in args.rows]
    for row in everything:
        sm.register_family(row.family)
    with harness.Run("check_power", args) as run:
        if not args.no_panel:
            power(run, rows, args.seeds)
            print(markdown(run.results))
        if not args.no_families:
            families(run)


if __name__ == "__main__":
    main()

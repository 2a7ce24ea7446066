"""What Theorem C.10's assumptions buy, from a store of the ``assumptions`` preset: tables of
the t* study, the trap study and theory mode (``presets_rl`` explains the studies).

    python -m lmclsvi.assumptions --store results/assumptions.sqlite \
        --json docs/results/assumptions_report.json --csv docs/results/assumptions_curves.csv

(the figures are drawn from those two files: ``python -m paper_figures.assumptions``).

* ``tstar_rows``: per (t*, start rule), and for the certified argmax beside them: the final
  regret and the T-exponents with hierarchical CIs (``analysis.setting_report``), Prop. C.3's
  t* per step where it is the rule, and the ascent's exact optimisation gap
  (``episode.EpisodeOutput.ascent_gap``): its mean over the first and the last eighth of the
  episodes, with a hierarchical CI on the last.
* ``trap_rows``: per agent on far-trap, the same numbers, and per instance the ratio of its
  final regret to the certified argmax's.
* ``smallest_rate_t_star``: the smallest t* (per start rule) whose curve-exponent CI
  contains 0.5.
* ``d_headroom``: per budget K and agent on ``lower-bound``, the final regret and its ratio to
  the exact always-centre regret (``lower_bound.regret_bounds``) at each d, and the d-exponents
  of both (log-log slope over d, hierarchical CI: every d's instances, then their seeds,
  resampled independently). ``d_headroom_alg3_over_exact_ts``: per K, Algorithm 3's final
  regret over exact-posterior TS's at each d and its d-exponent (the two agents' instances
  resampled together: they ran on the same instances).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict

import numpy as np

from .analysis import group_runs, group_settings, setting_report
from .exponents import N_BOOTSTRAP, hierarchical_bootstrap, hierarchical_replicates, loglog_slope
from lab.cli import refuse_extra, run_program
from lab.validation import InputError

from .results import Store

KEPT = ("label", "agent", "K", "instances", "seeds_per_instance", "final_regret",
        "final_regret_ci", "exponent_T_curve", "exponent_T_curve_ci",
        "exponent_T_curve_ci_halfwidth", "exponent_T_increments", "exponent_T_increments_ci",
        "exponent_T_increments_ci_halfwidth", "regret_per_episode_last_eighth")


def _setting_rows(runs) -> dict[str, dict]:
    """label -> the kept numbers of ``setting_report`` (one setting per label), with each
    instance's final regret."""
    rows = {}
    for st in group_settings(group_runs(runs)):
        rep = setting_report(st)
        rows[st.label] = {k: v for k, v in rep.items() if k in KEPT} | {
            "per_instance_final": {p["mdp_seed"]: p["final_regret"] for p in rep["per_instance"]}}
    return rows


def _gap_summary(runs) -> dict:
    """The ascent's optimisation gap over (instances, seeds): mean over the first and the last
    eighth of the episodes (hierarchical CI on the last), and the max over the last eighth."""
    by_instance: dict[int, list] = defaultdict(list)
    for r in sorted(runs, key=lambda r: r.seed):
        by_instance[r.mdp_params["seed"]].append(r)
    gaps = np.stack([np.stack([r.diagnostics["ascent_gap"] for r in rs])
                     for _, rs in sorted(by_instance.items())])                  # (inst, seeds, K)
    eighth = max(gaps.shape[-1] // 8, 1)
    first, last = gaps[..., :eighth].mean(axis=-1), gaps[..., -eighth:].mean(axis=-1)
    value, ci = hierarchical_bootstrap(last[..., None], lambda c: c[0])
    worst = max(float(r.diagnostics["ascent_gap_max"][-eighth:].max()) for r in runs)
    return {"gap_first_eighth": float(first.mean()), "gap_last_eighth": value,
            "gap_last_eighth_ci": ci, "gap_max_last_eighth": worst}


def _prop_c3_steps(runs) -> dict:
    """Prop. C.3's t* per step h, over the instances: min and max (it depends on L / mu)."""
    steps = np.stack([r.diagnostics["ascent_steps"][0] for r in runs])      # (runs, H)
    return {"t_star_per_h_min": steps.min(axis=0).tolist(),
            "t_star_per_h_max": steps.max(axis=0).tolist()}


CURVE_POINTS = 120          # log-spaced episodes of the committed curves


def _curves(runs, label: str) -> list[dict]:
    """The instance-mean of the seed-mean cumulative regret (with its min and max over
    instances) at ``CURVE_POINTS`` log-spaced episodes, and the ascent's mean optimisation
    gap over the episodes since the previous point, where recorded."""
    by_seed: dict[int, list] = defaultdict(list)
    for r in runs:
        by_seed[r.mdp_params["seed"]].append(r)
    K = runs[0].n_episodes
    points = np.unique(np.geomspace(1, K, CURVE_POINTS).astype(int))
    cum = np.stack([np.mean([np.cumsum(r.regret) for r in rs], axis=0)
                    for rs in by_seed.values()])                                 # (inst, K)
    gap = None
    if "ascent_gap" in runs[0].diagnostics:
        gap = np.mean([r.diagnostics["ascent_gap"] for r in runs], axis=0)       # (K,)
    out, start = [], 0
    for k in points:
        row = {"study": label.split(":", 1)[0], "label": label, "episode": int(k),
               "regret_mean": float(cum[:, k - 1].mean()), "regret_min": float(cum[:, k - 1].min()),
               "regret_max": float(cum[:, k - 1].max()),
               "gap_mean": "" if gap is None else float(gap[start:k].mean())}
        out.append(row)
        start = k
    return out


def study_rows(store: Store, sweep: str, study: str, curves: list | None = None) -> list[dict]:
    """One row per label of ``study``, loading one label's runs at a time (their curves are
    large: K = 64,000 episodes x H diagnostics per run)."""
    labels = sorted({row[1] for row in store.summary() if row[0] == sweep
                     and str(row[1]).startswith(study + ":")})
    rows = []
    for label in labels:
        runs = store.runs(sweep, label=label)
        row = _setting_rows(runs)[label]
        cfg = runs[0].agent_config
        row.update(ascent_steps=cfg.get("ascent_steps"), ascent_init=cfg.get("ascent_init"),
                   ascent_starts=cfg.get("ascent_starts"), lmc_sampler=cfg.get("lmc_sampler"),
                   beta_rule=cfg.get("beta_rule"), mode=cfg.get("mode"))
        if "ascent_gap" in runs[0].diagnostics:
            row.update(_gap_summary(runs))
        if cfg.get("ascent_steps") == "prop-c3" or cfg.get("mode") == "theory":
            row.update(_prop_c3_steps(runs))
        rows.append(row)
        if curves is not None:
            curves.extend(_curves(runs, label))
        del runs
    return rows


def smallest_rate_t_star(rows: list[dict]) -> dict:
    """Per start rule, the smallest fixed t* whose curve-exponent CI contains 0.5 (None: none
    does), and whether Prop. C.3's t* does."""
    out = {}
    for init in sorted({r["ascent_init"] for r in rows if r["agent"] == "lmc-lsvi"}):
        mine = [r for r in rows if r["agent"] == "lmc-lsvi" and r["ascent_init"] == init]
        contains = lambda r: r["exponent_T_curve_ci"][0] <= 0.5 <= r["exponent_T_curve_ci"][1]
        fixed = sorted((r for r in mine if isinstance(r["ascent_steps"], int)),
                       key=lambda r: r["ascent_steps"])
        first = next((r["ascent_steps"] for r in fixed if contains(r)), None)
        prop = [contains(r) for r in mine if r["ascent_steps"] == "prop-c3"]
        out[init] = {"smallest_fixed_t_star_with_rate": first,
                     "prop_c3_ci_contains_half": prop[0] if prop else None}
    return out


def trap_ratios(rows: list[dict], reference: str = "certified") -> dict:
    """Per gradient agent, per instance: its final regret over the reference agent's (the
    first label containing ``reference``)."""
    ref = next((r for r in rows if reference in r["label"]), None)
    if ref is None:
        return {}
    out = {}
    for r in rows:
        if r["agent"] != "lmc-lsvi":
            continue
        out[r["label"]] = {str(seed): r["per_instance_final"][seed] / ref["per_instance_final"][seed]
                           for seed in r["per_instance_final"]}
    return out


def exponent_in_d(dims, values, statistic=lambda mean: mean[0]) -> tuple[float, tuple]:
    """Log-log slope over ``dims`` of ``statistic`` of each d's instance-mean, with a 95%
    percentile CI from ``N_BOOTSTRAP`` hierarchical replicates (each d's instances, then their
    seeds, drawn independently, one generator in d order).

    values: per d, (instances, seeds, P). statistic: (P,) -> float, e.g. the final regret
    (P = 1) or the ratio of two agents' (P = 2: ``mean[0] / mean[1]``)."""
    xs = np.asarray(dims, dtype=float)
    slope = loglog_slope(xs, np.array([statistic(v.mean(axis=(0, 1))) for v in values]))
    rng = np.random.default_rng(0)
    reps = np.stack([[statistic(r) for r in hierarchical_replicates(v, N_BOOTSTRAP, rng)]
                     for v in values], axis=1)                                   # (n, len(dims))
    boot = np.array([loglog_slope(xs, y) for y in reps])
    boot = boot[np.isfinite(boot)]
    return float(slope), (float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975)))


def _finals(store: Store, sweep: str, label: str) -> dict[tuple[int, int], dict]:
    """(K, d) -> the instance seeds, their exact always-centre regrets and the final regret
    (instances, seeds, 1) of ``label``'s runs (regret only: the diagnostics are not read)."""
    import synthetic_mdps as sm
    from synthetic_mdps.families.lower_bound import regret_bounds

    by: dict[tuple[int, int], dict[int, list]] = defaultdict(lambda: defaultdict(list))
    params = {}
    for r in store.runs(sweep, diagnostics=False, label=label):
        by[(r.n_episodes, r.feature_dim)][r.mdp_params["seed"]].append((r.seed, r.regret.sum()))
        params[(r.n_episodes, r.feature_dim, r.mdp_params["seed"])] = r.mdp_params
    out = {}
    for (K, d), per_seed in sorted(by.items()):
        seeds = sorted(per_seed)
        finals = np.array([[v for _, v in sorted(per_seed[s])] for s in seeds])[..., None]
        centre = np.array([regret_bounds(sm.make("lower-bound", **params[(K, d, s)])).centre
                           for s in seeds])
        first = params[(K, d, seeds[0])]
        out[(K, d)] = {"mdp_seeds": seeds, "finals": finals, "centre": centre,
                       "gap_scale": first["gap_scale"], "H": first["horizon"]}
    return out


def d_headroom_rows(store: Store, sweep: str, study: str = "d-headroom") -> tuple[list, list]:
    """Per (K, agent): the final regret and its ratio to the exact always-centre regret at each
    d, and both d-exponents; per K, Algorithm 3 over exact-posterior TS (module docstring)."""
    agents = {row[1]: row[3] for row in store.summary()          # label -> agent kind
              if row[0] == sweep and str(row[1]).startswith(study + ":")}
    labels = sorted(agents)
    data = {label: _finals(store, sweep, label) for label in labels}
    rows, relative = [], []
    for K in sorted({K for per in data.values() for K, _ in per}):
        for label in labels:
            cells = sorted((d, c) for (k, d), c in data[label].items() if k == K)
            dims = [d for d, _ in cells]
            per_d = []
            for d, c in cells:
                final, final_ci = hierarchical_bootstrap(c["finals"], lambda m: m[0])
                ratio, ratio_ci = hierarchical_bootstrap(c["finals"] / c["centre"][:, None, None],
                                                         lambda m: m[0])
                per_d.append({"d": d, "final_regret": final, "final_regret_ci": final_ci,
                              "centre_regret": float(c["centre"].mean()),
                              "ratio_to_centre": ratio, "ratio_to_centre_ci": ratio_ci,
                              "instances": len(c["mdp_seeds"]),
                              "seeds_per_instance": c["finals"].shape[1]})
            row = {"K": K, "label": label, "agent": agents[label],
                   "gap_scale": cells[0][1]["gap_scale"], "H": cells[0][1]["H"], "per_d": per_d}
            if len(dims) >= 2:
                finals = [c["finals"] for _, c in cells]
                ratios = [c["finals"] / c["centre"][:, None, None] for _, c in cells]
                e, ci = exponent_in_d(dims, finals)
                er, er_ci = exponent_in_d(dims, ratios)
                centre = loglog_slope(np.array(dims, float),
                                      np.array([c["centre"].mean() for _, c in cells]))
                row.update(exponent_d=e, exponent_d_ci=ci, exponent_d_ci_halfwidth=(ci[1] - ci[0]) / 2,
                           exponent_d_ratio_to_centre=er, exponent_d_ratio_to_centre_ci=er_ci,
                           centre_exponent_d=float(centre))
            rows.append(row)
        alg3 = [lb for lb in labels if agents[lb] == "lmc-lsvi"]
        exact = [lb for lb in labels if agents[lb] == "lmc-lsvi-exact"]
        for a, b in ((a, b) for a in alg3 for b in exact):
            dims = sorted(d for (k, d) in data[a] if k == K and (k, d) in data[b])
            pairs = []
            for d in dims:
                ca, cb = data[a][(K, d)], data[b][(K, d)]
                if ca["mdp_seeds"] != cb["mdp_seeds"]:
                    raise InputError(f"{a} and {b} ran on different instances at d = {d}, K = {K}")
                pairs.append(np.concatenate([ca["finals"], cb["finals"]], axis=-1))
            per_d = []
            for d, v in zip(dims, pairs):
                ratio, ci = hierarchical_bootstrap(v, lambda m: m[0] / m[1])
                per_d.append({"d": d, "ratio": ratio, "ratio_ci": ci})
            entry = {"K": K, "learner": a, "reference": b, "per_d": per_d}
            if len(dims) >= 2:
                e, ci = exponent_in_d(dims, pairs, lambda m: m[0] / m[1])
                entry.update(exponent_d=e, exponent_d_ci=ci)
            relative.append(entry)
    return rows, relative


def report(store: Store, sweep: str = "assumptions", curves: list | None = None) -> dict:
    """The four studies' tables; ``curves``, a list, receives the T studies' curves' rows."""
    tstar = study_rows(store, sweep, "tstar", curves)
    trap = study_rows(store, sweep, "trap", curves)
    theory = study_rows(store, sweep, "T-theory", curves)
    d_rows, d_relative = d_headroom_rows(store, sweep)
    return {"sweep": sweep, "tstar": tstar, "tstar_rate": smallest_rate_t_star(tstar),
            "trap": trap, "trap_ratio_to_certified": trap_ratios(trap), "theory": theory,
            "d_headroom": d_rows, "d_headroom_alg3_over_exact_ts": d_relative}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m lmclsvi.assumptions",
        description="Tables of the assumption study (t* and the start rule, PL against a trap, "
                    "theory mode, the d-exponent with headroom) from a store of the "
                    "'assumptions' preset.")
    parser.add_argument("--store", default="results/assumptions.sqlite")
    parser.add_argument("--sweep", default="assumptions")
    parser.add_argument("--json", metavar="PATH", help="write the tables as JSON here")
    parser.add_argument("--csv", metavar="PATH", help="write the curves as CSV here")
    parser.set_defaults(run=_run)
    return parser


def _run(args, extra) -> int:
    refuse_extra(extra)
    curves: list = []
    with Store(args.store, readonly=True) as store:
        rep = report(store, args.sweep, curves)
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(curves[0]) if curves else ["study"])
            writer.writeheader()
            writer.writerows(curves)
    if args.json:
        with open(args.json, "w") as f:
            f.write(json.dumps(rep, indent=1, default=float) + "\n")
    for part in ("tstar", "trap", "theory"):
        for r in rep[part]:
            gap = f", gap last 1/8 {r['gap_last_eighth']:.2e}" if "gap_last_eighth" in r else ""
            print(f"{r['label']:<60} final {r['final_regret']:9.1f}  exponent "
                  f"{r['exponent_T_curve']:.2f} [{r['exponent_T_curve_ci'][0]:.2f}, "
                  f"{r['exponent_T_curve_ci'][1]:.2f}]{gap}")
    for r in rep["d_headroom"]:
        ratios = " / ".join(f"{p['ratio_to_centre']:.2f}" for p in r["per_d"])
        exponent = (f"exponent in d {r['exponent_d']:.2f} [{r['exponent_d_ci'][0]:.2f}, "
                    f"{r['exponent_d_ci'][1]:.2f}], of the ratio "
                    f"{r['exponent_d_ratio_to_centre']:.2f}" if "exponent_d" in r else "")
        print(f"{r['label']:<52} K={r['K']:<6} ratio to centre {ratios}  {exponent}")
    for r in rep["d_headroom_alg3_over_exact_ts"]:
        ratios = " / ".join(f"{p['ratio']:.2f}" for p in r["per_d"])
        exponent = (f", exponent in d {r['exponent_d']:.2f} [{r['exponent_d_ci'][0]:.2f}, "
                    f"{r['exponent_d_ci'][1]:.2f}]" if "exponent_d" in r else "")
        print(f"Alg. 3 / exact TS, K={r['K']}: {ratios}{exponent}")
    return 0


def main(argv=None) -> int:
    return run_program(_parser, argv)


if __name__ == "__main__":
    sys.exit(main())

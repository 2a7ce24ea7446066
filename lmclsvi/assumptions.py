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
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict

import numpy as np

from .analysis import group_runs, group_settings, setting_report
from .exponents import hierarchical_bootstrap
from lab.cli import run_program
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


def report(store: Store, sweep: str = "assumptions", curves: list | None = None) -> dict:
    """The three studies' tables; ``curves``, a list, receives their curves' rows."""
    tstar = study_rows(store, sweep, "tstar", curves)
    trap = study_rows(store, sweep, "trap", curves)
    theory = study_rows(store, sweep, "T-theory", curves)
    return {"sweep": sweep, "tstar": tstar, "tstar_rate": smallest_rate_t_star(tstar),
            "trap": trap, "trap_ratio_to_certified": trap_ratios(trap), "theory": theory}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m lmclsvi.assumptions",
        description="Tables of the assumption study (t* and the start rule, PL against a trap, "
                    "theory mode) from a store of the 'assumptions' preset.")
    parser.add_argument("--store", default="results/assumptions.sqlite")
    parser.add_argument("--sweep", default="assumptions")
    parser.add_argument("--json", metavar="PATH", help="write the tables as JSON here")
    parser.add_argument("--csv", metavar="PATH", help="write the curves as CSV here")
    parser.set_defaults(run=_run)
    return parser


def _run(args, extra) -> int:
    if extra:
        raise InputError(f"unrecognized arguments: {' '.join(extra)}")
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
    return 0


def main(argv=None) -> int:
    return run_program(_parser, argv)


if __name__ == "__main__":
    sys.exit(main())

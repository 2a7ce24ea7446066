"""Regret-scaling analysis of stored runs: what ``lmclsvi report`` prints.

Theorem C.10: Regret(K) <= C d^{3/2} H^{3/2} sqrt(T) (up to logs), T = K H. Its predictions,
stated at the quantity we can vary:

* along one run (T = k H, k = 1..K): cumulative regret ~ T^{1/2}, exponent 0.5;
* across d at fixed K and H: ~ d^{3/2}, exponent 1.5;
* across H at fixed K and d: d^{3/2} H^{3/2} sqrt(K H) = d^{3/2} H^2 sqrt(K), exponent 2.0
  (NOT 1.5: fixing K rather than T adds H^{1/2}).

A bound predicts an upper envelope, so a measured exponent below the theorem's is consistent
with it; one whose confidence interval lies above it contradicts the rate (at these sizes).
Confidence intervals are percentile bootstraps over seeds (2000 resamples, fixed generator).
The estimators (three of the exponent in T, the bootstraps, the verdicts) are
``lmclsvi.exponents``; this module groups the stored runs and assembles the report.

Many instances. A setting run on several instances (``mdp_seed`` a list or range in the sweep
file) is one ``Setting``: its instances' groups of seeds. The report gives each exponent and the
final regret of the instance-mean curve with a hierarchical bootstrap CI (resample instances,
then seeds within each resampled instance: the spread between instances counts, not only the
one between seeds), next to the per-instance numbers; the d and H exponents of such settings
resample every setting of the fit that way. Studies with a ``lmc-lsvi`` or ``lmc-lsvi-exact``
agent and ``eps-greedy`` or ``bandit-ts`` baselines also get their crossovers: the episode
after which the learner's instance-mean regret stays below the baseline's, with a hierarchical
bootstrap CI, and the final comparison instance by instance.

Beside the upper bound, the minimax lower bound where the literature gives one: for linear
(mixture) MDPs with per-step rewards in [0, 1], Omega(d H sqrt(T)), T = K H (Zhou, Gu &
Szepesvari 2021, "Nearly minimax optimal RL for linear mixture MDPs", COLT; LSVI-UCB++ of He et
al. 2023 attains d sqrt(H^3 K) = d H sqrt(T) for linear MDPs), i.e. exponents T 0.5, d 1.0 and
H (fixed K) 1.5. A lower bound is worst-case over instances: one instance may sit below it.
"""

from __future__ import annotations

import json
from collections import defaultdict

import numpy as np

from .exponents import (N_BOOTSTRAP, bootstrap_ci, bound_ratio, ci_halfwidth, curve_episodes,
                        exponent_across, exponent_in_T, exponent_in_T_curve,
                        exponent_in_T_increments, fixed_params, hierarchical_bootstrap,
                        hierarchical_replicates, increments_exponent, loglog_slope,
                        rate_verdict, ratio_verdict)
from .groups import Group, Setting, group_runs, group_settings  # noqa: F401 (the report's API)
from .hardness_report import format_hardness, setting_hardness
from .results import RunRecord

THEOREM_EXPONENT = {"T": 0.5, "d": 1.5, "H": 2.0}
LOWER_BOUND_EXPONENT = {"T": 0.5, "d": 1.0, "H": 1.5}     # Omega(d H sqrt(T)), T = K H


def setting_report(st: Setting) -> dict:
    """One setting over its instances: final regret, the exponents in T (instance-mean curve,
    hierarchical CIs) and the per-instance numbers."""
    K, H = st.n_episodes, st.horizon
    edges = curve_episodes(K)
    at_edges = st.at(edges)
    final, final_ci = hierarchical_bootstrap(st.at([K]), lambda c: c[0])
    curve, curve_ci = hierarchical_bootstrap(at_edges, lambda c: loglog_slope(H * edges, c))
    if len(edges) >= 3:
        inc, inc_ci = hierarchical_bootstrap(at_edges, lambda c: increments_exponent(edges, c))
    else:
        inc, inc_ci = float("nan"), (float("nan"), float("nan"))
    per_instance = []
    for g, values in zip(st.instances, at_edges):
        mean = values.mean(axis=0)
        per_instance.append({
            "mdp_seed": g.mdp_params["seed"], "final_regret": float(g.cumulative[:, -1].mean()),
            "exponent_T_increments": (increments_exponent(edges, mean) if len(edges) >= 3
                                      else float("nan"))})
    last_window = (st.mean_curve()[-1] - st.mean_curve()[max(0, K - K // 8) - 1]) / max(K // 8, 1)
    return {"sweep": st.sweep, "label": st.label, "family": st.family,
            "agent": st.agent_config["agent"], "mode": st.agent_config["mode"],
            "d": st.feature_dim, "H": H, "K": K, "instances": len(st.instances),
            "mdp_seeds": st.mdp_seeds, "seeds_per_instance": st.instances[0].cumulative.shape[0],
            "final_regret": final, "final_regret_ci": final_ci,
            "regret_per_episode_last_eighth": float(last_window),
            "exponent_T_curve": curve, "exponent_T_curve_ci": curve_ci,
            "exponent_T_curve_ci_halfwidth": ci_halfwidth(curve_ci),
            "exponent_T_increments": inc, "exponent_T_increments_ci": inc_ci,
            "exponent_T_increments_ci_halfwidth": ci_halfwidth(inc_ci),
            "exponent_T_increments_verdict": rate_verdict(inc, inc_ci, THEOREM_EXPONENT["T"]),
            "per_instance": per_instance}


LEARNERS = ("lmc-lsvi", "lmc-lsvi-exact")        # whose crossovers the report gives
BASELINES = ("eps-greedy", "bandit-ts")          # ... against these
CROSSING_POINTS = 256                            # log-spaced episodes of the crossing's CI


def crossovers(settings: list[Setting]) -> list[dict]:
    """Each learner of ``LEARNERS`` (tuned) against each ``BASELINES`` setting of the same
    study, instance set and K: the episode from which its instance-mean cumulative regret stays
    below the baseline's (None if it never does), with a hierarchical-bootstrap 95% CI
    (``crossing_interval``), the same per instance, and the final comparison instance by
    instance."""
    out = []
    key = lambda st: (st.sweep, st.study, st.family, json.dumps(st.mdp_params, sort_keys=True),
                      st.n_episodes, tuple(st.mdp_seeds))
    for alg in settings:
        if alg.agent_config["agent"] not in LEARNERS or alg.agent_config["mode"] != "tuned":
            continue
        for base in settings:
            if base.agent_config["agent"] not in BASELINES or key(base) != key(alg):
                continue
            per = []
            for a, b in zip(alg.instances, base.instances):
                per.append({"mdp_seed": a.mdp_params["seed"],
                            "learner_final": float(a.cumulative[:, -1].mean()),
                            "baseline_final": float(b.cumulative[:, -1].mean()),
                            "crossing_episode": _stays_below(a.cumulative.mean(0),
                                                             b.cumulative.mean(0))})
            ci, never = crossing_interval(alg, base)
            out.append({"sweep": alg.sweep, "study": alg.study, "family": alg.family,
                        "K": alg.n_episodes, "learner": alg.label,
                        "learner_agent": alg.agent_config["agent"], "baseline": base.label,
                        "crossing_episode": _stays_below(alg.mean_curve(), base.mean_curve()),
                        "crossing_episode_ci": ci, "never_fraction": never,
                        "learner_below_on": sum(p["learner_final"] < p["baseline_final"]
                                                for p in per),
                        "instances": len(per), "per_instance": per})
    return out


def crossing_interval(alg: Setting, base: Setting, n: int = N_BOOTSTRAP,
                      seed: int = 0) -> tuple[tuple[float, float], float]:
    """A 95% CI of the crossing episode of ``alg``'s instance-mean curve under ``base``'s, and
    the fraction of replicates in which it never stays below.

    The two agents' curves are resampled together (``hierarchical_replicates`` of both side by
    side): the same instances for both, since they are paired, and the same seed indices,
    which pairs runs that are independent anyway. Each replicate's crossing is found on
    ``CROSSING_POINTS`` log-spaced episodes (a resolution of about 3%); one that never
    crosses counts as K + 1, so a CI reaching K + 1 says the crossing is not established.
    Settings with different numbers of seeds get no CI (NaN)."""
    K = alg.n_episodes
    edges = np.unique(np.round(np.geomspace(1, K, CROSSING_POINTS)).astype(int))
    a, b = alg.at(edges), base.at(edges)                       # (instances, seeds, P)
    if a.shape != b.shape:
        return (float("nan"), float("nan")), float("nan")
    both = hierarchical_replicates(np.concatenate([a, b], axis=-1), n,
                                   np.random.default_rng(seed))
    P = len(edges)
    crossings = np.array([_grid_crossing(edges, r[:P], r[P:], K) for r in both])
    ci = (float(np.quantile(crossings, 0.025)), float(np.quantile(crossings, 0.975)))
    return ci, float(np.mean(crossings > K))


def _grid_crossing(edges: np.ndarray, curve: np.ndarray, other: np.ndarray, K: int) -> int:
    """The first grid episode from which ``curve < other`` at every later grid point (K + 1
    if never)."""
    at = _stays_below(curve, other)
    return K + 1 if at is None else int(edges[at - 1])


def _stays_below(curve: np.ndarray, other: np.ndarray) -> int | None:
    """The first 1-based episode k with curve[j] < other[j] for every j >= k, or None."""
    below = curve < other
    if not below[-1]:
        return None
    above = np.nonzero(~below)[0]
    return int(above[-1] + 2) if len(above) else 1


def exponent_across_settings(settings: list[Setting], variable: str):
    """Slope of log final regret (instance-mean) vs log ``variable`` across settings; the CI
    is a percentile one over ``N_BOOTSTRAP`` replicates, each of which resamples every
    setting's instances and then their seeds (``exponents.hierarchical_replicates``, the
    settings independently, from one generator in setting order)."""
    key = {"d": "feature_dim", "H": "horizon"}[variable]
    xs = np.array([st.mdp_params[key] for st in settings], dtype=float)
    finals = [st.at([st.n_episodes]) for st in settings]               # (instances, seeds, 1)
    means = [float(f.mean()) for f in finals]
    slope = loglog_slope(xs, np.array(means))
    rng = np.random.default_rng(0)
    ys = np.stack([hierarchical_replicates(f, N_BOOTSTRAP, rng)[:, 0] for f in finals], 1)
    boot = np.array([loglog_slope(xs, y) for y in ys])
    boot = boot[np.isfinite(boot)]
    ci = ((float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975))) if len(boot)
          else (np.nan, np.nan))
    return slope, ci, sorted(zip(xs.tolist(), means))


def report(runs: list[RunRecord]) -> dict:
    """Per agent x family: final regret with CI, exponents in T, d, H, the ratio verdict."""
    groups = group_runs(runs)
    settings = group_settings(groups)
    batched = [st for st in settings if len(st.instances) > 1]
    batched_ids = {id(g) for st in batched for g in st.instances}
    rows = []
    for g in sorted(groups, key=lambda g: (g.sweep, g.label, g.family, str(g.mdp_params))):
        final = g.cumulative[:, -1]
        slope, ci, _ = exponent_in_T(g)
        curve, curve_ci = exponent_in_T_curve(g)
        inc, inc_ci = exponent_in_T_increments(g)
        ratio = bound_ratio(g)
        rows.append({
            "sweep": g.sweep, "label": g.label, "family": g.family,
            "agent": g.agent_config["agent"], "mode": g.agent_config["mode"],
            "d": g.feature_dim, "H": g.horizon, "S": g.mdp_params.get("n_states"),
            "K": g.n_episodes, "seeds": len(final),
            "final_regret": float(final.mean()), "final_regret_ci": bootstrap_ci(final),
            "exponent_T": slope, "exponent_T_ci": ci,
            "exponent_T_verdict": rate_verdict(slope, ci, THEOREM_EXPONENT["T"]),
            "exponent_T_curve": curve, "exponent_T_curve_ci": curve_ci,
            "exponent_T_curve_ci_halfwidth": ci_halfwidth(curve_ci),
            "exponent_T_curve_verdict": rate_verdict(curve, curve_ci, THEOREM_EXPONENT["T"]),
            "exponent_T_increments": inc, "exponent_T_increments_ci": inc_ci,
            "exponent_T_increments_verdict": rate_verdict(inc, inc_ci, THEOREM_EXPONENT["T"]),
            "lower_bound_exponent_T": LOWER_BOUND_EXPONENT["T"],
            "ratio_to_bound": {"K/4": float(ratio[len(ratio) // 4]),
                               "K/2": float(ratio[len(ratio) // 2]), "K": float(ratio[-1])},
            "ratio_falls": bool(ratio[-1] < ratio[len(ratio) // 4]),
            "ratio_verdict": ratio_verdict(ratio),
            **({"mdp_seed": g.mdp_params["seed"], "one_of_a_batch": True}
               if id(g) in batched_ids else {}),
        })
    scaling = []
    for variable in ("d", "H"):
        key = {"d": "feature_dim", "H": "horizon"}[variable]
        buckets: dict[tuple, list[Group]] = defaultdict(list)
        for g in groups:
            if id(g) in batched_ids:
                continue
            others = fixed_params(g.family, g.mdp_params, key)
            buckets[(g.sweep, g.label, g.family, g.n_episodes, str(sorted(others.items())))].append(g)
        for (sweep, label, family, K, _), members in sorted(buckets.items()):
            values = {g.mdp_params[key] for g in members}
            if len(values) < 2:
                continue
            slope, ci, points = exponent_across(members, variable)
            ratios = [float(bound_ratio(g)[-1]) for g in sorted(members, key=lambda g: g.mdp_params[key])]
            scaling.append(_scaling_row(sweep, label, family, K, variable, slope, ci, points,
                                        ratios))
        setting_buckets: dict[tuple, list[Setting]] = defaultdict(list)
        for st in batched:
            others = fixed_params(st.family, st.mdp_params, key)
            setting_buckets[(st.sweep, st.label, st.family, st.n_episodes,
                             str(sorted(others.items())))].append(st)
        for (sweep, label, family, K, _), members in sorted(setting_buckets.items()):
            if len({st.mdp_params[key] for st in members}) < 2:
                continue
            members.sort(key=lambda st: st.mdp_params[key])
            slope, ci, points = exponent_across_settings(members, variable)
            ratios = [float(np.mean([bound_ratio(g)[-1] for g in st.instances]))
                      for st in members]
            row = _scaling_row(sweep, label, family, K, variable, slope, ci, points, ratios)
            row.update(instances=len(members[0].instances),
                       seeds_per_instance=members[0].instances[0].cumulative.shape[0],
                       ci_kind="hierarchical bootstrap (instances, then seeds)")
            scaling.append(row)
    extra = {}
    if batched:
        extra = {"settings": [setting_report(st) for st in sorted(
                     batched, key=lambda st: (st.sweep, st.label, st.family, str(st.mdp_params)))],
                 "crossovers": crossovers(batched), "hardness": _hardness_of(batched)}
    return {"runs": rows, "scaling": scaling, **extra,
            "theorem": {"T (along a run)": 0.5, "d (fixed K, H)": 1.5, "H (fixed K, d)": 2.0},
            "lower_bound": {"T (along a run)": 0.5, "d (fixed K, H)": 1.0, "H (fixed K, d)": 1.5,
                            "source": "Omega(d H sqrt(T)), T = K H: Zhou, Gu & Szepesvari 2021 "
                                      "(linear mixture MDPs); minimax, not per instance"}}


def _hardness_of(settings: list[Setting]) -> list[dict]:
    """The hardness diagnostics of each distinct instance set of the batched settings."""
    cache: dict = {}
    out, seen = [], set()
    for st in settings:
        key = (st.sweep, st.study, st.family, json.dumps(st.mdp_params, sort_keys=True),
               tuple(st.mdp_seeds))
        if key in seen:
            continue
        seen.add(key)
        out.append({"sweep": st.sweep, "study": st.study, "family": st.family,
                    "mdp_params": st.mdp_params, "mdp_seeds": st.mdp_seeds,
                    **setting_hardness(st.family, st.mdp_params, st.mdp_seeds, cache)})
    return out


def _scaling_row(sweep, label, family, K, variable, slope, ci, points, ratios) -> dict:
    return {"sweep": sweep, "label": label, "family": family, "K": K,
            "variable": variable, "exponent": slope, "ci": ci,
            "ci_halfwidth": ci_halfwidth(ci), "points": points,
            "theorem": THEOREM_EXPONENT[variable],
            "lower_bound": LOWER_BOUND_EXPONENT[variable],
            "ratio_to_bound": ratios,
            "ratio_falls": bool(all(b <= a for a, b in zip(ratios, ratios[1:]))),
            "verdict": rate_verdict(slope, ci, THEOREM_EXPONENT[variable],
                                    LOWER_BOUND_EXPONENT[variable])}


def format_report(rep: dict) -> str:
    lines = ["Theorem C.10 predicts exponents: T 0.5 (along a run), d 1.5 and H 2.0 at fixed K "
             "(T = K H); the minimax lower bound Omega(d H sqrt(T)): T 0.5, d 1.0, H 1.5.",
             "exp T: mean per-seed tail slope (k >= K/4); curve: slope of the seed-mean regret "
             "over [K/16, K]; incr: 1 + slope of the regret per episode there (offset-free).", ""]
    header = (f"{'label':<34} {'family':<12} {'d':>3} {'H':>3} {'K':>5} {'n':>2} "
              f"{'regret [95% CI]':>28} {'exp T [95% CI]':>22} {'curve [95% CI]':>22}  "
              f"ratio K/4 -> K  verdict")
    single = [r for r in rep["runs"]           # a batch's runs are summarised by its setting
              if not r.get("one_of_a_batch")]  # below (per instance there)
    if single:
        lines += [header, "-" * len(header)]
    for r in single:
        lo, hi = r["final_regret_ci"]
        elo, ehi = r["exponent_T_ci"]
        ratio = r["ratio_to_bound"]
        lines.append(
            f"{r['label'][:34]:<34} {r['family']:<12} {r['d']:>3} {r['H']:>3} {r['K']:>5} "
            f"{r['seeds']:>2} {r['final_regret']:>10.3f} [{lo:>7.3f}, {hi:>7.3f}] "
            f"{r['exponent_T']:>6.3f} [{elo:>5.2f}, {ehi:>5.2f}] "
            f"{r['exponent_T_curve']:>6.3f} [{r['exponent_T_curve_ci'][0]:>5.2f}, "
            f"{r['exponent_T_curve_ci'][1]:>5.2f}] "
            f"{r['exponent_T_increments']:>6.3f} [{r['exponent_T_increments_ci'][0]:>5.2f}, "
            f"{r['exponent_T_increments_ci'][1]:>5.2f}]  {ratio['K/4']:.2e} -> "
            f"{ratio['K']:.2e}  {r['ratio_verdict'].split(':')[0]}")
    if rep.get("settings"):
        lines += ["", "Settings over several instances (instance-mean curve; 95% CIs by a "
                      "hierarchical bootstrap: instances, then seeds):"]
        head = (f"{'label':<34} {'family':<12} {'d':>3} {'H':>3} {'K':>6} {'inst x seeds':>12} "
                f"{'regret [95% CI]':>30} {'incr [95% CI]':>21} {'curve [95% CI]':>21}  "
                f"per-instance final regret")
        lines += [head, "-" * len(head)]
        for r in rep["settings"]:
            lo, hi = r["final_regret_ci"]
            per = " ".join(f"{p['final_regret']:.4g}" for p in r["per_instance"])
            lines.append(
                f"{r['label'][:34]:<34} {r['family']:<12} {r['d']:>3} {r['H']:>3} {r['K']:>6} "
                f"{r['instances']:>6} x {r['seeds_per_instance']:<3} "
                f"{r['final_regret']:>10.4g} [{lo:>8.4g}, {hi:>8.4g}] "
                f"{r['exponent_T_increments']:>6.3f} [{r['exponent_T_increments_ci'][0]:>5.2f}, "
                f"{r['exponent_T_increments_ci'][1]:>5.2f}] "
                f"{r['exponent_T_curve']:>6.3f} [{r['exponent_T_curve_ci'][0]:>5.2f}, "
                f"{r['exponent_T_curve_ci'][1]:>5.2f}]  {per}")
    for c in rep.get("crossovers", []):
        lo, hi = c["crossing_episode_ci"]
        at = (f"stays below from episode {c['crossing_episode']}" if c["crossing_episode"]
              else "never stays below")
        ci = f"[{lo:.0f}, {'never' if hi > c['K'] else f'{hi:.0f}'}]"
        lines.append(f"  crossover {c['study']}: {c['learner']} vs {c['baseline']} (K={c['K']}): "
                     f"mean curve {at} (95% CI {ci}); below at K on {c['learner_below_on']} "
                     f"of {c['instances']} instances")
    if rep.get("hardness"):
        lines += ["", "Hardness of the instances (synthetic_mdps.hardness; per-episode regret "
                      "of policies that do not learn, in % of V*_1, range over instances):"]
        for h in rep["hardness"]:
            lines.append(f"  {h['study']}:" + format_hardness(h["family"], h)[1:])
    if rep["scaling"]:
        lines += ["", "Scaling across the sweep (final cumulative regret at fixed K):"]
        for s in rep["scaling"]:
            lo, hi = s["ci"]
            pts = ", ".join(f"{x:g}: {y:.2f}" for x, y in s["points"])
            lines.append(f"  {s['label']} on {s['family']} (K={s['K']}): exponent in {s['variable']} "
                         f"{s['exponent']:.3f} [{lo:.2f}, {hi:.2f}] vs theorem {s['theorem']:g}, "
                         f"lower bound {s['lower_bound']:g} -> "
                         f"{s['verdict']}   ({pts})")
    return "\n".join(lines)

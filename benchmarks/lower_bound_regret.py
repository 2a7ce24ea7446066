"""Is ``lower-bound`` hard in the intended way? Exact regret of simple policies, and of learners.

    .venv/bin/python benchmarks/lower_bound_regret.py [--json PATH]
    .venv/bin/python benchmarks/lower_bound_regret.py --learners [--instances 4 --seeds 2]

Part 1 (exact, seconds). For a grid of (d, H) at two fixed budgets K, at the family's defaults (gap_scale c = 1,
delta = 1/H), over ``--instances`` drawn sign tables: the exact per-episode regret of the
always-centre policy a = 0 (uniformly random actions have the same expected regret, P being
affine in a), of the worst policy a = -sigma and of the oracle that knows sigma (0 up to the
planner's certified gap_bound), the centre's loss over (m Delta H^2) (it should be flat: a
non-learning policy loses in proportion to the gap and H^2), and over the budget K the
certified lower bound, centre and worst regrets over m H^{3/2} sqrt(K), whose flatness across
the grid is the budget scaling. Every number is computed by ``sm.policy_regret`` (exact policy
evaluation), checked against ``regret_bounds``' closed forms.

Part 2 (``--learners``, minutes). Algorithm 3 (tuned, exact-law sampler, inverse temperature
``--beta``) and baselines run for the budget K on ``--instances`` instances x ``--seeds`` seeds
at gap scale ``--gap-scale``: their final regret, its ratio to the exact centre regret (0 =
oracle, 1 = no learning; flat in d and H is the lower bound's rate), the CPU time per instance
(seeds in one compiled program, the first instance's compilation left out), and the log-log
exponents in m and H next to those of the exact centre regret. A small version of the d / H
study, to size it.
"""

from __future__ import annotations

import math
import time

import numpy as np

import harness
import synthetic_mdps as sm
from synthetic_mdps.families.lower_bound import WAIT, regret_bounds, signs

GRID = [(d, H) for d in (5, 9, 17, 33) for H in (5, 10, 20)]
BUDGETS = (25_000, 400_000)             # fixed K across the grid (d = 33, H = 20 needs 20480)


def exact_rows(n_instances: int) -> list[dict]:
    rows = []
    for d, H in GRID:
        m = (d - 1) // 2
        for K in BUDGETS:
            out = {"d": d, "m": m, "H": H, "K": K}
            per = []
            for seed in range(n_instances):
                mdp = sm.make("lower-bound", seed=seed, feature_dim=d, horizon=H, budget_episodes=K)
                plan = sm.optimal_values(mdp)
                b = regret_bounds(mdp, plan)
                anti = np.zeros((H, 2, m))
                anti[:, WAIT] = -signs(mdp)
                centre = sm.policy_regret(mdp, np.zeros((H, 2, m)), plan)
                worst = sm.policy_regret(mdp, anti, plan)
                oracle = sm.policy_regret(mdp, plan.actions, plan)
                assert math.isclose(K * centre, b.centre, rel_tol=1e-12)
                assert math.isclose(K * worst, b.worst, rel_tol=1e-12)
                assert abs(oracle) <= plan.gap_bound
                per.append((centre, worst, oracle, b.lower, b))
            centre, worst, oracle = (np.mean([p[i] for p in per]) for i in range(3))
            b = per[0][4]
            out.update(gap=b.per_sign_gap, kl_per_sign=b.information,
                       centre_per_episode=centre, worst_per_episode=worst,
                       oracle_per_episode=oracle,
                       centre_over_m_gap_H2=centre / (m * b.per_sign_gap * H ** 2),
                       lower_over_scale=np.mean([p[3] for p in per]) / b.scale,
                       centre_over_scale=K * centre / b.scale, worst_over_scale=K * worst / b.scale,
                       spread_over_instances=float(np.ptp([p[0] for p in per])))
            rows.append(out)
    return rows


def print_exact(rows: list[dict]) -> None:
    print(f"{'d':>3} {'H':>3} {'K':>8} {'Delta':>9} {'KL/sign':>7} {'centre/ep':>10} "
          f"{'worst/ep':>9} {'oracle/ep':>9} {'ctr/(mDH^2)':>11} | {'lower':>7} {'centre':>7} "
          f"{'worst':>7}  (over K, / m H^1.5 sqrt K)")
    for r in rows:
        print(f"{r['d']:>3} {r['H']:>3} {r['K']:>8} {r['gap']:>9.3e} {r['kl_per_sign']:>7.2f} "
              f"{r['centre_per_episode']:>10.4e} {r['worst_per_episode']:>9.3e} "
              f"{r['oracle_per_episode']:>9.1e} {r['centre_over_m_gap_H2']:>11.4f} | "
              f"{r['lower_over_scale']:>7.4f} {r['centre_over_scale']:>7.4f} "
              f"{r['worst_over_scale']:>7.4f}")
    spread = max(r["spread_over_instances"] for r in rows)
    print(f"(mean over instances; the largest spread of the centre's loss over instances is "
          f"{spread:.1e}: the closed forms do not depend on the drawn signs)")


def learners(beta: float) -> dict:
    """The learners of part 2: Algorithm 3 tuned at inverse temperature ``beta`` and two
    baselines; one ascent step reaches the certified vertex (Q is affine in a)."""
    return {"lmc-lsvi": dict(agent="lmc-lsvi", ascent_steps=1, inverse_temperature=beta),
            "lsvi-ucb": dict(agent="lsvi-ucb", ascent_steps=1),
            "eps-greedy": dict(agent="eps-greedy", ascent_steps=1)}


def learner_rows(settings, n_instances: int, n_seeds: int, agents, gap_scale: float,
                 beta: float) -> list[dict]:
    import lmclsvi
    rows = []
    for d, H, K in settings:
        for name in agents:
            cfg = lmclsvi.AgentConfig(**learners(beta)[name])
            finals, centre, cpu = [], [], []
            for seed in range(n_instances):
                mdp = sm.make("lower-bound", seed=seed, feature_dim=d, horizon=H,
                              budget_episodes=K, gap_scale=gap_scale)
                start = time.process_time()
                res = lmclsvi.run(mdp, cfg, K, seeds=list(range(n_seeds)), progress=False)
                cpu.append(time.process_time() - start)
                finals.append(res.cumulative_regret[:, -1])
                centre.append(regret_bounds(mdp).centre)
            finals = np.array(finals)                                  # (instances, seeds)
            ratio = finals / np.array(centre)[:, None]
            row = dict(d=d, m=(d - 1) // 2, H=H, K=K, agent=name, gap_scale=gap_scale,
                       regret=float(finals.mean()), centre=float(np.mean(centre)),
                       over_centre=float(ratio.mean()),
                       over_centre_se=float(ratio.mean(axis=1).std(ddof=1) / math.sqrt(n_instances))
                       if n_instances > 1 else 0.0,
                       cpu_seconds_per_instance=float(np.median(cpu[1:] if len(cpu) > 1 else cpu)),
                       seeds=n_seeds, instances=n_instances)
            rows.append(row)
            print(f"{d:>3} {H:>3} {K:>7} {name:<11} regret {row['regret']:9.2f}  / centre "
                  f"{row['over_centre']:.3f} (se {row['over_centre_se']:.3f}, {n_instances} "
                  f"instances x {n_seeds} seeds)  {row['cpu_seconds_per_instance']:.1f} CPU s per "
                  f"instance", flush=True)
    return rows


def exponents(rows: list[dict]) -> list[dict]:
    """Log-log slopes of mean regret (and of the exact centre regret) against m at the most
    common H, and against H at the most common d, per agent and budget."""
    out = []
    for K in sorted({r["K"] for r in rows}):
        for agent in sorted({r["agent"] for r in rows}):
            mine = [r for r in rows if r["K"] == K and r["agent"] == agent]
            for var, fixed in (("m", "H"), ("H", "d")):
                values = [r[fixed] for r in mine]
                keep = max(set(values), key=values.count)
                pts = sorted((r[var], r["regret"], r["centre"]) for r in mine if r[fixed] == keep)
                if len(pts) < 2:
                    continue
                x, y, c = (np.log([p[i] for p in pts]) for i in range(3))
                out.append(dict(K=K, agent=agent, variable=var, fixed=f"{fixed}={keep}",
                                exponent=float(np.polyfit(x, y, 1)[0]),
                                centre_exponent=float(np.polyfit(x, c, 1)[0])))
    for e in out:
        print(f"K={e['K']:<6} {e['agent']:<11} {e['variable']}-exponent ({e['fixed']}): "
              f"{e['exponent']:.2f}   exact centre regret's: {e['centre_exponent']:.2f}")
    return out


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--instances", type=int, default=4, help="drawn sign tables per setting")
    parser.add_argument("--seeds", type=int, default=2, help="agent seeds (--learners)")
    parser.add_argument("--learners", action="store_true", help="also run the learners (minutes)")
    parser.add_argument("--agents", default="lmc-lsvi,eps-greedy", help="comma-separated "
                        "learners: " + ", ".join(learners(1.0)))
    parser.add_argument("--settings", default=",".join(
        [f"{d}:5:2000" for d in (5, 7, 9, 11)] + [f"5:{H}:2000" for H in (3, 10, 20)]),
        help="d:H:K triples for --learners (K the budget, run in full)")
    parser.add_argument("--gap-scale", type=float, default=2.0, help="c of the instances")
    parser.add_argument("--beta", type=float, default=1.0, help="Algorithm 3's inverse temperature")
    args = parser.parse_args()
    with harness.Run("lower_bound_regret", args) as run:
        study(args, run.results)


def study(args, out: dict) -> None:
    """Part 1 into ``out["exact"]``; with ``--learners``, part 2 and its exponents."""
    out["exact"] = exact_rows(args.instances)
    print_exact(out["exact"])
    if args.learners:
        settings = [tuple(int(v) for v in s.split(":")) for s in args.settings.split(",")]
        out["learners"] = learner_rows(settings, args.instances, args.seeds,
                                       args.agents.split(","), args.gap_scale, args.beta)
        out["exponents"] = exponents(out["learners"])


if __name__ == "__main__":
    main()

"""Planning cost: optimal_values on S=1000, d=32, H=20, m=2 for every family (wall seconds).

    .venv/bin/python benchmarks/plan_time.py [--states 1000 --dim 32 --horizon 20 --actions 2]

The chain fixes d = S + 1 and is run with its own S (its d grows with S). Reports also the
time of one exact policy evaluation (policy_values) on the same instance, as the baseline
that planning is compared against in the same run (the machine is shared and noisy).
"""

from __future__ import annotations

import time

import harness
import synthetic_mdps as sm


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--states", type=int, default=1000)
    parser.add_argument("--dim", type=int, default=32)
    parser.add_argument("--horizon", type=int, default=20)
    parser.add_argument("--actions", type=int, default=2)
    parser.add_argument("--chain-states", type=int, default=100)
    args = parser.parse_args()
    with harness.Run("plan_time", args) as run:
        planning_table(args, run)


def planning_table(args, run: harness.Run) -> None:
    print(f"{'family':<12} {'S':>5} {'d':>4} {'H':>3} {'m':>2} {'make s':>8} {'plan s':>8} "
          f"{'eval s':>8} {'plan/eval':>9} {'gap_bound':>10}")
    for family in sm.FAMILIES:
        params = dict(n_states=args.states, feature_dim=args.dim, horizon=args.horizon,
                      action_dim=args.actions)
        if family == "chain":
            params = dict(n_states=args.chain_states, horizon=args.horizon, action_dim=args.actions)
        if family == "lower-bound":        # S = 2, d odd, scaled for a budget it must be given
            params = dict(feature_dim=args.dim | 1, horizon=args.horizon, budget_episodes=10**6)
        t0 = time.perf_counter()
        mdp = sm.make(family, seed=0, **params)
        t1 = time.perf_counter()
        plan = sm.optimal_values(mdp)
        t2 = time.perf_counter()
        sm.policy_values(mdp, plan.actions)
        t3 = time.perf_counter()
        run.row("planning", family=family, S=mdp.n_states, d=mdp.feature_dim, H=mdp.horizon,
                m=mdp.action_dim, make_s=t1 - t0, plan_s=t2 - t1, eval_s=t3 - t2,
                gap_bound=float(plan.gap_bound))
        print(f"{family:<12} {mdp.n_states:>5} {mdp.feature_dim:>4} {mdp.horizon:>3} "
              f"{mdp.action_dim:>2} {t1 - t0:>8.3f} {t2 - t1:>8.3f} {t3 - t2:>8.4f} "
              f"{(t2 - t1) / (t3 - t2):>9.1f} {plan.gap_bound:>10.2e}", flush=True)


if __name__ == "__main__":
    main()

"""A user family with only phi written vs a built-in family of the same size.

    .venv/bin/python benchmarks/user_family_speed.py [--episodes 1000]

1. Algorithm 3 (``AgentConfig()``, the default lmc-lsvi config), one seed, K episodes, on the
   example ``softmax-simplex`` (phi and L written; Jacobian and certified maximiser derived)
   and the built-in ``random`` (analytic Jacobian, branch and bound with cube bounds), both
   S=20, d=8, m=2, H=10. ms/episode is the wall time of the chunks after the first (which holds
   the compilation); planning (``optimal_values``, done once per run) is timed apart.
2. The certified maximiser ``maximize(w)`` over all 20 states at m = 1, 2, 3 for both families
   (w = w*_1 of the instance; the median of 3 calls after one warm-up call that compiles),
   with the largest certified error.
"""

from __future__ import annotations

import statistics
import time

import harness
import lmclsvi
import synthetic_mdps as sm

SIZE = dict(n_states=20, feature_dim=8, horizon=10)
FAMILIES = ("softmax-simplex", "random")


def per_episode(family: str, episodes: int) -> dict:
    mdp = sm.make(family, seed=0, action_dim=2, **SIZE)
    start = time.perf_counter()
    sm.optimal_values(mdp)
    plan_s = time.perf_counter() - start
    res = lmclsvi.run(mdp, lmclsvi.AgentConfig(), episodes, seeds=[0], progress=False)
    chunks = res.chunk_seconds[1:]
    ms = 1e3 * sum(c[2] for c in chunks) / max(sum(c[1] for c in chunks), 1)
    return dict(family=family, episodes=episodes, ms_per_episode=ms, planning_s=plan_s,
                total_s=res.seconds)


def maximiser(family: str, m: int) -> dict:
    mdp = sm.make(family, seed=0, action_dim=m, **SIZE)
    w = sm.optimal_values(mdp).Q_weights[0]
    mdp.feature_map.maximize(w)                                   # warm-up: compiles
    times, best = [], None
    for _ in range(3):
        start = time.perf_counter()
        best = mdp.feature_map.maximize(w)
        times.append(time.perf_counter() - start)
    return dict(family=family, action_dim=m, ms=1e3 * statistics.median(times),
                max_error=float(best.error.max()))


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    args = parser.parse_args()
    with harness.Run("user_family_speed", args) as run:
        run.results.update(episodes=[per_episode(f, args.episodes) for f in FAMILIES],
                           maximiser=[maximiser(f, m) for m in (1, 2, 3) for f in FAMILIES])
        show(run.results)


def show(rows: dict) -> None:
    for r in rows["episodes"]:
        print(f"{r['family']:<16} K={r['episodes']}: {r['ms_per_episode']:.2f} ms/episode "
              f"(planning {r['planning_s']:.2f} s, run {r['total_s']:.1f} s)")
    user, builtin = (r["ms_per_episode"] for r in rows["episodes"])
    print(f"ratio user / built-in: {user / builtin:.2f}")
    for r in rows["maximiser"]:
        print(f"maximize, {r['family']:<16} m={r['action_dim']}: {r['ms']:.1f} ms for 20 states, "
              f"max certified error {r['max_error']:.2e}")


if __name__ == "__main__":
    main()

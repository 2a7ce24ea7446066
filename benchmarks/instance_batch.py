"""Instances of one setting: one compiled program for all of them, or one call per instance.

    .venv/bin/python benchmarks/instance_batch.py [--episodes 1000] [--instances 8] [--seeds 4]

The test bed runs every setting on 8 instances x 4 seeds (``mdp_seed = { range = [0, 8] }``).
"batched" is ``lmclsvi.run_instances`` (a vmap over instances around the vmap over seeds, one
program); "per instance" is ``lmclsvi.run`` once per instance (the program shared, compiled by
the first call). Both timed after a warm-up call that compiles, in wall seconds of this
process, on the test bed's instance (pl-curved d = 4, H = 5, offset 0.7, Bernoulli rewards).
Also printed: the largest regret difference between the two, which is why the batch is part
of a stored run's hash.
"""

from __future__ import annotations

import time

import numpy as np

import harness
import lmclsvi
import synthetic_mdps as sm

AGENTS = {"lmc-lsvi": dict(agent="lmc-lsvi", lmc_steps=20, ascent_steps=20, inverse_temperature=2.0),
          "eps-greedy": dict(agent="eps-greedy", ascent_steps=20)}


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--instances", type=int, default=8)
    parser.add_argument("--seeds", type=int, default=4)
    args = parser.parse_args()
    with harness.Run("instance_batch", args) as run:
        compare(args, run)


def compare(args, run: harness.Run) -> None:
    mdps = [sm.make("pl-curved", seed=i, feature_dim=4, horizon=5, optimum_offset=0.7,
                    reward_noise="bernoulli") for i in range(args.instances)]
    seeds = list(range(args.seeds))
    for name, fields in AGENTS.items():
        cfg = lmclsvi.AgentConfig(**fields)
        lmclsvi.run(mdps[0], cfg, 100, seeds=seeds, progress=False)                 # compile
        lmclsvi.run_instances(mdps, cfg, 100, seeds=seeds, progress=False)
        start = time.perf_counter()
        each = [lmclsvi.run(m, cfg, args.episodes, seeds=seeds, progress=False) for m in mdps]
        per_instance = time.perf_counter() - start
        start = time.perf_counter()
        batch = lmclsvi.run_instances(mdps, cfg, args.episodes, seeds=seeds, progress=False)
        batched = time.perf_counter() - start
        diff = max(float(np.abs(a.regret - b.regret).max()) for a, b in zip(each, batch))
        run.row("instances", agent=name, instances=args.instances, seeds=args.seeds,
                episodes=args.episodes, per_instance_s=per_instance, batched_s=batched,
                speedup=per_instance / batched, max_regret_difference=diff)
        print(f"{name:10s} {args.instances} instances x {args.seeds} seeds x {args.episodes} "
              f"episodes: per instance {per_instance:6.2f} s, batched {batched:6.2f} s "
              f"({per_instance / batched:.2f}x), largest regret difference {diff:.1e}", flush=True)


if __name__ == "__main__":
    main()

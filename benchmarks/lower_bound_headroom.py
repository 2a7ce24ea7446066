"""Headroom on ``lower-bound``: a learner's final regret over the exact always-centre regret
(``lower_bound.regret_bounds``), per gap scale c and d, at the smallest budget the family
allows, K = max(2000, 4 c^2 m^2 / delta) (m Delta <= delta / 2), or at ``--budget``.

    python benchmarks/lower_bound_headroom.py                 # exact TS at c in {3, 4}: ~3 min
    python benchmarks/lower_bound_headroom.py --scales 5 3.5355 \
        --agents lmc-lsvi lmc-lsvi-exact eps-greedy           # the committed calibration: ~8 min

The d study needs a c at which a good learner ends at <= 0.3 of the non-learning regret at
every d, with c fixed across the study; this is the calibration that picks it. The agents are
the d study's ("d-headroom" in the ``assumptions`` preset, ``presets_rl``), so the calibration
is of the settings that run.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

import synthetic_mdps as sm
from lmclsvi.presets import preset
from lmclsvi.runner import run_instances
from synthetic_mdps.families.lower_bound import regret_bounds, smallest_budget


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scales", type=float, nargs="+", default=[3.0, 4.0], help="gap scales c")
    p.add_argument("--dims", type=int, nargs="+", default=[5, 9, 17], help="feature dims d")
    p.add_argument("--horizon", type=int, default=5, help="H (default 5)")
    p.add_argument("--base-probability", type=float, default=None,
                   help="delta (default the family's, 1/H)")
    p.add_argument("--budget", type=int, default=None,
                   help="K for every (c, d) (default the smallest each allows, at least 2000)")
    p.add_argument("--agents", nargs="+", default=["lmc-lsvi-exact"],
                   help="of the d study's agents, by kind: lmc-lsvi (Algorithm 3), "
                        "lmc-lsvi-exact (exact-posterior TS), eps-greedy")
    p.add_argument("--instances", type=int, default=4, help="instance seeds 0..N-1")
    p.add_argument("--seeds", type=int, default=2, help="agent seeds 0..N-1")
    args = p.parse_args(argv)
    H = args.horizon
    delta = 1.0 / H if args.base_probability is None else args.base_probability
    configs = {t.agent_config["agent"]: t.make_config()
               for t in preset("assumptions").tasks if t.study == "d-headroom"}
    unknown = sorted(set(args.agents) - set(configs))
    if unknown:
        p.error(f"--agents: {unknown} not among {sorted(configs)}")
    for c in args.scales:
        for d in args.dims:
            m = (d - 1) // 2
            K = args.budget or max(2000, smallest_budget(c, m, delta))
            mdps = [sm.make("lower-bound", seed=s, feature_dim=d, horizon=H, budget_episodes=K,
                            gap_scale=c, base_probability=delta)
                    for s in range(args.instances)]
            centre = np.mean([regret_bounds(x).centre for x in mdps])
            for name in args.agents:
                start = time.time()
                runs = run_instances(mdps, configs[name], K, seeds=range(args.seeds),
                                     progress=False)
                final = np.mean([r.regret.sum(axis=1).mean() for r in runs])
                print(f"c={c:g} delta={delta:g} d={d} K={K} {name}: {final:.1f}, always-centre "
                      f"{centre:.1f}, ratio {final / centre:.2f} ({time.time() - start:.0f} s)",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Headroom on ``lower-bound``: exact-posterior Thompson sampling's final regret over the exact
always-centre regret (``lower_bound.regret_bounds``), per gap scale c and d, at the smallest
budget the family allows, K = max(2000, 4 c^2 m^2 H) (m Delta <= delta / 2 at delta = 1/H).

    python benchmarks/lower_bound_headroom.py            # c in {3, 4}, d in {5, 9, 17}: ~12 min

The d study needs a c at which a good learner ends at <= 0.3 of the non-learning regret at
every d, with c fixed across the study; this is the calibration that picks it.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np

import lmclsvi
import synthetic_mdps as sm
from lmclsvi.runner import run_instances
from synthetic_mdps.families.lower_bound import regret_bounds

H, INSTANCES, SEEDS, BETA = 5, 4, (0, 1), 1.0


def main(scales=(3.0, 4.0), dims=(5, 9, 17)) -> int:
    for c in scales:
        for d in dims:
            m = (d - 1) // 2
            K = max(2000, math.ceil(4 * c * c * m * m * H))
            mdps = [sm.make("lower-bound", seed=s, feature_dim=d, horizon=H, budget_episodes=K,
                            gap_scale=c) for s in range(INSTANCES)]
            centre = np.mean([regret_bounds(x).centre for x in mdps])
            start = time.time()
            cfg = lmclsvi.AgentConfig(agent="lmc-lsvi-exact", lmc_sampler="posterior",
                                      inverse_temperature=BETA)
            runs = run_instances(mdps, cfg, K, seeds=SEEDS, progress=False)
            final = np.mean([r.regret.sum(axis=1).mean() for r in runs])
            print(f"c={c:g} d={d} K={K}: exact TS {final:.1f}, always-centre {centre:.1f}, "
                  f"ratio {final / centre:.2f} ({time.time() - start:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

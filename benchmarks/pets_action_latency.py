"""Latency of one Thompson-sampling action (pets.thompson): Adam ascent and DBAS.

256x256 twin critics, 10 Langevin chains, Hopper-v5 sizes; the median wall time of one
jitted ``ThompsonActor.act`` call, the result copied back to the host (what ``train``
waits for), over 50 calls after compilation.

    .venv/bin/python benchmarks/pets_action_latency.py [--calls 50]
"""
import time

import jax
import numpy as np

import harness
from pets.langevin import LangevinConfig, LangevinCritics
from pets.sac import SAC, SACConfig
from pets.thompson import ThompsonActor, ThompsonConfig

SETTINGS = [
    ("adam, 10 starts x 40 steps (paper Hopper)", dict(action_search="adam", n_grad_steps=40)),
    ("adam, 10 starts x 100 steps (paper Cheetah)", dict(action_search="adam",
                                                          n_grad_steps=100)),
    ("dbas, M=1000, 15 it, 5 full-cov comps (paper)", dict(action_search="dbas")),
    ("dbas, M=1000, 10 it, diag", dict(action_search="dbas", dbas_iterations=10,
                                       dbas_covariance="diag")),
    ("dbas, M=500, 10 it, full", dict(action_search="dbas", dbas_samples=500,
                                      dbas_iterations=10)),
]


def main():
    parser = harness.parser(__doc__)
    parser.add_argument("--obs-dim", type=int, default=11)
    parser.add_argument("--act-dim", type=int, default=3)
    parser.add_argument("--calls", type=int, default=50)
    args = parser.parse_args()
    with harness.Run("pets_action_latency", args) as run:
        latencies(args.obs_dim, args.act_dim, args.calls, run)


def latencies(obs_dim: int, act_dim: int, calls: int, run: harness.Run) -> None:
    sac = SAC(SACConfig(), obs_dim, act_dim)
    sac_state = sac.init(jax.random.PRNGKey(0))
    critics = LangevinCritics(LangevinConfig(n_chains=10), sac)
    ens_state = critics.init(jax.random.PRNGKey(1))
    obs = np.random.default_rng(0).normal(size=obs_dim).astype(np.float32)
    print(f"device: {jax.devices()[0]}; obs {obs_dim}, act {act_dim}, 256x256, 10 chains")
    for name, kw in SETTINGS:
        actor = ThompsonActor(ThompsonConfig(**kw), sac, critics)
        np.asarray(actor.act(jax.random.PRNGKey(0), sac_state, ens_state, obs)[0])
        times = []
        for i in range(calls):
            t0 = time.perf_counter()
            np.asarray(actor.act(jax.random.PRNGKey(i), sac_state, ens_state, obs)[0])
            times.append(time.perf_counter() - t0)
        run.row("latency", search=name, median_ms=1e3 * float(np.median(times)),
                p90_ms=1e3 * float(np.percentile(times, 90)), calls=calls)
        print(f"{name:48s} median {1e3 * np.median(times):7.2f} ms   "
              f"p90 {1e3 * np.percentile(times, 90):7.2f} ms")


if __name__ == "__main__":
    main()

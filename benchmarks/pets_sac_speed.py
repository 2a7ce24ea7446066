"""SAC gradient updates per second (pets.sac), 256x256 MLPs, batch 256, Hopper-v5 sizes.

Measures one jitted ``update`` call doing G gradient steps (lax.scan over pre-sampled
minibatches), including the host-side minibatch sampling from the numpy replay buffer, for
G = 1 (one dispatch per step, what ``train`` does with gradient_steps=1) and G = 20.
The comparison against sbx's SAC (same sizes, its own venv) is
``benchmarks/pets_sbx_compare.py``.

    .venv/bin/python benchmarks/pets_sac_speed.py [--obs-dim 11 --act-dim 3 --seconds 10]
"""
import time

import jax
import numpy as np

import harness
from pets.replay import ReplayBuffer
from pets.sac import SAC, SACConfig


def measure(obs_dim: int, act_dim: int, g: int, seconds: float) -> float:
    sac = SAC(SACConfig(gradient_steps=g), obs_dim, act_dim)
    state = sac.init(jax.random.PRNGKey(0))
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(20_000, obs_dim, act_dim)
    for _ in range(20_000):
        buf.add(rng.normal(size=obs_dim), rng.uniform(-1, 1, act_dim), rng.normal(),
                rng.normal(size=obs_dim), rng.random() < 0.01)
    state, _ = sac.update(state, buf.sample(rng, g, 256))  # compile
    jax.block_until_ready(state)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        state, metrics = sac.update(state, buf.sample(rng, g, 256))
        n += g
    jax.block_until_ready(state)
    return n / (time.perf_counter() - t0)


def main():
    p = harness.parser(__doc__)
    p.add_argument("--obs-dim", type=int, default=11)
    p.add_argument("--act-dim", type=int, default=3)
    p.add_argument("--seconds", type=float, default=10.0)
    a = p.parse_args()
    print(f"device: {jax.devices()[0]}; obs {a.obs_dim}, act {a.act_dim}, 256x256, batch 256")
    with harness.Run("pets_sac_speed", a) as run:
        for g in (1, 20):
            rate = run.row("updates", gradient_steps=g,
                           updates_per_s=measure(a.obs_dim, a.act_dim, g, a.seconds))
            print(f"G={g:2d}: {rate['updates_per_s']:7.1f} updates/s")


if __name__ == "__main__":
    main()

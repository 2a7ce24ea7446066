"""FLOP throughput of the n-chain Langevin update against the SAC update, in the same run.

The goal: updating every chain at every step (the paper's n parallel chains, one vmapped
program) runs at >= 70% of the floating-point throughput (FLOPs/s) of the SAC update.
For Hopper-v5 sizes (obs 11, act 3), 256x256 MLPs, batch 256, this measures

* SAC: one jitted ``update`` (G = 1 gradient step: critic, actor, temperature, target);
* the ensemble: one jitted ``LangevinCritics.update`` of all n chains, each on its own
  minibatch (the target y of every chain costs an actor and a target-critic forward pass);

each on pre-sampled batches already on the device (so the numbers are of the programs, not
of the host-side sampling), in alternating timed blocks. FLOPs per call are XLA's own count
(``compiled.cost_analysis()["flops"]``; for the ``map`` loop, whose body XLA counts once,
the count of the same update with ``vmap``, i.e. the same arithmetic). Each rate is given
per wall-clock second and per CPU second of this process: on a machine shared with other
jobs the wall-clock ratio moves with their load between blocks, the CPU-time ratio does not.
``--betas 100,inf`` adds the noiseless chains (β = ∞ draws no Gaussians), which measures
what the Langevin noise itself costs.

    .venv/bin/python benchmarks/pets_chain_flops.py [--chains 10,50] [--betas 100,inf] [--seconds 5]
"""
import time

import jax
import jax.numpy as jnp
import numpy as np

import harness
from pets.langevin import LangevinConfig, LangevinCritics
from pets.replay import Batch
from pets.sac import SAC, SACConfig


def _batch(rng, lead, obs_dim, act_dim):
    f = lambda *s: jnp.asarray(rng.normal(size=lead + s), jnp.float32)  # noqa: E731
    return Batch(f(obs_dim), jnp.asarray(rng.uniform(-1, 1, lead + (act_dim,)), jnp.float32),
                 f(), f(obs_dim), jnp.zeros(lead, jnp.float32))


def _flops(jitted, *args) -> float:
    """XLA's FLOP count of one call of ``jitted`` (a ``pets.precision.jit`` function)."""
    cost = jitted.lower(*args).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return float(cost["flops"])


def _rate(call, state, seconds: float) -> tuple[float, float, object]:
    """Calls per wall-clock second and per CPU second (this process's threads) of
    ``state = call(state)`` over ~``seconds`` of wall time.

    On a machine shared with other jobs the wall-clock rate follows their load from one
    block to the next; the CPU-time rate counts only the cycles this process got, so the
    ratio of two programs' CPU-time rates is stable under load."""
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        state = call(state)
        n += 1
    jax.block_until_ready(state)
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0), state


def main():
    p = harness.parser(__doc__)
    p.add_argument("--obs-dim", type=int, default=11)
    p.add_argument("--act-dim", type=int, default=3)
    p.add_argument("--chains", default="10,50")
    p.add_argument("--chain-loop", default="map,vmap", help="LangevinConfig.chain_loop values")
    p.add_argument("--betas", default="100",
                   help="inverse temperatures (inf: plain Adam, no noise drawn)")
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--rounds", type=int, default=3)
    a = p.parse_args()
    with harness.Run("pets_chain_flops", a) as run:
        compare(a, run)


def compare(a, run: harness.Run) -> None:
    rng = np.random.default_rng(0)
    sac = SAC(SACConfig(), a.obs_dim, a.act_dim)
    sac_state = sac.init(jax.random.PRNGKey(0))
    sac_batch = _batch(rng, (1, 256), a.obs_dim, a.act_dim)
    sac_flops = _flops(sac.update, sac_state, sac_batch)
    sac_call = lambda s: sac.update(s, sac_batch)[0]  # noqa: E731
    sac_state = jax.block_until_ready(sac_call(sac_state))  # compile
    print(f"device: {jax.devices()[0]}; obs {a.obs_dim}, act {a.act_dim}, 256x256, batch 256")
    print("| program | GFLOP / call | calls / s (wall) | GFLOP/s (wall) | vs SAC (wall) | "
          "calls / CPU-s | GFLOP / CPU-s | vs SAC (CPU) |")
    print("|---|---|---|---|---|---|---|---|")
    betas = [float(x) for x in a.betas.split(",")]
    runs = [(int(n), loop, beta) for n in a.chains.split(",")
            for loop in a.chain_loop.split(",") for beta in betas]
    for n, loop, beta in runs:
        cfg = dict(n_chains=n, inverse_temperature=beta)
        ens = LangevinCritics(LangevinConfig(chain_loop=loop, **cfg), sac)
        ens_state = ens.init(jax.random.PRNGKey(1))
        batches = _batch(rng, (1, n, 256), a.obs_dim, a.act_dim)
        counted = LangevinCritics(LangevinConfig(chain_loop="vmap", **cfg), sac)
        ens_flops = _flops(counted.update, ens_state, sac_state, batches)
        ens_call = lambda s: ens.update(s, sac_state, batches)[0]  # noqa: E731
        ens_state = jax.block_until_ready(ens_call(ens_state))
        rates = {"sac": [], "ens": []}
        for _ in range(a.rounds):  # alternate, so both see the same machine load
            wall, cpu, sac_state = _rate(sac_call, sac_state, a.seconds)
            rates["sac"].append((wall, cpu))
            wall, cpu, ens_state = _rate(ens_call, ens_state, a.seconds)
            rates["ens"].append((wall, cpu))
        (sw, sc), (ew, ec) = (np.median(np.array(rates[k]), axis=0) for k in ("sac", "ens"))
        gf = lambda flops, r: flops * r / 1e9  # noqa: E731
        default = (n, loop, beta) == (10, "map", 100.0)
        run.row("programs", program="SAC update (G=1)", gflop_per_call=sac_flops / 1e9,
                calls_per_s_wall=float(sw), calls_per_cpu_s=float(sc),
                gflop_per_cpu_s=gf(sac_flops, sc))
        run.row("programs", program=f"{n} chains (`{loop}`{', default' if default else ''}; "
                f"beta = {beta:g}), one step each", gflop_per_call=ens_flops / 1e9,
                calls_per_s_wall=float(ew), vs_sac_wall=gf(ens_flops, ew) / gf(sac_flops, sw),
                calls_per_cpu_s=float(ec), gflop_per_cpu_s=gf(ens_flops, ec),
                vs_sac_cpu=gf(ens_flops, ec) / gf(sac_flops, sc), default=default)
        print(f"| SAC update (G=1) | {sac_flops / 1e9:.4f} | {sw:.1f} | {gf(sac_flops, sw):.2f} "
              f"| 1 | {sc:.1f} | {gf(sac_flops, sc):.2f} | 1 |")
        print(f"| {n} chains ({loop}, beta={beta:g}), one step each | {ens_flops / 1e9:.4f} | "
              f"{ew:.1f} | {gf(ens_flops, ew):.2f} | {gf(ens_flops, ew) / gf(sac_flops, sw):.2f} | "
              f"{ec:.1f} | {gf(ens_flops, ec):.2f} | {gf(ens_flops, ec) / gf(sac_flops, sc):.2f} |")

if __name__ == "__main__":
    main()

"""A grid of numeric constants: one compiled program called per setting, or vmapped over it.

    .venv/bin/python benchmarks/grid_vmap.py [--episodes 400] [--seeds 4]

Where a sweep varies only numeric constants, is running the grid as one vmapped program faster
than calling the shared program once per setting? pl-bump S=20, d=8, m=2, H=5
(the quick preset's size), lmc-lsvi with J = 20, t* = 20, and three grids of the kind the
presets sweep: beta over 5 values, epsilon-free constants of the exact-law sampler (J over
5, 20, 80: the exact-law cost does not depend on J) and t* over 0, 1, 3, 10, 30 (the ablation:
a vmapped loop runs every lane to the largest t*).

"per setting" is ``lmclsvi.run`` once per setting, the program compiled before timing (as a
sweep worker does after its first task); "vmapped" is the same chunk program
(``runner.chunk_program``) vmapped over the stacked ``backward_pass.Constants`` of the grid, jitted
once, compiled before timing, run in the same chunks of 100 episodes. Both in CPU time of this
process. It prints the largest difference between the two regrets: like a batch of more
seeds, a wider vmap can change the last bits (XLA vectorises the lanes differently), which is
why sweeps do not use it: a stored run's bits would depend on the grid it was run in.
"""

from __future__ import annotations

import time

import numpy as np

import harness
import lmclsvi
import synthetic_mdps as sm
from lmclsvi import runner
from lmclsvi.jax64 import jax, jnp
from lmclsvi.linear_env import LinearEnv

SIZE = dict(n_states=20, feature_dim=8, action_dim=2, horizon=5)
BASE = dict(agent="lmc-lsvi", lmc_steps=20, ascent_steps=20)
GRIDS = {"beta": ("inverse_temperature", [1.0, 3.0, 10.0, 30.0, 100.0]),
         "J (exact-law)": ("lmc_steps", [5, 20, 80]),
         "t*": ("ascent_steps", [0, 1, 3, 10, 30])}


def per_setting(mdp, cfgs, K, seeds):
    lmclsvi.run(mdp, cfgs[0], K, seeds=seeds, progress=False)            # compile
    start = time.process_time()
    regrets = [lmclsvi.run(mdp, c, K, seeds=seeds, progress=False).regret for c in cfgs]
    return time.process_time() - start, regrets


def vmapped(mdp, cfgs, K, seeds):
    env = LinearEnv(mdp)
    plan = sm.optimal_values(mdp)
    v_star = float(plan.V[0, mdp.initial_state])
    consts = [runner.resolve_constants(mdp, c, K, plan) for c in cfgs]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs)), *consts)
    inputs = runner.ProgramInputs(env.arrays(), stacked, v_star)
    program = runner.chunk_program(env, cfgs[0], False, 0, use_jit=False)
    in_axes = (runner.ProgramInputs(None, 0, None), 0, None, None, None)
    grid_program = jax.jit(jax.vmap(program, in_axes=in_axes), static_argnums=4)
    keys = jnp.stack([jax.random.key_data(jax.random.key(s)) for s in seeds])
    init = runner.program_agent(env, cfgs[0].program_config(),
                                runner.ProgramInputs(env.arrays(), consts[0], v_star), False, 0).init
    state0 = jax.vmap(lambda kd: init(jax.random.wrap_key_data(kd)))(keys)
    state0 = jax.tree_util.tree_map(lambda x: jnp.stack([x] * len(cfgs)), state0)
    chunk = runner.chunk_size(K)

    def episodes():
        state, regret = state0, []
        for k0 in range(0, K, chunk):
            state, out = grid_program(inputs, state, keys, k0, min(chunk, K - k0))
            regret.append(np.asarray(out.regret))
        return np.concatenate(regret, axis=2)

    episodes()                                                               # compile
    start = time.process_time()
    regret = episodes()
    return time.process_time() - start, list(regret)


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--seeds", type=int, default=4)
    args = parser.parse_args()
    with harness.Run("grid_vmap", args) as run:
        compare(args, run)


def compare(args, run: harness.Run) -> None:
    mdp = sm.make("pl-bump", seed=0, **SIZE)
    seeds = list(range(args.seeds))
    print(f"pl-bump S=20 d=8 m=2 H=5, lmc-lsvi J=20 t*=20, K={args.episodes}, "
          f"{args.seeds} seeds; CPU seconds")
    for name, (field, values) in GRIDS.items():
        cfgs = [lmclsvi.AgentConfig(**{**BASE, field: v}) for v in values]
        seq, seq_regret = per_setting(mdp, cfgs, args.episodes, seeds)
        vm, vm_regret = vmapped(mdp, cfgs, args.episodes, seeds)
        diff = max(float(np.abs(a - b).max()) for a, b in zip(seq_regret, vm_regret))
        run.row("grids", grid=name, settings=len(values), per_setting_cpu_s=seq,
                vmapped_cpu_s=vm, speedup=seq / vm, max_regret_difference=diff)
        print(f"{name:14s} {len(values)} settings: per setting {seq:6.2f} s, vmapped "
              f"{vm:6.2f} s ({seq / vm:.2f}x), largest regret difference {diff:.1e}", flush=True)


if __name__ == "__main__":
    main()

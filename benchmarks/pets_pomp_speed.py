"""POMP's and PETS-POMP's cost per environment step on Hopper-v5 at the paper's config.

Measured, each after compilation, on real Hopper-v5 transitions (random actions) and an
ensemble fitted to them (``pets.dynamics``, 7 x 4x200, 5 elites):

* env: one ``Env.step``;
* D3P: one planned action (``POMPAgent.plan``, H = 4, 64 step sizes) at 0, 5 and 10
  iterations; training draws Uniform{0..10} (mean 5), evaluation runs 5;
* updates: one jitted update of G = 10 steps with POMP's policy loss through H = 4 model
  steps, next to SAC's update of G = 10 in the same run (the ratio is the cost of the
  model-based policy gradient);
* PETS-POMP: the Thompson action (Table 1's Hopper row: 10 chains, 50 Adam steps, or DBAS
  with M = 1000, 15 iterations) with the D3P action as a start, and the chains' update
  (10 chains, one minibatch each);
* model: one round (``MBPO.round``: retrain with early stopping + 100k rollouts of k = 1)
  on N transitions.

The projection of the paper's budget (Hopper 250k steps, one round per 250 steps) takes a
round's fit as proportional to N (its epochs as measured at N: an assumption; ``--quick``
caps them at 5, early stopping usually runs more), its rollouts as measured, and
ε = 0.8 of the actions as Thompson ones for PETS-POMP. Note the machine's load with it.

    .venv/bin/python benchmarks/pets_pomp_speed.py [--n 10000] [--quick]
"""
from __future__ import annotations

import os
import time

import jax
import numpy as np

import harness
from pets.dynamics import DynamicsConfig
from pets.langevin import LangevinConfig, LangevinCritics
from pets.mbpo import MBPO, MBPOConfig, mix
from pets.pomp import POMPAgent, POMPConfig
from pets.sac import SAC, SACConfig
from pets.thompson import ThompsonActor, ThompsonConfig

# Hopper random-action data: the same collector as the MBPO benchmark (a script beside this one)
from pets_mbpo_speed import collect


def timed(fn, reps: int) -> float:
    """Seconds per call of ``fn`` after one compiling call."""
    jax.block_until_ready(fn())
    t0 = time.perf_counter()
    for _ in range(reps):
        out = fn()
    jax.block_until_ready(out)
    return (time.perf_counter() - t0) / reps


def main():
    p = harness.parser(__doc__)
    p.add_argument("--n", type=int, default=10_000, help="real transitions for the model")
    p.add_argument("--quick", action="store_true", help="10k rollouts, capped fit (smoke)")
    p.add_argument("--reps", type=int, default=20)
    a = p.parse_args()
    with harness.Run("pets_pomp_speed", a) as run:
        measure(a, run.results)


def measure(a, results: dict) -> None:
    budget, freq, eps = 250_000, 250, 0.8
    mcfg = MBPOConfig(rollout_batch_size=10_000 if a.quick else 100_000,
                      rollout_schedule=(0, 1, 1, 1))
    dcfg = DynamicsConfig(max_epochs=5 if a.quick else None)
    buf, t_env = collect(a.n)
    d, m = buf.obs.shape[1], buf.action.shape[1]
    scfg = SACConfig(gradient_steps=10)
    pomp = POMPAgent(scfg, d, m, POMPConfig(), dcfg, "Hopper-v5")
    sac = SAC(scfg, d, m)
    state = pomp.init(jax.random.PRNGKey(0))
    model = MBPO(mcfg, dcfg, pomp, "Hopper-v5", a.n)
    mstate = model.init(np.random.SeedSequence(0))
    print(f"device {jax.devices()[0]}, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f}; Hopper-v5 (d={d}, m={m}), ensemble 7 x 4x200, N = {a.n}")
    print(f"env step:                  {1e3 * t_env:8.3f} ms")

    t0 = time.perf_counter()
    mstate, mm = model.round(mstate, state, buf, a.n)  # compiles the fit and the rollouts
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    mstate, mm = model.round(mstate, state, buf, a.n)
    t_round = time.perf_counter() - t0
    t0 = time.perf_counter()  # the fit alone (the rest of a round is its rollouts)
    jax.block_until_ready(model.dynamics.train(
        mstate.dynamics, jax.random.PRNGKey(1), np.random.default_rng(1), buf.obs, buf.action,
        buf.reward, buf.next_obs))
    t_fit = time.perf_counter() - t0
    # per 100k rollouts (the paper's round), whatever --quick ran
    t_roll = max(t_round - t_fit, 0.0) * 100_000 / mcfg.rollout_batch_size
    print(f"model round: fit {t_fit:.2f} s ({mm['model_epochs']} epochs at N = {a.n}), "
          f"100k rollouts (k = 1) {t_roll:.2f} s; first round with compilation {t_first:.1f} s")
    dyn = mstate.dynamics

    obs = buf.obs[:64]
    keys = iter(jax.random.split(jax.random.PRNGKey(1), 10 ** 6))
    t_plan = {}
    for n_it in (0, 5, 10):
        agent = POMPAgent(scfg, d, m, POMPConfig(plan_iters_max=n_it, plan_iters_eval=n_it),
                          dcfg, "Hopper-v5")
        i = iter(range(10 ** 6))
        t_plan[n_it] = timed(lambda: agent.plan(next(keys), state, dyn, obs[next(i) % 64], True),
                             a.reps)
        print(f"D3P action, {n_it:2d} iterations: {1e3 * t_plan[n_it]:8.2f} ms")
    t_train_plan = t_plan[5]  # training: Uniform{0..10}, the cost is linear in the count

    rng = np.random.default_rng(3)
    batches = lambda G: mix(mcfg, rng, buf, mstate.buffer, G, 256)  # noqa: E731
    t_pomp = timed(lambda: pomp.update(state, batches(10), dyn)[0], max(a.reps // 4, 3))
    t_sac = timed(lambda: sac.update(state, batches(10))[0], max(a.reps // 4, 3))
    print(f"POMP update (G=10, H=4):   {1e3 * t_pomp:8.1f} ms   SAC update (G=10): "
          f"{1e3 * t_sac:.1f} ms   ratio {t_pomp / t_sac:.2f}")

    critics = LangevinCritics(LangevinConfig(n_chains=10), pomp)
    ens = critics.init(jax.random.PRNGKey(4))
    t_chains = timed(lambda: critics.update(ens, state, batches(10))[0], max(a.reps // 4, 3))
    t_ts = {}
    for method, over in (("adam", dict(n_init=10, n_grad_steps=50, grad_lr=0.005)),
                         ("dbas", dict(dbas_samples=1000, dbas_iterations=15))):
        actor = ThompsonActor(ThompsonConfig(action_search=method, **over), pomp, critics)
        a_d3p = np.zeros(m, np.float32)
        t_ts[method] = timed(lambda: actor.act(next(keys), state, ens, obs[0], a_d3p)[0], a.reps)
        print(f"Thompson action ({method}):    {1e3 * t_ts[method]:8.2f} ms (+ the D3P action)")
    print(f"chains update (10 chains): {1e3 * t_chains:8.1f} ms per env step")

    rounds = budget // freq
    # a fit's cost grows with the data (epochs x ceil(0.8 N / 256) minibatches; epochs as
    # measured at N, an assumption); the rollouts' does not
    t_model = sum(t_fit * (5000 + i * freq) / a.n + t_roll for i in range(rounds))
    per_step = t_env + t_train_plan + t_pomp
    total = {"POMP": budget * per_step + t_model}
    for method in ("adam", "dbas"):
        total[f"PETS-POMP ({method})"] = budget * (per_step + eps * t_ts[method] + t_chains) \
            + t_model
    print(f"projected Hopper budget {budget // 1000}k steps ({rounds} model rounds, "
          f"{t_model / 3600:.1f} h of them):")
    results.update(env_step_ms=1e3 * t_env, fit_s=t_fit, rollouts_100k_s=t_roll,
                   d3p_ms={str(k): 1e3 * v for k, v in t_plan.items()}, pomp_update_ms=1e3 * t_pomp,
                   sac_update_ms=1e3 * t_sac, chains_update_ms=1e3 * t_chains,
                   thompson_ms={k: 1e3 * v for k, v in t_ts.items()},
                   projection_h={k: v / 3600 for k, v in total.items()})
    for name, tot in total.items():
        print(f"  {name:20s} {tot / 3600:7.1f} h   ({budget / tot:.2f} env steps/s)")


if __name__ == "__main__":
    main()

"""MBPO's cost per environment step on Hopper-v5 at the paper's config, split by job.

Measured, each after compilation, on real Hopper-v5 transitions (random actions):

* env: one ``Env.step`` (MuJoCo, host);
* model fit: one retrain of the 7 x 4x200 ensemble (``Dynamics.train``) on N transitions,
  reported per epoch (ceil(0.8 N / 256) minibatch steps of all 7 members) and with the
  number of epochs early stopping ran;
* rollouts: one round of 100k model rollouts (``MBPO.round`` minus the fit) at k = 1 and the
  schedule's k = 15;
* SAC: one jitted update of G = 20 steps on a real/model mix (``pets.mbpo.mix``).

The projection of the 125k-step budget sums, over the 500 retrains (one per 250 steps, the
data growing by 250 each), epochs x the per-epoch cost at that N (epochs as measured on the
largest N here, an assumption: MBPO's epochs per retrain vary), plus the rollouts at the
scheduled k, plus 125k x (env step + SAC update). Note the machine's load with the numbers.

    .venv/bin/python benchmarks/pets_mbpo_speed.py [--n 10000] [--quick]
"""
from __future__ import annotations

import dataclasses
import os
import time

import jax
import numpy as np

import harness
from pets.dynamics import DynamicsConfig
from pets.envs import Env
from pets.mbpo import MBPO, MBPOConfig, mix, rollout_length
from pets.replay import ReplayBuffer
from pets.sac import SAC, SACConfig


def collect(n: int) -> tuple[ReplayBuffer, float]:
    """n random-action Hopper transitions and the mean seconds per env step."""
    env = Env("Hopper-v5", 0)
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(n, env.obs_dim, env.act_dim)
    obs = env.reset()
    t0 = time.perf_counter()
    for _ in range(n):
        a = rng.uniform(-1, 1, env.act_dim).astype(np.float32)
        nxt, r, term, trunc = env.step(a)
        buf.add(obs, a, r, nxt, term)
        obs = env.reset() if term or trunc else nxt
    dt = (time.perf_counter() - t0) / n
    env.close()
    return buf, dt


def main():
    p = harness.parser(__doc__)
    p.add_argument("--n", type=int, default=10_000, help="real transitions for the fit")
    p.add_argument("--quick", action="store_true", help="10k rollouts, capped fit (smoke)")
    a = p.parse_args()
    with harness.Run("pets_mbpo_speed", a) as run:
        measure(a, run.results)


def rollout_seconds(mcfg, dcfg, sac, sac_state, buf, state, dyn, n: int, k: int):
    """(seconds, mean length) of one round of rollouts at length k from the fitted ``dyn``,
    as ``MBPO.round`` times them (its fit here is one warm-started epoch; compiled first)."""
    cfg = dataclasses.replace(mcfg, rollout_schedule=(0, 1, k, k))
    m = MBPO(cfg, dataclasses.replace(dcfg, max_epochs=1), sac, "Hopper-v5", n)
    start = state._replace(dynamics=dyn, buffer=None, k=0)
    m.round(start, sac_state, buf, 0)                                       # compile
    timings: list = []
    out, metrics = m.round(start, sac_state, buf, 0, timings)
    seconds = timings[-1].rollout_seconds            # the round's ModelRoundTiming
    return seconds, metrics["rollout_mean_length"], out.buffer


def measure(a, results: dict) -> None:
    budget, freq = 125_000, 250
    mcfg = MBPOConfig(rollout_batch_size=10_000 if a.quick else 100_000)
    dcfg = DynamicsConfig(max_epochs=5 if a.quick else None)
    buf, t_env = collect(a.n)
    sac = SAC(SACConfig(gradient_steps=20, target_entropy=-1.0), buf.obs.shape[1],
              buf.action.shape[1])
    sac_state = sac.init(jax.random.PRNGKey(0))
    model = MBPO(mcfg, dcfg, sac, "Hopper-v5", a.n)
    state = model.init(np.random.SeedSequence(0))
    print(f"device {jax.devices()[0]}, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f}; Hopper-v5, ensemble 7 x 4x200, N = {a.n}")
    print(f"env step:             {1e3 * t_env:8.3f} ms")

    # model fit (the first call compiles; time the second, warm-started as in a run)
    state, _ = model.round(state, sac_state, buf, 0)
    t0 = time.perf_counter()
    dyn, fit = model.dynamics.train(state.dynamics, jax.random.PRNGKey(1),
                                    np.random.default_rng(1), buf.obs, buf.action,
                                    buf.reward, buf.next_obs)
    jax.block_until_ready(dyn)
    t_fit, epochs = time.perf_counter() - t0, int(fit.epochs)
    t_epoch = t_fit / max(epochs, 1)
    print(f"model fit:            {t_fit:8.2f} s  ({epochs} epochs, {t_epoch:.3f} s/epoch, "
          f"holdout MSE of elites {float(np.asarray(fit.holdout_mse)[dyn.elites].mean()):.4f})")

    # rollouts at k = 1 and k = 15, per 100k rollouts (the paper's round), whatever --quick ran
    t_roll, rng = {}, np.random.default_rng(2)
    for k in (1, 15):
        seconds, mean_length, out = rollout_seconds(mcfg, dcfg, sac, sac_state, buf, state, dyn,
                                                    a.n, k)
        t_roll[k] = seconds * 100_000 / mcfg.rollout_batch_size
        print(f"rollouts (100k, k={k:2d}): {t_roll[k]:8.2f} s  (mean length {mean_length:.2f})")

    # SAC G = 20 on the mix
    model_buf = out
    batches = mix(mcfg, rng, buf, model_buf, 20, 256)
    sac_state, _ = sac.update(sac_state, batches)
    jax.block_until_ready(sac_state)
    reps, t0 = 5, time.perf_counter()
    for _ in range(reps):
        sac_state, _ = sac.update(sac_state, mix(mcfg, rng, buf, model_buf, 20, 256))
    jax.block_until_ready(sac_state)
    t_sac = (time.perf_counter() - t0) / reps
    print(f"SAC update (G=20):    {1e3 * t_sac:8.1f} ms per env step")

    # projection of the 125k-step Hopper budget
    t_model = t_rolls = 0.0
    for i in range(budget // freq):
        n = 5000 + i * freq
        t_model += epochs * t_epoch * n / a.n
        k = rollout_length(mcfg, n)
        t_rolls += t_roll[1] + (t_roll[15] - t_roll[1]) * (k - 1) / 14
    t_steps = budget * (t_env + t_sac)
    total = t_model + t_rolls + t_steps
    results.update(env_step_ms=1e3 * t_env, fit_s=t_fit, fit_epochs=epochs,
                   rollouts_100k_s={str(k): v for k, v in t_roll.items()}, sac_g20_ms=1e3 * t_sac,
                   projection_h=dict(total=total / 3600, model=t_model / 3600,
                                     rollouts=t_rolls / 3600, sac=budget * t_sac / 3600,
                                     env=budget * t_env / 3600))
    print(f"projected 125k steps: {total / 3600:.1f} h = model fits {t_model / 3600:.1f} h + "
          f"rollouts {t_rolls / 3600:.1f} h + SAC {budget * t_sac / 3600:.1f} h + env "
          f"{budget * t_env / 3600:.2f} h ({budget / total:.1f} env steps/s)")


if __name__ == "__main__":
    main()

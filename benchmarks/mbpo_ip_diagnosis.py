"""Why MBPO does not beat SAC on InvertedPendulum-v5 at the reduced Figure 1 budget.

InvertedPendulum's observation ``(x, θ, v, ω)`` is its whole MuJoCo state, so any stored
transition ``(s, a, s')`` can be checked against the true dynamics: put ``s`` into MuJoCo,
apply ``a``, compare with ``s'``. Two subcommands:

``check CKPT --store DB``
    reads an MBPO checkpoint (read only) and prints, for 2000 transitions of its model buffer
    (what SAC trains on, 95% of every minibatch): per state dimension the true ``|Δs|``, the
    error of the stored (sampled) ``Δs`` and of the elite mean, the model's predicted std;
    how often the stored ``terminated`` agrees with the true one; and where the checkpoint's
    deterministic policy ends its evaluation episodes (cart position ``x``, the rail ends at
    ±1).

``train --rollouts {model,mean,true} --seed S [--target-entropy X] --store DB``
    MBPO as ``lmclsvi train --agent mbpo --preset paper --rollout-batch-size 10000
    --steps 2500 --learning-starts 500`` (InvertedPendulum-v5), with the branched rollouts'
    transitions from the learned model as usual (``model``), from the elite's mean instead of
    a sample (``mean``, MBPO's ``deterministic`` switch) or from the true dynamics (``true``;
    as a host callback inside the rollout program). The choice is the run's
    ``MBPOConfig.rollout_dynamics``, so each kind has its own run id and all three can share a
    store; ``true`` is a diagnostic, not an agent: this process adds its model step to
    ``pets.mbpo.ROLLOUT_STEPS`` (anywhere else such a run is refused), and the model is still
    fitted every 250 steps.

    .venv/bin/python benchmarks/mbpo_ip_diagnosis.py check results/checkpoints/RUN.pkl \
        --store results/lmclsvi.sqlite
    .venv/bin/python benchmarks/mbpo_ip_diagnosis.py train --rollouts true --seed 0 \
        --target-entropy -1 --store results/ip_true.sqlite
"""
from __future__ import annotations

import json
import sqlite3

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

import harness
from pets import checkpoint
from pets import mbpo as mbpo_module
from pets.config import config_from_json, make_config
from pets.dynamics import Dynamics
from pets.envs import Env, env_spec
from pets.mbpo import from_disk
from pets.sac import SAC

ENV = "InvertedPendulum-v5"
DIMS = ("x", "theta", "v", "omega")


class TrueStep:
    """``(s, a) -> (s', r, terminated)`` of InvertedPendulum-v5 from any observation."""

    def __init__(self):
        spec = env_spec(ENV)
        self.env = gym.make(spec.gym_id, **spec.kwargs)
        self.env.reset(seed=0)
        self.base = self.env.unwrapped
        space = self.env.action_space
        self.lo, self.hi = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)

    def __call__(self, obs: np.ndarray, action: np.ndarray):
        obs = np.asarray(obs, np.float64)
        nxt = np.zeros_like(obs)
        rew, term = np.zeros(len(obs)), np.zeros(len(obs), bool)
        for i in range(len(obs)):
            self.base.set_state(obs[i, :2], obs[i, 2:])
            u = self.lo + 0.5 * (np.clip(action[i], -1.0, 1.0) + 1.0) * (self.hi - self.lo)
            nxt[i], rew[i], term[i], _, _ = self.base.step(u)
        return nxt, rew, term


def _config_of(store: str, run_id: str):
    con = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
    row = con.execute("select config_json from pets_runs where run_id=?", (run_id,)).fetchone()
    con.close()
    if row is None:
        raise SystemExit(f"run {run_id} is not in {store}")
    return config_from_json(json.loads(row[0]))


def check(path: str, store: str, n: int = 2000, episodes: int = 3) -> dict:
    """Print (and return) the checkpoint's model-buffer errors and its policy's episodes."""
    ck = checkpoint.read(path)
    cfg = _config_of(store, ck["run_id"])
    if cfg.env != ENV or ck.get("model") is None:
        raise SystemExit(f"{path}: not a model-based {ENV} checkpoint")
    mb = ck["model"]["buffer"]
    idx = np.random.default_rng(0).choice(mb["size"], min(n, mb["size"]), replace=False)
    obs, act = mb["obs"][idx], mb["action"][idx]
    true_next, _, true_term = TrueStep()(obs, act)
    d_true = true_next - obs
    d_stored = mb["next_obs"][idx] - obs
    ms = from_disk(ck["model"])
    dyn = Dynamics(cfg.dynamics, obs.shape[1], act.shape[1], capacity=1)
    mu, logvar = dyn.predict(ms.dynamics, jnp.asarray(obs), jnp.asarray(act))
    elites = np.asarray(ms.dynamics.elites)
    mu, std = np.asarray(mu)[elites][..., 1:], np.sqrt(np.exp(np.asarray(logvar)[elites][..., 1:]))
    e_stored, e_mean = np.abs(d_stored - d_true), np.abs(mu.mean(0) - d_true)
    print(f"{ck['run_id']} at step {ck['step']}: {len(idx)} model-buffer transitions vs the "
          f"true dynamics")
    print(f"{'dim':6s} {'|true ds| med':>13s} {'stored err med':>14s} {'rms':>7s} "
          f"{'mean err med':>12s} {'rms':>7s} {'pred std med':>12s} {'p99':>7s}")
    out = {"run_id": ck["run_id"], "step": ck["step"], "transitions": len(idx), "dims": [],
           "episodes": []}
    for d, name in enumerate(DIMS):
        out["dims"].append(dict(dim=name, true_ds_median=float(np.median(np.abs(d_true[:, d]))),
                                stored_error_median=float(np.median(e_stored[:, d])),
                                mean_error_median=float(np.median(e_mean[:, d])),
                                predicted_std_median=float(np.median(std[..., d]))))
        print(f"{name:6s} {np.median(np.abs(d_true[:, d])):13.4f} {np.median(e_stored[:, d]):14.4f} "
              f"{np.sqrt(np.mean(e_stored[:, d] ** 2)):7.4f} {np.median(e_mean[:, d]):12.4f} "
              f"{np.sqrt(np.mean(e_mean[:, d] ** 2)):7.4f} {np.median(std[..., d]):12.4f} "
              f"{np.percentile(std[..., d], 99):7.4f}")
    stored_term = mb["terminated"][idx] > 0
    out["terminated"] = dict(stored=float(stored_term.mean()), true=float(true_term.mean()),
                             disagree=float(np.mean(stored_term != true_term)))
    print(f"terminated: stored {stored_term.mean():.4f}, true {true_term.mean():.4f}, "
          f"disagree {np.mean(stored_term != true_term):.4f} (stored and not true "
          f"{np.mean(stored_term & ~true_term):.4f}, true and not stored "
          f"{np.mean(true_term & ~stored_term):.4f})")
    sac = SAC(cfg.sac, obs.shape[1], act.shape[1])
    params = ck.get("learner_state", ck.get("sac_state")).actor_params  # older files: sac_state
    env = Env(ENV, 7)
    for _ in range(episodes):
        o, done, steps = env.reset(), False, 0
        while not done:
            o, _, term, trunc = env.step(np.asarray(sac.mean_action(params, o)))
            steps, done = steps + 1, term or trunc
        out["episodes"].append(dict(steps=steps, x=float(o[0]), theta=float(o[1])))
        print(f"deterministic episode: {steps} steps, ends at x = {o[0]:+.3f}, theta = {o[1]:+.3f}")
    return out


def _true_step():
    """The rollouts' model step from the true dynamics (``pets.mbpo.ROLLOUT_STEPS["true"]``):
    MuJoCo set to each state, stepped, on the host."""
    true_step = TrueStep()

    def host(obs, action):
        nxt, rew, _ = true_step(np.asarray(obs), np.asarray(action))
        return nxt.astype(np.float32), rew.astype(np.float32)

    def step(dynamics, state, key, obs, action):
        shapes = (jax.ShapeDtypeStruct(obs.shape, jnp.float32),
                  jax.ShapeDtypeStruct(obs.shape[:1], jnp.float32))
        nxt, rew = jax.pure_callback(host, shapes, obs, action)
        return nxt, rew, jnp.zeros(obs.shape[:1], jnp.int32)
    return step


def run(kind: str, seed: int, target_entropy, store: str, steps: int) -> list:
    if kind == "true":           # the one process that can step the real pendulum from any state
        mbpo_module.ROLLOUT_STEPS["true"] = _true_step()
    from pets.train import train

    over = {} if target_entropy is None else {"target_entropy": target_entropy}
    cfg = make_config(agent="mbpo", preset="paper", env=ENV, rollout_batch_size=10_000,
                      steps=steps, learning_starts=500, seed=seed, eval_every=500,
                      eval_episodes=5, log_every=250, progress=False, store=store,
                      checkpoint_dir=store + ".ck", checkpoint_every=500,
                      rollout_dynamics=kind, **over)
    res = train(cfg, resume=True)
    print(f"{kind} rollouts, seed {seed}: " + " / ".join(f"{m:.1f}" for _, m, _ in res.evals))
    return [{"step": step, "mean_return": m} for step, m, _ in res.evals]


def main():
    p = harness.parser(__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("check", help="model-buffer transitions of a checkpoint vs the truth")
    c.add_argument("checkpoint")
    c.add_argument("--store", required=True, help="the run's results store (its config)")
    t = sub.add_parser("train", help="MBPO with the rollouts' transitions swapped")
    t.add_argument("--rollouts", choices=("model", "mean", "true"), required=True)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--target-entropy", type=float, default=None,
                   help="default: the preset's (-0.05)")
    t.add_argument("--steps", type=int, default=2500)
    t.add_argument("--store", required=True)
    a = p.parse_args()
    with harness.Run("mbpo_ip_diagnosis", a) as record:
        if a.cmd == "check":
            record.results["check"] = check(a.checkpoint, a.store)
        else:
            record.results["evals"] = run(a.rollouts, a.seed, a.target_entropy, a.store, a.steps)


if __name__ == "__main__":
    main()

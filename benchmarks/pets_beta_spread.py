"""How much the Langevin noise spreads the chains: β ∈ {1e2, 1e4, 1e6, 1e8, ∞}.

For each inverse temperature β, one PETS-SAC training run (``pets.train``, every other
setting the default, so the default architecture and n = 10 chains all updated every step)
on a short budget; then, from its final checkpoint:

* ``q_spread``: at 512 replay states x with the policy-mean action a = tanh(μ(x)), the std
  across the n chains of Q_i(x, a) (mean of each chain's twin heads), averaged over states,
  divided by the mean over states of |mean_i Q_i(x, a)|;
* ``action_std``: the Thompson-sampling action's diversity, the std (over 16 draws, averaged
  over action dimensions and 64 replay states) of ``ThompsonActor.act`` at a fixed state, each
  draw a fresh chain and fresh policy-sample starts;
* ``height_std``: Figure 4's measure, the mean per-step std of the torso height over 30
  rollouts of 40 steps from one start state acting with the run's ε-mixture
  (``pets.diversity.rollout_heights``);
* ``final_return``: the run's final deterministic evaluation (``eval_episodes`` episodes).

Runs go to ``--store`` with checkpoints under ``--dir`` and resume (a rerun skips what is
done); the table is printed and written to ``--csv``.

    .venv/bin/python benchmarks/pets_beta_spread.py --steps 2000 --learning-starts 1000 \\
        --dir results/pets_beta --csv docs/results/pets_beta_spread.csv
"""
import csv
import math
from pathlib import Path

import jax
import numpy as np

import harness
from pets import checkpoint
from pets.diversity import rollout_heights
from pets.train import checkpoint_path, load_agent, make_config, train

BETAS = (1e2, 1e4, 1e6, 1e8, math.inf)


def spread(cfg, seed: int = 0) -> dict:
    sac, critics, actor, sac_state, ens_state, step = load_agent(cfg)
    buf = checkpoint.read(checkpoint_path(cfg))["buffer"]
    rng = np.random.default_rng(seed)
    x = buf["obs"][rng.integers(0, buf["size"], 512)]
    a = np.asarray(sac.mean_action(sac_state.actor_params, x))
    q = np.asarray(jax.vmap(lambda p: critics.critic.apply(p, x, a).mean(0))(ens_state.params))
    q_spread = float(q.std(0).mean() / np.abs(q.mean(0)).mean())
    keys = jax.random.split(jax.random.PRNGKey(seed), 64 * 16).reshape(64, 16, -1)
    acts = np.array([[np.asarray(actor.act(k, sac_state, ens_state, xs)[0]) for k in ks]
                     for xs, ks in zip(x[:64], keys)])  # (64, 16, m)
    heights = rollout_heights(cfg, sac, critics, actor, sac_state, ens_state, step, seed=seed)
    return {"q_spread": q_spread, "action_std": float(acts.std(1).mean()),
            "height_std": float(np.nanmean(np.nanstd(heights, axis=0)))}


def main():
    p = harness.parser(__doc__)
    p.add_argument("--env", default="Hopper-v5")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--dir", default="results/beta_spread")
    p.add_argument("--csv", default="results/beta_spread.csv")
    a = p.parse_args()
    with harness.Run("pets_beta_spread", a) as run:
        rows = run.results.setdefault("spread", [])
        measure(a, rows)


def measure(a, rows: list) -> None:
    for beta in BETAS:
        cfg = make_config(agent="pets-sac", env=a.env, steps=a.steps, seed=a.seed,
                          learning_starts=a.learning_starts, inverse_temperature=beta,
                          eval_every=0, eval_episodes=5, checkpoint_every=a.steps,
                          checkpoint_dir=str(Path(a.dir) / "ck"),
                          store=str(Path(a.dir) / "beta.sqlite"), progress=False)
        result = train(cfg, resume=True)
        row = {"beta": beta if math.isfinite(beta) else "inf", **spread(cfg, a.seed),
               "final_return": result.evals[-1][1]}
        rows.append(row)
        print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                       for k, v in row.items()), flush=True)
    Path(a.csv).parent.mkdir(parents=True, exist_ok=True)
    with open(a.csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"{a.env}, {a.steps} steps ({a.learning_starts} random), seed {a.seed}: {a.csv}")


if __name__ == "__main__":
    main()

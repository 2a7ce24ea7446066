"""Action diversity (paper Figure 4): many short rollouts from ONE state, per acting rule.

From one Hopper state (the first state of an episode, seeded), run ``n_rollouts``
rollouts of ``horizon`` steps, each restarting from exactly that simulator state
(``Env.set_state``), acting with the run's own acting rule:

* SAC — a sample of the policy, ``a = tanh(μ + σ ξ)``;
* PETS-SAC / PETS-MBPO — with probability ε (the run's ε at its checkpoint step) the
  Thompson-sampling action (a fresh uniformly chosen Langevin chain, Adam or DBAS), otherwise
  a policy sample;
* ε-uniform SAC — with probability ε (as above) an action uniform on the box, from its own
  generator, otherwise a policy sample;
* POMP — the D3P action (training mode: a policy-sample start, Uniform{0..10} iterations)
  under the checkpoint's ensemble; PETS-POMP — with probability ε the Thompson action with
  the D3P action among its starts, otherwise POMP's (Figure 4 pairs PETS-POMP with POMP).

The torso height (``qpos[1]``) after every step is recorded; after a termination the
remaining steps are NaN (the figure takes the per-step std over the rollouts still alive).
Results go to the store's ``pets_diversity(run_id, rollout, step, height)`` table, which
``paper_figures/pets_action_diversity.py`` reads.

    .venv/bin/python -m pets.diversity --run-id RUN [--store PATH] [--checkpoint PATH]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional

import jax
import numpy as np

from lab.validation import InputError

from . import results
from .envs import Env, seed_int
from .agents import ActInputs
from .explore import ExploreState
from .thompson import epsilon_at
from .train import config_from_json, load_agent, load_dynamics

__all__ = ["rollout_heights", "record", "main"]


def rollout_heights(config, base, critics, actor, learner_state, ens_state, step: int,
                    n_rollouts: int = 30, horizon: int = 40, seed: int = 0,
                    dynamics=None) -> np.ndarray:
    """Torso heights ``(n_rollouts, horizon)`` of rollouts from one start state
    (``dynamics``: the ensemble's DynamicsState, for a learner that ``uses_model``)."""
    seq = np.random.SeedSequence(seed)
    env_seq, np_seq, jax_seq = seq.spawn(3)
    env = Env(config.env, env_seq, config.sparse_threshold, config.power)
    obs0 = env.reset()
    start = env.get_state()
    rng = np.random.default_rng(np_seq)
    key = jax.random.PRNGKey(seed_int(jax_seq))
    kind = config.kind
    # The run's ε at its checkpoint step, for every agent with ε actions (the PETS layer's
    # Thompson actions, eps-sac's uniform ones); 0 for the others, which never read it.
    eps = epsilon_at(config.thompson, step) if kind.epsilon else 0.0
    heights = np.full((n_rollouts, horizon), np.nan)
    for r in range(n_rollouts):
        env.set_state(start)
        obs = obs0
        explore = ExploreState.fresh(env.act_dim) if kind.episodic else None  # a new episode
        for t in range(horizon):
            key, k = jax.random.split(key)
            action, _ = kind.act(k, ActInputs(base, actor, learner_state, ens_state, dynamics, obs,
                                              rng, eps, env.act_dim, config, explore))
            obs, _, term, _ = env.step(np.asarray(action))
            heights[r, t] = env.body_height()
            if term:
                break
    env.close()
    return heights


def record(store: str | Path, run_id: str, heights: np.ndarray) -> None:
    """Replace the run's rows of ``pets_diversity`` with ``heights`` (one transaction)."""
    results.record_diversity(store, run_id, heights)


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run-id", required=True, help="a run of the store (pets_runs.run_id)")
    p.add_argument("--store", default="results/lmclsvi.sqlite")
    p.add_argument("--checkpoint", default=None, help="default: the run's checkpoint path")
    p.add_argument("--rollouts", type=int, default=30)
    p.add_argument("--horizon", type=int, default=40)
    p.add_argument("--seed", type=int, default=0, help="seed of the start state and actions")
    a = p.parse_args(argv)
    try:
        return _run(a)
    except InputError as err:  # a file that is no store, a checkpoint of another run
        print("error: " + " ".join(str(err).splitlines()), file=sys.stderr)
        return 2


def _run(a: argparse.Namespace) -> int:
    """``main``'s body: record the rollouts of run ``a.run_id``."""
    stored = results.run_config(a.store, a.run_id)
    if stored is None:
        print(f"error: no run {a.run_id!r} in {a.store}", file=sys.stderr)
        return 2
    config = config_from_json(stored)
    agent = load_agent(config, a.checkpoint)
    dynamics = load_dynamics(config, a.checkpoint) if agent[0].uses_model else None
    heights = rollout_heights(config, *agent, n_rollouts=a.rollouts, horizon=a.horizon,
                              seed=a.seed, dynamics=dynamics)
    record(a.store, a.run_id, heights)
    print(f"{a.run_id}: mean per-step std of the torso height "
          f"{np.nanmean(np.nanstd(heights, axis=0)):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

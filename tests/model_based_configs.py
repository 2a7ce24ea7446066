"""Tiny model-based training configs shared by the MBPO / PETS-MBPO and POMP / PETS-POMP tests.

``tiny_config(tmp_path, agent, steps, **over)``: InvertedPendulum-v5, 60 random steps, 16-unit
networks, a 3-member ensemble (2 elites) refit every 40 steps for at most 3 epochs on 150
model rollouts, 3 Langevin chains and a 2-start, 2-step Adam action search, ε = 0.5; store
and checkpoints under ``tmp_path`` (the working directory when it is None). POMP agents
also get model rollouts of length 1 (POMP's), a 2-step planner and policy loss over 8 line-
search sizes and a small DBAS; the others keep MBPO's schedule of rollouts of length 2 from
epoch 0. ``over`` overrides any field. Sizes are the smallest that still exercise every
path (model rounds, Thompson actions, chains, checkpoints) in a few seconds per run.
"""
from __future__ import annotations

from pathlib import Path

from pets.agents import DEEP_AGENTS
from pets.config import TrainConfig, make_config, read_by

__all__ = ["TINY_MODEL_BASED", "TINY_POMP", "tiny_config"]

TINY_MODEL_BASED = dict(
    env="InvertedPendulum-v5", learning_starts=60, buffer_size=1000, eval_every=0,
    eval_episodes=1, progress=False, hidden=(16, 16), batch_size=32, gradient_steps=2,
    model_train_freq=40, rollout_batch_size=150, rollout_chunk=100,
    rollout_schedule=(0, 1, 2, 2), epoch_length=50, ensemble_size=3, elites=2,
    model_hidden=(16,), weight_decays=(1e-4, 1e-4), max_epochs=3, n_chains=3, n_grad_steps=2,
    n_init=2, epsilon=0.5)

TINY_POMP = dict(
    rollout_schedule=(0, 1, 1, 1), dbas_samples=20, dbas_iterations=2, dbas_components=2,
    dbas_quantile=0.5, plan_horizon=2, actor_horizon=2, plan_step_sizes=8)


def tiny_config(tmp_path: Path | None, agent: str, steps: int, **over) -> TrainConfig:
    """The tiny config of ``agent`` for ``steps`` environment steps (see the module doc)."""
    root = tmp_path or Path(".")
    shared = {**TINY_MODEL_BASED, **(TINY_POMP if "pomp" in DEEP_AGENTS[agent].configs else {})}
    # The shared sizes go to the agents that read them (make_config refuses the others).
    fields = {**read_by(agent, shared),
              "agent": agent, "steps": steps, "store": str(root / "r.sqlite"),
              "checkpoint_dir": str(root / "ck"), **over}
    return make_config(**fields)

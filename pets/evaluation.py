"""Deterministic evaluation: episodes with the policy mean tanh(μ(x)) on a fresh environment.

The evaluation environment of the evaluation at step ``t`` is seeded from the run's
evaluation SeedSequence child and ``t`` (``eval_seed``), so an evaluation consumes nothing
from the training streams and the same step always sees the same episodes.
"""
from __future__ import annotations

import time
from typing import Callable, Optional

import numpy as np

from .envs import Env
from .precision import float32_mode

__all__ = ["evaluate", "eval_seed"]


def eval_seed(eval_seq: np.random.SeedSequence, step: int) -> np.random.SeedSequence:
    """The SeedSequence of the evaluation at environment step ``step``."""
    return np.random.SeedSequence(eval_seq.entropy, spawn_key=eval_seq.spawn_key + (step,))


def evaluate(sac, actor_params, env_name: str, seq: np.random.SeedSequence,
             episodes: int, act: Optional[Callable] = None,
             lengths: Optional[list] = None,
             threshold: Optional[float] = None) -> list[float]:
    """Returns of ``episodes`` episodes with the deterministic action tanh(μ(x)), or with
    ``act(obs) -> action`` if given (POMP's planner from the policy mean); in float32 mode,
    like training. ``lengths``: a list that gets each episode's (number of steps, wall
    seconds) (``pets.cost.calibrate``). ``threshold``: a sparse-reward env's threshold."""
    with float32_mode():
        return _evaluate(sac, actor_params, env_name, seq, episodes, act, lengths, threshold)


def _evaluate(sac, actor_params, env_name, seq, episodes: int, act=None,
              lengths=None, threshold=None) -> list[float]:
    env = Env(env_name, seq, threshold)
    returns = []
    for _ in range(episodes):
        start = time.perf_counter()
        obs, total, done, n = env.reset(), 0.0, False, 0
        while not done:
            a = sac.mean_action(actor_params, obs) if act is None else act(obs)
            obs, r, term, trunc = env.step(np.asarray(a))
            total, n = total + r, n + 1
            done = term or trunc
        returns.append(total)
        if lengths is not None:
            lengths.append((n, time.perf_counter() - start))
    env.close()
    return returns

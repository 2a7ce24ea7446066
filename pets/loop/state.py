"""The state the environment loop carries from one step to the next: one ``LoopState``.

``pets.loop.core``'s steps take one and return the next (``_replace``); a checkpoint
(``pets.checkpoint``) is one of them on disk, so what a checkpoint holds is written once: the
fields below.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..replay import ReplayBuffer

__all__ = ["LoopState"]


class LoopState(NamedTuple):
    """Everything the environment loop carries from one step to the next.

    Attributes:
      step: environment steps done.
      learner_state: the base learner's state (``pets.learner.Learner``; SAC's and POMP's
        ``pets.sac.TrainState``).
      ens_state: the LangevinState (agents with chains) or None.
      key: the loop's JAX key (actions, Thompson searches).
      rng: the numpy Generator (warm-up actions, the ε coin, minibatch indices).
      buffer: the ReplayBuffer.
      env_state: the training simulator's state (``Env.get_state``); filled in by ``save``.
      obs: the current observation.
      ep_ret: return of the current training episode so far.
      ep_len: length of the current training episode so far.
      n_ts: Thompson-sampling actions taken.
      evals: [(step, mean return, std return)] of the evaluations so far.
      ep_returns: [(step, return)] of the finished training episodes.
      model: MBPO's ``pets.mbpo.ModelState`` (model, model buffer, its key and generator),
        or None for model-free agents.
      pets_rng: PETS-POMP's and eps-sac's own numpy Generator (the ε coin; the chains'
        minibatches, the uniform actions), kept apart so that the base agent's streams are
        untouched, or None.
      explore: the per-episode ``pets.explore.ExploreState`` of a row with ``episodic``
        (OU noise, held action, committed chain), or None.
    """

    step: int
    learner_state: object
    ens_state: object
    key: object
    rng: np.random.Generator
    buffer: ReplayBuffer
    env_state: object
    obs: np.ndarray
    ep_ret: float
    ep_len: int
    n_ts: int
    evals: list
    ep_returns: list
    model: object = None
    pets_rng: object = None
    explore: object = None

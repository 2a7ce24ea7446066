"""Wall-clock records of a run's costly parts, for the sweep cost model (``pets.cost``).

The environment loop (``pets.loop.evaluate``) appends an ``EvalTiming`` per evaluation and
``pets.mbpo.MBPO.round`` a ``ModelRoundTiming`` per model round to a ``Timings`` passed to
``pets.train.train(timings=...)``; no number of the run depends on them.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

__all__ = ["EvalTiming", "ModelRoundTiming", "Timings"]


class EvalTiming(NamedTuple):
    """One evaluation.

    Attributes:
      step: the environment step it evaluated at.
      seconds: its wall seconds, making its environment included.
      episodes: [(episode steps, wall seconds)] of its episodes.
    """

    step: int
    seconds: float
    episodes: list


class ModelRoundTiming(NamedTuple):
    """One MBPO model round (a refit, then one round of model rollouts).

    Attributes:
      step: the environment step it ran at.
      rows: the refit's training rows (the real transitions less the hold-out).
      epochs: the refit's epochs (early stopping decides them).
      fit_seconds: the refit's wall seconds.
      length: the rollout length k.
      rollout_seconds: the rollouts' wall seconds.
    """

    step: int
    rows: int
    epochs: int
    fit_seconds: float
    length: int
    rollout_seconds: float


@dataclasses.dataclass
class Timings:
    """What one run measured: its evaluations and its model rounds, in order."""

    evals: list = dataclasses.field(default_factory=list)
    rounds: list = dataclasses.field(default_factory=list)

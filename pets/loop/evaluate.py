"""The evaluation hook: deterministic episodes every ``eval_every`` steps and at the end.

The episodes are ``pets.evaluation.evaluate``'s on a fresh environment seeded from the
run's evaluation SeedSequence and the step; planning agents (``learner == "pomp"``) act
with D3P from the policy mean (5 iterations), its elite draws from a child of that seed.
"""
from __future__ import annotations

import time
from typing import Optional

import jax
import numpy as np

from ..checkpoint import LoopState
from ..envs import seed_int
from ..evaluation import eval_seed, evaluate
from ..timings import EvalTiming
from .core import NonFinite

__all__ = ["Evaluator"]


class Evaluator:
    """Evaluations of one run; ``timings`` (a list or None) gets an ``EvalTiming`` each."""

    def __init__(self, cfg, base, eval_seq: np.random.SeedSequence, sinks,
                 timings: Optional[list] = None):
        self.cfg, self.base, self.eval_seq = cfg, base, eval_seq
        self.sinks, self.timings = sinks, timings

    def due(self, step: int) -> bool:
        """Whether ``step`` is a periodic evaluation's (the final one runs whatever it is)."""
        return bool(self.cfg.eval_every) and step % self.cfg.eval_every == 0

    def _planner(self, s: LoopState, step: int):
        """D3P from the policy mean, ``act(obs) -> action``; None for the others."""
        if self.cfg.kind.learner != "pomp":
            return None
        seq = eval_seed(self.eval_seq, step)
        key = jax.random.PRNGKey(seed_int(np.random.SeedSequence(
            seq.entropy, spawn_key=seq.spawn_key + (1,))))
        count = iter(range(1 << 30))
        return lambda o: self.base.plan(jax.random.fold_in(key, next(count)),  # noqa: E731
                                        s.sac_state, s.model.dynamics, o, True)[0]

    def __call__(self, s: LoopState, step: int) -> LoopState:
        """Evaluate at ``step``: the state with ``(step, mean, std)`` added to its evals.
        Raises NonFinite on a non-finite return."""
        cfg = self.cfg
        act = self._planner(s, step)
        t0, lengths = time.perf_counter(), None if self.timings is None else []
        rets = evaluate(self.base, s.sac_state.actor_params, cfg.env,
                        eval_seed(self.eval_seq, step), cfg.eval_episodes, act, lengths,
                        cfg.sparse_threshold)
        if self.timings is not None:
            self.timings.append(EvalTiming(step, time.perf_counter() - t0, lengths))
        if not np.all(np.isfinite(rets)):
            raise NonFinite(step, "evaluation return")
        self.sinks.evaluation(step, rets, s.ep_ret)
        return s._replace(evals=[*s.evals, (step, float(np.mean(rets)), float(np.std(rets)))])

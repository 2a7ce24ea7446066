"""Deterministic evaluation: episodes on a fresh environment every ``eval_every`` steps and at
the end (the ``Evaluator`` hook), with the policy mean or, for a learner that plans, its plan
from the mean.

On a synthetic env (``pets.envs``: a linear MDP whose values are known) an evaluation is
exact instead: one "return", the exact expected return of the deterministic policy
(``Env.exact_return``), so that V* minus it is the policy's exact regret.

The evaluation environment of the evaluation at step ``t`` is seeded from the run's
evaluation SeedSequence child and ``t`` (``eval_seed``), so an evaluation consumes nothing
from the training streams and the same step always sees the same episodes. A learner that
plans (``pets.learner.Planner``: POMP's D3P, 5 iterations from the policy mean) draws its
plans' keys from a child of that seed.
"""
from __future__ import annotations

import time
from typing import Callable, Optional

import jax
import numpy as np

from ..envs import Env, seed_int
from ..precision import float32_mode
from ..timings import EvalTiming
from .core import NonFinite
from .state import LoopState

__all__ = ["Evaluator", "evaluate", "eval_seed"]


def eval_seed(eval_seq: np.random.SeedSequence, step: int) -> np.random.SeedSequence:
    """The SeedSequence of the evaluation at environment step ``step``."""
    return np.random.SeedSequence(eval_seq.entropy, spawn_key=eval_seq.spawn_key + (step,))


def evaluate(learner, actor_params, env_name: str, seq: np.random.SeedSequence,
             episodes: int, act: Optional[Callable] = None,
             lengths: Optional[list] = None,
             threshold: Optional[float] = None,
             power: Optional[float] = None) -> list[float]:
    """Returns of ``episodes`` episodes with the learner's deterministic action
    ``mean_action`` (SAC's tanh(μ(x))), or with ``act(obs) -> action`` if given (POMP's
    planner from the policy mean); in float32 mode, like training. ``lengths``: a list that
    gets each episode's (number of steps, wall seconds) (``pets.cost.calibrate``).
    ``threshold``: a sparse-reward env's threshold; ``power``: MountainCar's engine power."""
    with float32_mode():
        return _evaluate(learner, actor_params, env_name, seq, episodes, act, lengths,
                         threshold, power)


def _evaluate(learner, actor_params, env_name, seq, episodes: int, act=None,
              lengths=None, threshold=None, power=None) -> list[float]:
    env = Env(env_name, seq, threshold, power)
    if env.mdp is not None:                     # exact: V^pi_1 of the deterministic policy
        start = time.perf_counter()
        value = env.exact_return(lambda o: learner.mean_action(actor_params, o) if act is None
                                 else act(o))
        if lengths is not None:
            lengths.append((env.mdp.horizon * env.mdp.n_states, time.perf_counter() - start))
        env.close()
        return [value]
    returns = []
    for _ in range(episodes):
        start = time.perf_counter()
        obs, total, done, n = env.reset(), 0.0, False, 0
        while not done:
            a = learner.mean_action(actor_params, obs) if act is None else act(obs)
            obs, r, term, trunc = env.step(np.asarray(a))
            total, n = total + r, n + 1
            done = term or trunc
        returns.append(total)
        if lengths is not None:
            lengths.append((n, time.perf_counter() - start))
    env.close()
    return returns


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
        """The learner's evaluation plan, ``act(obs) -> action``; None for a learner that
        does not plan."""
        if not self.base.plans:
            return None
        seq = eval_seed(self.eval_seq, step)
        key = jax.random.PRNGKey(seed_int(np.random.SeedSequence(
            seq.entropy, spawn_key=seq.spawn_key + (1,))))
        count = iter(range(1 << 30))
        return lambda o: self.base.plan(jax.random.fold_in(key, next(count)),  # noqa: E731
                                        s.learner_state, s.model.dynamics, o, True)[0]

    def __call__(self, s: LoopState, step: int) -> LoopState:
        """Evaluate at ``step``: the state with ``(step, mean, std)`` added to its evals.
        Raises NonFinite on a non-finite return."""
        cfg = self.cfg
        act = self._planner(s, step)
        t0, lengths = time.perf_counter(), None if self.timings is None else []
        rets = evaluate(self.base, s.learner_state.actor_params, cfg.env,
                        eval_seed(self.eval_seq, step), cfg.eval_episodes, act, lengths,
                        cfg.sparse_threshold, cfg.power)
        if self.timings is not None:
            self.timings.append(EvalTiming(step, time.perf_counter() - t0, lengths))
        if not np.all(np.isfinite(rets)):
            raise NonFinite(step, "evaluation return")
        self.sinks.evaluation(step, rets, s.ep_ret)
        return s._replace(evals=[*s.evals, (step, float(np.mean(rets)), float(np.std(rets)))])

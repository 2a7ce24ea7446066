"""One environment step: act, step the environment, learn (``pets.loop``'s step 1).

Each function takes the static ``Parts`` of the run and the ``LoopState`` before it and
returns the state after it (``_replace``); the replay buffer, the numpy generators and the
list of finished training episodes are updated in place. Randomness: the warm-up actions
and the base learner's minibatches come from ``LoopState.rng``; the ε coin and the chains'
minibatches from ``coin(s)`` (an agent's own generator, ``pets.agents.DeepAgent.own_rng``,
else ``rng``); actions and searches from ``LoopState.key``.
"""
from __future__ import annotations

from typing import NamedTuple, Optional

import jax
import numpy as np

from ..agents import ActInputs, DeepAgent
from ..explore import ExploreState
from ..mbpo import mix
from ..thompson import epsilon_at
from .state import LoopState

__all__ = ["Parts", "Episode", "NonFinite", "coin", "act", "env_step", "learn"]


class Parts(NamedTuple):
    """The static parts of one run's loop (built once by ``pets.train``).

    Attributes:
      cfg: the run's ``TrainConfig``.
      kind: its row of the deep-agent table.
      env: the training ``pets.envs.Env``.
      base: the base learner (a ``pets.learner.Learner``, from the row's factory).
      critics: the ``LangevinCritics`` or None (no PETS layer).
      actor: the ``ThompsonActor`` or None.
      model: the ``pets.mbpo.MBPO`` model side or None (model-free).
      rounds: a list that gets each model round's ``ModelRoundTiming``, or None.
    """

    cfg: object
    kind: DeepAgent
    env: object
    base: object
    critics: object
    actor: object
    model: object
    rounds: Optional[list]


class Episode(NamedTuple):
    """A finished training episode: the step it ended at, its return and its length."""

    step: int
    ret: float
    length: int


class NonFinite(Exception):
    """Training produced a non-finite ``what`` at environment step ``step``."""

    def __init__(self, step: int, what: str):
        super().__init__(f"non-finite {what} at step {step}")
        self.step, self.what = step, what


def coin(s: LoopState) -> np.random.Generator:
    """The generator of the ε coin and of the chains' minibatches."""
    return s.rng if s.pets_rng is None else s.pets_rng


def act(p: Parts, s: LoopState, t: int) -> tuple[LoopState, np.ndarray]:
    """The action (act_dim,) at step ``t``: uniform on the box during the warm-up, then the
    agent's acting rule (an ε action counts in ``n_ts``)."""
    if t < p.cfg.learning_starts:
        return s, s.rng.uniform(-1.0, 1.0, p.env.act_dim).astype(np.float32)
    key, k_act = jax.random.split(s.key)
    dynamics = None if s.model is None else s.model.dynamics
    if p.kind.episodic:  # pets.explore's per-episode state: fresh at every episode start
        if s.explore is None:
            s = s._replace(explore=ExploreState.fresh(p.env.act_dim))
        elif s.ep_len == 0:
            s.explore.reset()
    action, explored = p.kind.act(k_act, ActInputs(
        p.base, p.actor, s.learner_state, s.ens_state, dynamics, s.obs, coin(s),
        epsilon_at(p.cfg.thompson, t), p.env.act_dim, p.cfg, s.explore))
    action = np.asarray(action)
    if not np.all(np.isfinite(action)):
        raise NonFinite(t, "action (the policy's or a chain's parameters)")
    return s._replace(key=key, n_ts=s.n_ts + explored), action


def env_step(p: Parts, s: LoopState, t: int,
             action: np.ndarray) -> tuple[LoopState, Optional[Episode]]:
    """Step the environment and store ``(x, a, r, x', terminated)``; a truncation resets
    but is not stored (it does not change the target). Returns the episode that ended."""
    next_obs, reward, term, trunc = p.env.step(action)
    s.buffer.add(s.obs, action, reward, next_obs, term)
    s = s._replace(obs=next_obs, ep_ret=s.ep_ret + reward, ep_len=s.ep_len + 1)
    if not (term or trunc):
        return s, None
    if not np.isfinite(s.ep_ret):
        raise NonFinite(t + 1, "training episode return")
    s.ep_returns.append((t + 1, s.ep_ret))     # one per episode: grown in place
    return (s._replace(obs=p.env.reset(), ep_ret=0.0, ep_len=0),
            Episode(t + 1, s.ep_ret, s.ep_len))


def _sample(p: Parts, gen: np.random.Generator, s: LoopState, num_batches: int,
            batch_size: int):
    """Minibatches for the base learner and the chains: MBPO's real/model mix, or the
    replay buffer."""
    if p.kind.model_round:
        return mix(p.cfg.mbpo, gen, s.buffer, s.model.buffer, num_batches, batch_size)
    return s.buffer.sample(gen, num_batches, batch_size)


def learn(p: Parts, s: LoopState, t: int) -> tuple[LoopState, Optional[dict]]:
    """Once the buffer holds ``learning_starts`` transitions: the model round when one is
    due, one update of the base learner (its ``gradient_steps`` minibatches of its
    ``batch_size``; a learner that ``uses_model`` also gets the model, POMP's loss) and of
    the Langevin chains. Returns the metrics (None: no update)."""
    cfg, kind = p.cfg, p.kind
    if len(s.buffer) < cfg.learning_starts:
        return s, None
    if kind.model_round and (t + 1 - cfg.learning_starts) % cfg.mbpo.model_train_freq == 0:
        s = s._replace(model=p.model.round(s.model, s.learner_state, s.buffer, t + 1, p.rounds)[0])
    aux = (s.model.dynamics,) if p.base.uses_model else ()
    batches = _sample(p, s.rng, s, p.base.gradient_steps, p.base.batch_size)
    learner_state, metrics = p.base.update_donated(s.learner_state, batches, *aux)
    ens_state = s.ens_state
    if kind.chains:
        burn_in, k = cfg.langevin.burn_in, cfg.langevin.chains
        batches = _sample(p, coin(s), s, burn_in * k, p.base.batch_size)
        batches = jax.tree.map(lambda x: x.reshape((burn_in, k) + x.shape[1:]), batches)
        ens_state, lm = p.critics.update_donated(ens_state, learner_state, batches)
        metrics = {**metrics, **lm}
    if kind.model_round and s.model.metrics:  # the last round's, checkpointed with it
        metrics = {**metrics, **s.model.metrics}
    return s._replace(learner_state=learner_state, ens_state=ens_state), metrics

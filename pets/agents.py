"""The deep-agent table: one row per agent, saying how it acts, learns and is identified.

``DEEP_AGENTS[name]`` is a ``DeepAgent``; the environment loop (``pets.train``,
``pets.loop``), the run identity (``pets.config.run_id_of``), the paper presets
(``pets.config.paper_preset``), Figure 4's rollouts (``pets.diversity``) and the figures'
curve names (``paper_figures.pets_learning_curves.label_of``) read its fields and never
compare an agent's or a learner's name. A new agent is one row here plus its module: its
base learner (a ``pets.learner.Learner`` and its factory) or an acting rule below.

Acting rules (after the random warm-up) take the step's JAX key and an ``ActInputs`` and
return ``(action (m,), whether it was an ε action)``. The ε coin is ``coin.random() < ε``,
drawn only by the rules that have one, from the generator the loop passes: the agent's own
(``own_rng``) or the run's numpy generator.
"""
from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import jax
import numpy as np

from lab.validation import ConfigError
from . import explore, hyperparameters, pomp, sac
from .learner import LearnerFactory

__all__ = ["ActInputs", "DeepAgent", "DEEP_AGENTS", "AGENTS", "agent_row", "policy_sample",
           "thompson_or_policy", "plan", "thompson_or_plan", "uniform_or_policy",
           "EPSILON_FIELDS"]


class ActInputs(NamedTuple):
    """What an acting rule sees at one step.

    Attributes:
      base: the base learner (a ``pets.learner.Learner``).
      actor: the ``pets.thompson.ThompsonActor``, or None without the PETS layer.
      learner_state: the base learner's state.
      ens_state: the Langevin ensemble's state, or None.
      dynamics: the model's DynamicsState (agents with a model round), or None.
      obs: the observation (obs_dim,).
      coin: the generator of the ε coin (and of the ε-uniform action).
      epsilon: ε at this step (``pets.thompson.epsilon_at``).
      act_dim: the action box's dimension m.
      config: the run's ``TrainConfig`` (the rules of ``pets.explore`` read theirs).
      explore: the run's ``pets.explore.ExploreState`` (rows with ``episodic``), or None.
    """

    base: object
    actor: object
    learner_state: object
    ens_state: object
    dynamics: object
    obs: np.ndarray
    coin: np.random.Generator
    epsilon: float
    act_dim: int
    config: object = None
    explore: object = None


def policy_sample(key, s: ActInputs):
    """SAC / MBPO: a sample of the policy (no coin)."""
    return s.base.sample_action(s.learner_state.actor_params, s.obs, key), False


def thompson_or_policy(key, s: ActInputs):
    """PETS-SAC / PETS-MBPO: with probability ε the Thompson action (one chain maximised
    from policy samples), otherwise a policy sample; both from the same key."""
    if s.coin.random() < s.epsilon:
        return s.actor.act(key, s.learner_state, s.ens_state, s.obs)[0], True
    return policy_sample(key, s)


def plan(key, s: ActInputs):
    """POMP: D3P's action (no coin); the key is split as ``thompson_or_plan`` splits it."""
    k_plan, _ = jax.random.split(key)
    return s.base.plan(k_plan, s.learner_state, s.dynamics, s.obs, False)[0], False


def thompson_or_plan(key, s: ActInputs):
    """PETS-POMP: D3P's action, and with probability ε the Thompson action instead, with
    D3P's action as one more start of its search."""
    k_plan, k_ts = jax.random.split(key)
    action, _ = s.base.plan(k_plan, s.learner_state, s.dynamics, s.obs, False)
    if s.coin.random() < s.epsilon:
        return s.actor.act(k_ts, s.learner_state, s.ens_state, s.obs, action)[0], True
    return action, False


def uniform_or_policy(key, s: ActInputs):
    """eps-sac: with probability ε a uniform action on the box (from the coin's generator),
    otherwise a policy sample: the control that separates Thompson actions from extra
    randomness."""
    if s.coin.random() < s.epsilon:
        return s.coin.uniform(-1.0, 1.0, s.act_dim).astype(np.float32), True
    return policy_sample(key, s)


# The ThompsonConfig fields an ε-uniform agent reads (its run id holds only these).
EPSILON_FIELDS = ("epsilon", "epsilon_decay_until")


class DeepAgent(NamedTuple):
    """One row of the deep-agent table.

    Attributes:
      act: its acting rule after the warm-up (``policy_sample``, ``thompson_or_policy``,
        ``plan``, ``thompson_or_plan``, ``uniform_or_policy``).
      learner: its base learner's factory (``pets.learner.LearnerFactory``):
        ``pets.sac.make`` (the soft actor-critic update on minibatches) or
        ``pets.pomp.make`` (SAC with the policy loss through the model, D3P-planned
        actions and evaluations).
      chains: the PETS layer: a Langevin critic ensemble updated every learning step, and
        a Thompson actor.
      model_round: MBPO's model side: a refit and model rollouts every
        ``model_train_freq`` steps, minibatches mixing real and model transitions.
      epsilon: it takes ε actions: reads ``thompson``'s ε schedule and logs ε and the count
        of ε actions (``thompson_actions``).
      own_rng: its ε coin (and chain minibatches, uniform actions) comes from a generator of
        its own (``pets.train._pets_rng``), so that with ε = 0 it is its base agent bit for
        bit.
      configs: the sub-configs of ``TrainConfig`` that enter its run id.
      label: its curve's name in the figures (``paper_figures.pets_learning_curves``); with
        chains, the action search, n and burn-in follow it in parentheses.
      paper: its ``preset = "paper"`` values, ``preset(env) -> (overrides, sources)``
        (``pets.hyperparameters``), or None: it has none, and asking for them is refused.
      thompson_fields: the ``thompson`` fields that enter its run id (None: all of them).
      search_labels: the paper's names of the agent by action search, where they differ
        from ``label`` (PETS-POMP: GB- with Adam, GF- with DBAS).
      explore_fields: the ``explore`` fields (``pets.explore.ExploreConfig``) that enter its
        run id and that it reads (None: all of them).
      episodic: its rule keeps a per-episode ``pets.explore.ExploreState`` (reset at every
        episode start, checkpointed with the loop).
    """

    act: Callable
    learner: LearnerFactory
    chains: bool
    model_round: bool
    epsilon: bool
    own_rng: bool
    configs: tuple[str, ...]
    label: str
    paper: Optional[Callable[[str], tuple[dict, dict]]] = None
    thompson_fields: Optional[tuple[str, ...]] = None
    search_labels: Optional[dict[str, str]] = None
    explore_fields: Optional[tuple[str, ...]] = None
    episodic: bool = False


_PETS = ("langevin", "thompson")
_MODEL = ("mbpo", "dynamics")

DEEP_AGENTS: dict[str, DeepAgent] = {
    "sac": DeepAgent(act=policy_sample, learner=sac.make, chains=False, model_round=False,
                     epsilon=False, own_rng=False, configs=("sac",), label="SAC",
                     paper=hyperparameters.none),
    "pets-sac": DeepAgent(act=thompson_or_policy, learner=sac.make, chains=True,
                          model_round=False, epsilon=True, own_rng=False,
                          configs=("sac",) + _PETS, label="PETS-SAC",
                          paper=hyperparameters.pets_sac),
    "mbpo": DeepAgent(act=policy_sample, learner=sac.make, chains=False, model_round=True,
                      epsilon=False, own_rng=False, configs=("sac",) + _MODEL, label="MBPO",
                      paper=hyperparameters.mbpo),
    "pets-mbpo": DeepAgent(act=thompson_or_policy, learner=sac.make, chains=True,
                           model_round=True, epsilon=True, own_rng=False,
                           configs=("sac",) + _PETS + _MODEL, label="PETS-MBPO",
                           paper=hyperparameters.pets_mbpo),
    "pomp": DeepAgent(act=plan, learner=pomp.make, chains=False, model_round=True,
                      epsilon=False, own_rng=False, configs=("sac",) + _MODEL + ("pomp",),
                      label="POMP", paper=hyperparameters.pomp),
    "pets-pomp": DeepAgent(act=thompson_or_plan, learner=pomp.make, chains=True,
                           model_round=True, epsilon=True, own_rng=True,
                           configs=("sac",) + _PETS + _MODEL + ("pomp",), label="PETS-POMP",
                           paper=hyperparameters.pets_pomp,
                           search_labels={"adam": "GB-PETS-POMP", "dbas": "GF-PETS-POMP"}),
    "eps-sac": DeepAgent(act=uniform_or_policy, learner=sac.make, chains=False,
                         model_round=False, epsilon=True, own_rng=True,
                         configs=("sac", "thompson"), label="eps-uniform SAC",
                         paper=hyperparameters.epsilon_only, thompson_fields=EPSILON_FIELDS),
    # Temporally correlated exploration (pets.explore): the positive control, the held-action
    # control and the one-chain-per-episode ablation (not the paper's PETS-SAC).
    "sac-ou": DeepAgent(act=explore.ou_policy, learner=sac.make, chains=False,
                        model_round=False, epsilon=False, own_rng=True,
                        configs=("sac", "explore"), label="SAC + OU noise",
                        paper=hyperparameters.none, explore_fields=explore.OU_FIELDS, episodic=True),
    "eps-sac-hold": DeepAgent(act=explore.held_uniform_or_policy, learner=sac.make,
                              chains=False, model_round=False, epsilon=True, own_rng=True,
                              configs=("sac", "thompson", "explore"),
                              label="held eps-uniform SAC", paper=hyperparameters.epsilon_only,
                              thompson_fields=EPSILON_FIELDS,
                              explore_fields=explore.HOLD_FIELDS, episodic=True),
    "pets-sac-episode": DeepAgent(act=explore.committed_thompson_or_policy, learner=sac.make,
                                  chains=True, model_round=False, epsilon=True, own_rng=True,
                                  configs=("sac",) + _PETS,
                                  label="PETS-SAC, one chain per episode (not the paper's)",
                                  paper=hyperparameters.pets_sac, episodic=True),
}
AGENTS = tuple(DEEP_AGENTS)
"""The agents at import (``DEEP_AGENTS`` itself is what validation reads)."""


def agent_row(agent: str) -> DeepAgent:
    """The row of ``agent``; a one-line ConfigError naming the agents for any other name."""
    row = DEEP_AGENTS.get(agent)
    if row is None:
        raise ConfigError(f"unknown deep agent {agent!r} (agents: {', '.join(DEEP_AGENTS)})")
    return row

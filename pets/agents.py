"""The deep-agent table: one row per agent, saying how it acts, learns and is identified.

``DEEP_AGENTS[name]`` is a ``DeepAgent``; the environment loop (``pets.train``,
``pets.loop``), the run identity (``pets.config.run_id_of``), the paper presets
(``pets.presets``) and Figure 4's rollouts (``pets.diversity``) read its fields and never
branch on an agent's name. A new agent is one row here plus its module (its base learner,
or an acting rule below).

Acting rules (after the random warm-up) take the step's JAX key and an ``ActInputs`` and
return ``(action (m,), whether it was an ε action)``. The ε coin is ``coin.random() < ε``,
drawn only by the rules that have one, from the generator the loop passes: the agent's own
(``own_rng``) or the run's numpy generator.
"""
from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import jax
import numpy as np

__all__ = ["ActInputs", "DeepAgent", "DEEP_AGENTS", "AGENTS", "policy_sample",
           "thompson_or_policy", "plan", "thompson_or_plan", "uniform_or_policy",
           "EPSILON_FIELDS"]


class ActInputs(NamedTuple):
    """What an acting rule sees at one step.

    Attributes:
      base: the base learner (``pets.sac.SAC`` or ``pets.pomp.POMPAgent``).
      actor: the ``pets.thompson.ThompsonActor``, or None without the PETS layer.
      sac_state: the base learner's TrainState.
      ens_state: the Langevin ensemble's state, or None.
      dynamics: the model's DynamicsState (planning agents), or None.
      obs: the observation (obs_dim,).
      coin: the generator of the ε coin (and of the ε-uniform action).
      epsilon: ε at this step (``pets.thompson.epsilon_at``).
      act_dim: the action box's dimension m.
    """

    base: object
    actor: object
    sac_state: object
    ens_state: object
    dynamics: object
    obs: np.ndarray
    coin: np.random.Generator
    epsilon: float
    act_dim: int


def policy_sample(key, s: ActInputs):
    """SAC / MBPO: a sample of the policy (no coin)."""
    return s.base.sample_action(s.sac_state.actor_params, s.obs, key), False


def thompson_or_policy(key, s: ActInputs):
    """PETS-SAC / PETS-MBPO: with probability ε the Thompson action (one chain maximised
    from policy samples), otherwise a policy sample; both from the same key."""
    if s.coin.random() < s.epsilon:
        return s.actor.act(key, s.sac_state, s.ens_state, s.obs)[0], True
    return policy_sample(key, s)


def plan(key, s: ActInputs):
    """POMP: D3P's action (no coin); the key is split as ``thompson_or_plan`` splits it."""
    k_plan, _ = jax.random.split(key)
    return s.base.plan(k_plan, s.sac_state, s.dynamics, s.obs, False)[0], False


def thompson_or_plan(key, s: ActInputs):
    """PETS-POMP: D3P's action, and with probability ε the Thompson action instead, with
    D3P's action as one more start of its search."""
    k_plan, k_ts = jax.random.split(key)
    action, _ = s.base.plan(k_plan, s.sac_state, s.dynamics, s.obs, False)
    if s.coin.random() < s.epsilon:
        return s.actor.act(k_ts, s.sac_state, s.ens_state, s.obs, action)[0], True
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
      learner: its base learner and update: "sac" (``pets.sac.SAC``: the soft actor-critic
        update on minibatches) or "pomp" (``pets.pomp.POMPAgent``: the policy loss through
        the model, D3P-planned evaluations).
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
      thompson_fields: the ``thompson`` fields that enter its run id (None: all of them).
    """

    act: Callable
    learner: str
    chains: bool
    model_round: bool
    epsilon: bool
    own_rng: bool
    configs: tuple[str, ...]
    thompson_fields: Optional[tuple[str, ...]] = None


_PETS = ("langevin", "thompson")
_MODEL = ("mbpo", "dynamics")

DEEP_AGENTS: dict[str, DeepAgent] = {
    "sac": DeepAgent(act=policy_sample, learner="sac", chains=False, model_round=False,
                     epsilon=False, own_rng=False, configs=("sac",)),
    "pets-sac": DeepAgent(act=thompson_or_policy, learner="sac", chains=True,
                          model_round=False, epsilon=True, own_rng=False,
                          configs=("sac",) + _PETS),
    "mbpo": DeepAgent(act=policy_sample, learner="sac", chains=False, model_round=True,
                      epsilon=False, own_rng=False, configs=("sac",) + _MODEL),
    "pets-mbpo": DeepAgent(act=thompson_or_policy, learner="sac", chains=True,
                           model_round=True, epsilon=True, own_rng=False,
                           configs=("sac",) + _PETS + _MODEL),
    "pomp": DeepAgent(act=plan, learner="pomp", chains=False, model_round=True,
                      epsilon=False, own_rng=False, configs=("sac",) + _MODEL + ("pomp",)),
    "pets-pomp": DeepAgent(act=thompson_or_plan, learner="pomp", chains=True,
                           model_round=True, epsilon=True, own_rng=True,
                           configs=("sac",) + _PETS + _MODEL + ("pomp",)),
    "eps-sac": DeepAgent(act=uniform_or_policy, learner="sac", chains=False,
                         model_round=False, epsilon=True, own_rng=True,
                         configs=("sac", "thompson"), thompson_fields=EPSILON_FIELDS),
}
AGENTS = tuple(DEEP_AGENTS)

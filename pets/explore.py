"""Exploration processes that are correlated in time: the arms that separate "PETS-SAC explores
better" from "any temporally correlated noise explores better".

Three acting rules of the deep-agent table (``pets.agents.DEEP_AGENTS``), each SAC with the
same hyperparameters and one exploration process on top:

* ``ou_policy`` (``sac-ou``, the positive control): a policy sample plus Ornstein-Uhlenbeck
  noise, one step of unit length per environment step,
  ``x_t = x_{t-1} - θ x_{t-1} + σ ξ_t`` with ``ξ_t ~ N(0, I)`` and ``x = 0`` at every episode
  start, the action ``clip(a_π + x_t, -1, 1)`` (what Stable-Baselines3's ``action_noise`` does
  for SAC and TD3). Its stationary std is ``σ / sqrt(θ (2 - θ))``; its correlation time about
  ``1/θ`` steps. With σ = 0 it is SAC bit for bit.
* ``held_uniform_or_policy`` (``eps-sac-hold``): ε-uniform whose uniform action, once drawn,
  is held for ``hold`` = k steps (the drawing step and k - 1 more; a hold ends with the
  episode). The held steps draw no coin. With k = 1 it is ``eps-sac`` bit for bit; with
  k > 1 the fraction of ε steps is ε k / (1 + ε (k - 1)), not ε: the control for correlation
  in time alone.
* ``committed_thompson_or_policy`` (``pets-sac-episode``): PETS-SAC whose chain is drawn once
  per episode (uniformly, at its first acting step) and used for every Thompson action of
  that episode, in the spirit of RLSVI / PSRL (one posterior sample per episode). **Not the
  paper's algorithm**: §3.2 draws a chain for every action decision.

Their per-episode state (the OU noise, the held action and its remaining steps, the committed
chain) is an ``ExploreState`` in the loop state (``pets.loop.state.LoopState.explore``),
updated in place by the rules like the loop's numpy generators and checkpointed with them,
so a resumed run continues it exactly. All their randomness comes from the agent's own
generator (``DeepAgent.own_rng``), so SAC's streams are untouched.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from lab import validation as v

__all__ = ["ExploreConfig", "ExploreState", "ou_policy", "held_uniform_or_policy",
           "committed_thompson_or_policy", "OU_FIELDS", "HOLD_FIELDS"]


@dataclasses.dataclass(frozen=True)
class ExploreConfig:
    """Settings of the temporally correlated exploration processes (``pets.explore``).

    Attributes:
      ou_theta: θ, the OU noise's mean reversion per step, in (0, 1] (sac-ou; θ > 1 would
        overshoot zero every step).
      ou_sigma: σ, the OU noise's scale per step, >= 0 (sac-ou; 0: SAC itself).
      hold: k, the steps an ε-uniform action is held for, integer in [1, 999] (eps-sac-hold;
        1: eps-sac itself).
    """

    ou_theta: float = 0.15
    ou_sigma: float = 0.3
    hold: int = 1

    def __post_init__(self):
        c = "ExploreConfig"
        v.in_range(c, "ou_theta", self.ou_theta, 0.0, 1.0, lo_open=True,
                   why="(mean reversion per step)")
        v.in_range(c, "ou_sigma", self.ou_sigma, 0.0, float("inf"), hi_open=True,
                   shown="[0, inf)", why="(noise scale per step)")
        v.integer(c, "hold", self.hold, 1, 999)


# The ExploreConfig fields each rule reads (a run id holds only those).
OU_FIELDS = ("ou_theta", "ou_sigma")
HOLD_FIELDS = ("hold",)


@dataclasses.dataclass
class ExploreState:
    """The per-episode state of the rules above (mutable; reset at every episode start).

    Attributes:
      noise: (m,) the OU noise x_t.
      held: (m,) float32, the held uniform action.
      left: steps the held action is still to be repeated for.
      chain: the chain committed for this episode, or -1 (none drawn yet).
    """

    noise: np.ndarray
    held: np.ndarray
    left: int = 0
    chain: int = -1

    @classmethod
    def fresh(cls, act_dim: int) -> "ExploreState":
        return cls(np.zeros(act_dim), np.zeros(act_dim, np.float32))

    def reset(self) -> None:
        """An episode starts: no noise, no hold, no chain."""
        self.noise[:] = 0.0
        self.left, self.chain = 0, -1


def _policy(key, s):
    return s.base.sample_action(s.learner_state.actor_params, s.obs, key)


def ou_policy(key, s):
    """sac-ou: ``clip(a_π + x_t, -1, 1)``, x_t the OU noise (module docstring); no coin."""
    cfg = s.config.explore
    st = s.explore
    st.noise = st.noise - cfg.ou_theta * st.noise + cfg.ou_sigma * s.coin.standard_normal(
        s.act_dim)
    a = np.asarray(_policy(key, s), np.float64) + st.noise
    return np.clip(a, -1.0, 1.0).astype(np.float32), False


def held_uniform_or_policy(key, s):
    """eps-sac-hold: the held uniform action while a hold lasts; else with probability ε a
    new uniform action, held for the next k - 1 steps; else a policy sample. Every step of a
    hold counts as an ε action."""
    st = s.explore
    if st.left > 0:
        st.left -= 1
        return st.held.copy(), True
    if s.coin.random() < s.epsilon:
        st.held = s.coin.uniform(-1.0, 1.0, s.act_dim).astype(np.float32)
        st.left = s.config.explore.hold - 1
        return st.held.copy(), True
    return _policy(key, s), False


def committed_thompson_or_policy(key, s):
    """pets-sac-episode: with probability ε the Thompson action of the episode's chain
    (drawn uniformly at the episode's first acting step), otherwise a policy sample."""
    st = s.explore
    if st.chain < 0:
        st.chain = int(s.coin.integers(s.actor.critics.config.n_chains))
    if s.coin.random() < s.epsilon:
        return s.actor.act(key, s.learner_state, s.ens_state, s.obs, None, st.chain)[0], True
    return _policy(key, s), False

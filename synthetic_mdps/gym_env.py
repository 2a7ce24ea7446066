"""The synthetic linear MDPs as Gymnasium environments, so agents from any library can run on them.

    import gymnasium as gym
    import synthetic_mdps                                # registers one id per family
    env = gym.make("synthetic_mdps/pl-bump-v0", n_states=10, horizon=5, mdp_seed=3)
    obs, info = env.reset(seed=0)                        # obs: state index; info["h"] == 0
    obs, r, terminated, truncated, info = env.step(env.action_space.sample())

or, without any import, ``gym.make("synthetic_mdps.gym_env:synthetic_mdps/pl-bump-v0")``
(Gymnasium imports the module before the look-up). ``import synthetic_mdps`` imports this
module when Gymnasium is installed (Gymnasium 1.x has no plugin entry points, so the ids exist
only once something imports it); without Gymnasium the core package works as before and only
this module says what to install (``pip install gymnasium`` or the ``dev`` extra).

Ids: ``synthetic_mdps/<family>-v0`` for every family in ``synthetic_mdps.FAMILIES``. Keyword
arguments: the family's parameters (``lmclsvi mdp list``; unknown or out-of-range ones raise
``InvalidMDPError`` naming the parameter), ``mdp_seed`` (the instance, as ``sm.make``'s
``seed``; distinct from ``reset(seed=...)``, which seeds the transitions), ``observe_step``;
or ``mdp=`` an existing ``LinearMDP`` (then no family parameters).

The environment is the MDP exactly (DESIGN.md "Theory side"):

* observation: the state index ``x`` in ``Discrete(S)``. The MDP is non-stationary (theta_h,
  mu_h depend on h), so a Markov policy needs the step too: it is in ``info["h"]`` (0-based, the
  paper's h + 1: the step at which the returned observation is acted on, H after the last
  step). ``observe_step=True`` puts it in the observation instead, ``(h, x)`` in
  ``MultiDiscrete([H + 1, S])``, for agents that only see observations.
* action: ``Box(-1, 1, (m,), float64)``. Actions outside the box are refused (ValueError): the
  features, hence rewards and transitions, are only defined on it (clip in the agent).
* reward ``r_h(x, a) = phi(x, a)^T theta_h`` in [0, 1], observed through the MDP's
  ``reward_noise`` (``synthetic_mdps.noise``; a family parameter here too): the mean itself for
  "none" (the default), 1 with probability r else 0 for "bernoulli", r + N(0, SIGMA^2) for
  "gaussian:SIGMA";
* next state ``x' ~ P_h(. | x, a) = phi(x, a)^T mu_h``, drawn from the env's ``np_random``
  (seeded the Gymnasium way by ``reset(seed=...)``: same seed, same trajectories); the reward
  noise is drawn from it after the next state, so "none" draws nothing more;
* every episode starts in ``mdp.initial_state``, never terminates, and is truncated after H
  steps (``truncated=True`` at the H-th step; stepping again without ``reset`` is an error).

The expected return of a deterministic Markov policy ``pi(h, x)`` from ``reset`` is exactly
``sm.policy_values(mdp, table)[0, mdp.initial_state]``, and ``sm.policy_regret(mdp, pi)`` its
regret (tested against Monte-Carlo returns of this env, with a negative control).
"""

from __future__ import annotations

from importlib import metadata
from typing import Any

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as err:          # say what to install, not where the import failed
    raise ImportError("synthetic_mdps.gym_env needs gymnasium: pip install gymnasium "
                      "(or the project's dev extra)") from err

from .core import InvalidMDPError, LinearMDP
from . import registry
from .registry import make

ENV_VERSION = 0


def env_id(family: str) -> str:
    """The registered id of a family: ``synthetic_mdps/<family>-v0``."""
    return f"synthetic_mdps/{family}-v{ENV_VERSION}"


class LinearMDPEnv(gym.Env):
    """One synthetic linear MDP as a ``gymnasium.Env`` (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, family: str = "pl-bump", mdp_seed: int = 0, observe_step: bool = False,
                 mdp: LinearMDP | None = None, **params):
        if mdp is None:
            mdp = make(family, seed=mdp_seed, **params)
        elif params:
            raise InvalidMDPError(f"pass either mdp= or family parameters, not both "
                                  f"(got {', '.join(sorted(params))})")
        self.mdp = mdp
        self.observe_step = bool(observe_step)
        H, S, m = mdp.horizon, mdp.n_states, mdp.action_dim
        self.action_space = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float64)
        self.observation_space = (spaces.MultiDiscrete([H + 1, S]) if self.observe_step
                                  else spaces.Discrete(S))
        self._h: int | None = None          # None: reset not called, or the episode is over
        self._x = mdp.initial_state

    def _obs(self):
        if self.observe_step:
            return np.array([self._h if self._h is not None else self.mdp.horizon, self._x],
                            dtype=np.int64)
        return np.int64(self._x)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)            # seeds self.np_random (Gymnasium's convention)
        self._h, self._x = 0, self.mdp.initial_state
        return self._obs(), {"h": 0}

    def step(self, action):
        if self._h is None:
            raise RuntimeError("episode is over (or never started): call reset() first")
        m = self.mdp.action_dim
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (m,) or not np.all(np.isfinite(a)) or np.abs(a).max() > 1.0:
            raise ValueError(f"action must be a finite vector of shape ({m},) in [-1, 1]^{m}, "
                             f"got {np.asarray(action)!r}")
        h, x = self._h, self._x
        xs = np.array(x)
        reward = float(self.mdp.rewards(h, xs, a))                           # phi^T theta_h
        p_next = self.mdp.transition(h, xs, a)                               # phi^T mu_h: (S,)
        # Renormalised: it sums to 1 up to rounding, and choice() checks that strictly.
        self._x = int(self.np_random.choice(self.mdp.n_states, p=p_next / p_next.sum()))
        reward = self._observed(reward)
        truncated = h + 1 == self.mdp.horizon
        self._h = None if truncated else h + 1
        info = {"h": h + 1}
        return self._obs(), reward, False, truncated, info


    def policy_return(self, actions) -> float:
        """V^pi_1(x_1), exactly, of the deterministic Markov policy ``actions`` (H, S, m)
        (``policy_values``): what an agent library can score a policy by without importing
        this package."""
        from .planning import policy_values
        return float(policy_values(self.mdp, np.asarray(actions, dtype=np.float64))
                     [0, self.mdp.initial_state])

    def optimal_return(self) -> float:
        """V*_1(x_1), from the certified planner (``optimal_values``)."""
        from .planning import optimal_values
        return float(optimal_values(self.mdp).V[0, self.mdp.initial_state])

    def _observed(self, reward: float) -> float:
        """The reward the agent sees: the mean through the MDP's ``reward_noise``."""
        noise = self.mdp.reward_noise
        if noise.kind == "bernoulli":
            return float(self.np_random.random() < reward)
        if noise.kind == "gaussian":
            return reward + noise.sigma * float(self.np_random.standard_normal())
        return reward


def _family_names() -> tuple[str, ...]:
    """Every family's name, without loading the plugins when they are not loaded yet (this
    module is imported by ``import synthetic_mdps``, and plugins load on first look-up): the
    built-ins and the names of the entry points. A plugin that then fails to load keeps its id;
    ``gym.make`` of it raises ``make``'s one-line error."""
    if registry._ENTRIES is not None:
        return registry.families()
    points = metadata.entry_points(group=registry.ENTRY_POINT_GROUP)
    return (*registry.BUILTIN_NAMES,
            *sorted({p.name for p in points} - set(registry.BUILTIN_NAMES)))


def register_envs() -> tuple[str, ...]:
    """Register ``synthetic_mdps/<family>-v0`` for every family (idempotent); the ids.

    ``sm.register_family`` calls it again, so a family added later gets its id too."""
    ids = []
    for family in _family_names():
        ids.append(env_id(family))
        if ids[-1] not in gym.registry:
            gym.register(id=ids[-1], entry_point=f"{__name__}:LinearMDPEnv",
                         kwargs={"family": family})
    return tuple(ids)


ENV_IDS: tuple[str, ...] = register_envs()

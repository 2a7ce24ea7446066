"""Gymnasium environments for the deep side (MuJoCo v5 and two exploration tasks), with exact
save / restore.

Every environment is seen by the agents through one interface, ``Env``:

* actions live in the box ``[-1, 1]^m`` (the tanh policy's range) and are mapped affinely to
  the MuJoCo actuator box (Humanoid's is ``[-0.4, 0.4]``); observations are float32 ``(d,)``;
* ``step`` returns ``(obs, reward, terminated, truncated)`` kept apart: a termination (the
  robot fell) stops bootstrapping, a truncation (the 1000-step time limit) does not;
* seeds come from ``np.random.SeedSequence`` children, never from global state;
* ``get_state`` / ``set_state`` capture the whole simulator (MuJoCo's integration state,
  warm-start included, the time-limit counter and the reset RNG), so that a checkpointed run
  resumed mid-episode continues bit-for-bit as the uninterrupted one.

``ENVS`` lists the names. The ``*Truncated-v5`` variants are the truncated observations that
model-based papers (MBPO, POMP) use: Ant without contact forces (27 dims) and Humanoid with
only positions and velocities (45 dims).

Two tasks where exploration decides the outcome (the ``exploration`` study):

* ``MountainCarContinuous-v0`` (Gymnasium classic control, 999 steps): +100 on reaching the
  flag at x >= 0.45, minus 0.1 a² per step. An agent that never reaches the flag learns that
  standing still (return ≈ 0) beats pushing (return < 0), and stops exploring; a return above
  90 is the task's own "solved" line.
* ``SparseReacher-v5``: MuJoCo Reacher (50 steps) with the shaped reward replaced by a sparse
  one, 1 for every step the fingertip is within ``sparse_threshold`` of the target (default
  0.05; allowed (0, 0.2]), 0 otherwise, and no control cost. The target is drawn in a disk of
  radius 0.2 around the base each episode, so the agent must learn to reach from the reward of
  the few steps a random arm spends near it.

One task where the regret is known exactly (``physics = "synthetic"``):

* ``LinearMDPTestbed-v0``: the theory side's RL test bed (``lmclsvi.presets_rl``: pl-rotated,
  instance 0, H = 5, S = 11, m = 1) through its Gymnasium id, with its Bernoulli rewards. The
  agent observes the step and the state one-hot, ``(H + 1) + S`` floats; the episode's end
  (after H steps) is a termination, not a truncation, since the step is observed and nothing
  follows. ``Env.exact_return`` gives the exact expected return of a deterministic policy
  (``synthetic_mdps.policy_values``), so evaluations score a policy by its exact regret
  ``Env.optimal_return - Env.exact_return`` instead of by sampled episodes.
"""
from __future__ import annotations

import copy
from typing import Any, Callable, NamedTuple, Optional

import numpy as np

__all__ = ["ENVS", "EnvSpec", "Sparse", "Env", "env_spec", "seed_int",
           "sparse_threshold", "engine_power", "POWER_STANDARD", "POWER_HIGH"]

POWER_STANDARD = 0.0015   # Gymnasium's MountainCarContinuous engine power
POWER_HIGH = 0.003        # the largest allowed: twice the standard (easier than it)


class Sparse(NamedTuple):
    """A sparse reward on a distance: 1 while ``distance(info) < threshold``, else 0.

    Attributes:
      default: the threshold when none is given.
      high: the largest allowed threshold (the range is (0, high]).
      distance: ``info -> float``, the distance the threshold applies to.
    """

    default: float
    high: float
    distance: Callable[[dict], float]


class EnvSpec(NamedTuple):
    """How to build one named environment.

    Attributes:
      gym_id: Gymnasium id passed to ``gymnasium.make``.
      kwargs: keyword arguments of the constructor.
      physics: "mujoco" (state saved through ``mj_getState``), "classic" (a classic-control
        environment whose whole state is the array ``unwrapped.state``) or "synthetic" (a
        ``synthetic_mdps`` linear MDP: its state is the step and the state index).
      sparse: None, or the ``Sparse`` reward that replaces the environment's own.
    """

    gym_id: str
    kwargs: dict
    physics: str = "mujoco"
    sparse: Optional[Sparse] = None


_HUMANOID_TRUNCATED = dict(include_cinert_in_observation=False,
                           include_cvel_in_observation=False,
                           include_qfrc_actuator_in_observation=False,
                           include_cfrc_ext_in_observation=False)

ENVS: dict[str, EnvSpec] = {
    "InvertedPendulum-v5": EnvSpec("InvertedPendulum-v5", {}),
    # Not in the paper: a second short task for the reduced Figure 2.
    "InvertedDoublePendulum-v5": EnvSpec("InvertedDoublePendulum-v5", {}),
    "Hopper-v5": EnvSpec("Hopper-v5", {}),
    "HalfCheetah-v5": EnvSpec("HalfCheetah-v5", {}),
    "Walker2d-v5": EnvSpec("Walker2d-v5", {}),
    "Ant-v5": EnvSpec("Ant-v5", {}),
    "Humanoid-v5": EnvSpec("Humanoid-v5", {}),
    # Model-based papers' observation spaces (REFERENCES.md, POMP section).
    "AntTruncated-v5": EnvSpec("Ant-v5", {"include_cfrc_ext_in_observation": False}),
    "HumanoidTruncated-v5": EnvSpec("Humanoid-v5", _HUMANOID_TRUNCATED),
    # Exploration tasks (module docstring).
    "MountainCarContinuous-v0": EnvSpec("MountainCarContinuous-v0", {}, physics="classic"),
    # Reacher's info["reward_dist"] is minus the fingertip-target distance.
    "SparseReacher-v5": EnvSpec("Reacher-v5", {}, sparse=Sparse(
        0.05, 0.2, lambda info: -float(info["reward_dist"]))),
    # The theory side's RL test bed (module docstring).
    # The module-id form: Gymnasium imports synthetic_mdps.gym_env (which registers the ids),
    # so the deep side reaches the theory side's MDPs through Gymnasium only.
    "LinearMDPTestbed-v0": EnvSpec("synthetic_mdps.gym_env:synthetic_mdps/pl-rotated-v0",
                                   {"mdp_seed": 0, "reward_noise": "bernoulli",
                                    "observe_step": True}, physics="synthetic"),
}


def env_spec(name: str) -> EnvSpec:
    """The spec of a named environment; ValueError (one line) for an unknown name."""
    if name not in ENVS:
        raise ValueError(f"env must be one of {', '.join(ENVS)}, got {name!r}")
    return ENVS[name]


def sparse_threshold(name: str, threshold: Optional[float]) -> Optional[float]:
    """The sparse-reward threshold a run of env ``name`` uses: None for a dense env, the env's
    default for ``threshold=None``; ConfigError (one line) for a threshold out of range or
    given to a dense env."""
    from lab import validation as v

    spec = env_spec(name)
    if spec.sparse is None:
        if threshold is not None:
            sparse = ", ".join(n for n, s in ENVS.items() if s.sparse is not None)
            raise v.ConfigError(f"TrainConfig.sparse_threshold applies only to the sparse-reward "
                                f"envs ({sparse}); {name} has its own reward, got {threshold!r}")
        return None
    if threshold is None:
        return spec.sparse.default
    v.in_range("TrainConfig", "sparse_threshold", threshold, 0.0, spec.sparse.high,
               lo_open=True, why="(the distance the reward is given within)")
    return float(threshold)


def engine_power(name: str, power: Optional[float]) -> Optional[float]:
    """The engine power a run of env ``name`` uses: None for an env without the knob or for
    ``power=None`` (the env's own); ConfigError (one line) for a power out of (0, 0.003] or
    given to an env that has no engine power."""
    from lab import validation as v

    if env_spec(name).gym_id != "MountainCarContinuous-v0":
        if power is not None:
            raise v.ConfigError(f"TrainConfig.power applies only to MountainCarContinuous-v0 "
                                f"(its engine power); {name} has none, got {power!r}")
        return None
    if power is None:
        return None
    v.in_range("TrainConfig", "power", power, 0.0, POWER_HIGH, lo_open=True,
               why=f"(the engine power; {POWER_STANDARD} is the standard, lower is harder)")
    return float(power)


def seed_int(seq: np.random.SeedSequence) -> int:
    """A 32-bit integer seed drawn from a SeedSequence (Gymnasium takes ints)."""
    return int(seq.generate_state(1, dtype=np.uint32)[0])


class Env:
    """One Gymnasium MuJoCo environment behind a small, exact interface.

    Args:
      name: a key of ``ENVS``.
      seed: a SeedSequence (or int, wrapped in one); its children seed resets and nothing
        else: the agent draws its own actions.
      threshold: the sparse reward's threshold (``sparse_threshold``; None: the default).
      power: MountainCarContinuous's engine power (``engine_power``; None: the standard).
    """

    def __init__(self, name: str, seed: np.random.SeedSequence | int,
                 threshold: Optional[float] = None, power: Optional[float] = None):
        import gymnasium as gym  # deferred: the theory side never needs MuJoCo

        spec = env_spec(name)
        self.name = name
        self._spec = spec
        self.threshold = sparse_threshold(name, threshold)
        self._env = gym.make(spec.gym_id, **spec.kwargs)
        self.power = engine_power(name, power)
        if self.power is not None:
            self._env.unwrapped.power = self.power
        space = self._env.action_space
        self._low = np.asarray(space.low, dtype=np.float64)
        self._high = np.asarray(space.high, dtype=np.float64)
        self.act_dim = int(np.prod(space.shape))
        if spec.physics == "synthetic":
            self.mdp = self._env.unwrapped.mdp
            self.obs_dim = self.mdp.horizon + 1 + self.mdp.n_states
            self.max_episode_steps = self.mdp.horizon
        else:
            self.mdp = None
            self.obs_dim = int(np.prod(self._env.observation_space.shape))
            self.max_episode_steps = int(self._env.spec.max_episode_steps)
        if not isinstance(seed, np.random.SeedSequence):
            seed = np.random.SeedSequence(seed)
        self._seed_seq = seed
        self._first_reset = True

    # -- stepping ------------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        """Start an episode; the first reset seeds the environment's RNG from the seed."""
        if self._first_reset:
            obs, _ = self._env.reset(seed=seed_int(self._seed_seq))
            self._first_reset = False
        else:  # later resets continue the environment's own RNG stream
            obs, _ = self._env.reset()
        return self._observation(obs)

    def _observation(self, obs) -> np.ndarray:
        """float32 (obs_dim,): the env's own, or a synthetic MDP's (h, x) one-hot."""
        if self._spec.physics != "synthetic":
            return np.asarray(obs, dtype=np.float32)
        return self.encode(int(obs[0]), int(obs[1]))

    def encode(self, h: int, x: int) -> np.ndarray:
        """A synthetic MDP's observation of state ``x`` at step ``h`` (0-based; H after the
        last step): one-hot h (H + 1) then one-hot x (S), float32."""
        out = np.zeros(self.obs_dim, dtype=np.float32)
        out[h] = 1.0
        out[self.mdp.horizon + 1 + x] = 1.0
        return out

    def step(self, action) -> tuple[np.ndarray, float, bool, bool]:
        """Apply an action in ``[-1, 1]^m``.

        Returns:
          (obs (d,) float32, reward, terminated, truncated).
        """
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        # Affine map of the tanh box onto the actuator box.
        a = self._low + 0.5 * (a + 1.0) * (self._high - self._low)
        obs, reward, terminated, truncated, info = self._env.step(a)
        if self._spec.sparse is not None:
            reward = 1.0 if self._spec.sparse.distance(info) < self.threshold else 0.0
        if self._spec.physics == "synthetic":      # the step is observed: the end is terminal
            terminated, truncated = terminated or truncated, False
        return self._observation(obs), float(reward), bool(terminated), bool(truncated)

    # -- exact evaluation (synthetic envs) -------------------------------------------------

    def exact_return(self, act: Callable[[np.ndarray], np.ndarray]) -> float:
        """V^pi_1(x_1), exactly, of the deterministic Markov policy pi(h, x) = act(obs), obs the
        encoded (h, x) (actions clipped to the box, as ``step`` does); synthetic envs only."""
        mdp = self.mdp
        table = np.array([[np.clip(np.asarray(act(self.encode(h, x)), dtype=np.float64)
                                   .reshape(mdp.action_dim), -1.0, 1.0)
                           for x in range(mdp.n_states)] for h in range(mdp.horizon)])
        return self._env.unwrapped.policy_return(table)

    @property
    def optimal_return(self) -> float:
        """V*_1(x_1) of a synthetic env's MDP (its certified planner)."""
        return self._env.unwrapped.optimal_return()

    # -- exact save / restore --------------------------------------------------------------

    def _mujoco(self):
        base = self._env.unwrapped
        return base.model, base.data

    def get_state(self) -> dict[str, Any]:
        """Everything that determines the future of this environment (picklable)."""
        if self._spec.physics == "synthetic":
            base = self._env.unwrapped
            phys = np.array([-1 if base._h is None else base._h, base._x])
        elif self._spec.physics == "classic":
            state = self._env.unwrapped.state
            phys = None if state is None else np.array(state, copy=True)
        else:
            import mujoco

            model, data = self._mujoco()
            spec = mujoco.mjtState.mjSTATE_INTEGRATION  # physics + warm start: exact
            phys = np.empty(mujoco.mj_stateSize(model, spec), dtype=np.float64)
            mujoco.mj_getState(model, data, phys, spec)
        synthetic = self._spec.physics == "synthetic"
        return {
            "physics": phys,
            "elapsed_steps": None if synthetic else self._time_limit()._elapsed_steps,
            "np_random": copy.deepcopy(self._env.unwrapped.np_random.bit_generator.state),
            "first_reset": self._first_reset,
            "power": self.power,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a ``get_state`` snapshot (the same environment name)."""
        if self._first_reset:  # gymnasium refuses to step before the first reset
            self._env.reset(seed=0)
        if self._spec.physics == "synthetic":
            h, x = (int(v) for v in state["physics"])
            self._env.unwrapped._h, self._env.unwrapped._x = (None if h < 0 else h), x
        elif self._spec.physics == "classic":
            phys = state["physics"]
            self._env.unwrapped.state = None if phys is None else np.array(phys, copy=True)
        else:
            import mujoco

            model, data = self._mujoco()
            mujoco.mj_setState(model, data, np.asarray(state["physics"], dtype=np.float64),
                               mujoco.mjtState.mjSTATE_INTEGRATION)
            # Derived quantities (positions, contact forces) are recomputed from the state;
            # the next mj_step recomputes them anyway, this makes observations read now
            # consistent.
            mujoco.mj_forward(model, data)
        if self._spec.physics != "synthetic":
            self._time_limit()._elapsed_steps = state["elapsed_steps"]
        self._env.unwrapped.np_random.bit_generator.state = copy.deepcopy(state["np_random"])
        self._first_reset = state["first_reset"]
        if self._spec.gym_id == "MountainCarContinuous-v0":  # the engine power is state too
            self.power = state.get("power")       # snapshots before the knob: the standard
            self._env.unwrapped.power = POWER_STANDARD if self.power is None else self.power

    def _time_limit(self):
        import gymnasium as gym

        env = self._env
        while not isinstance(env, gym.wrappers.TimeLimit):
            env = env.env
        return env

    def body_height(self) -> float:
        """z coordinate of the root body (Hopper's torso height, for Figure 4)."""
        _, data = self._mujoco()
        return float(data.qpos[1])

    def close(self) -> None:
        self._env.close()

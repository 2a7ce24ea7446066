"""Termination functions of the MuJoCo v5 tasks, on observations (for model rollouts).

A model rollout must stop where the real environment would: ``terminated(env, next_obs)``
gives, for a batch ``(..., d)`` of *observations* (default v5 observation spaces, current
x / y positions excluded), the environment's own ``terminated`` flag. Each rule is written
from the environment's source (Gymnasium 1.x ``*_v5.py``, default arguments):

* Hopper: healthy iff ``0.7 < z``, ``-0.2 < angle < 0.2`` and every entry of
  ``state_vector()[2:]`` in ``(-100, 100)``; ``z = obs[0]``, ``angle = obs[1]``,
  ``obs[1:6] = qpos[2:]``. The velocity part of that vector is observed clipped to ±10, so
  only its position part (``obs[1:6]``) can be checked; a real velocity beyond ±100 (never
  seen in practice) is the one case the observation cannot reveal.
* Walker2d: healthy iff ``0.8 < z < 2.0`` and ``-1 < angle < 1`` (``obs[0]``, ``obs[1]``).
* Ant: healthy iff the state is finite and ``0.2 <= z <= 1.0`` (closed), ``z = obs[0]``.
* Humanoid: healthy iff ``1.0 < z < 2.0``, ``z = obs[0]``.
* InvertedPendulum: terminated iff the observation is not finite or ``|obs[1]| > 0.2``.
* InvertedDoublePendulum: terminated iff the tip height ``y <= 1``, with
  ``y = 0.6 cos θ1 + 0.6 cos(θ1 + θ2)`` (two 0.6 poles from the cart's hinge; ``obs[1:3]`` =
  sin θ, ``obs[3:5]`` = cos θ). The environment reads ``y`` from MuJoCo's site position in
  float64, this rule runs on float32 observations (as the model predicts them), so the two can
  disagree for states within float32 rounding of ``y = 1`` (in 15,000 random-action steps the
  site's height and the observation's were never on different sides of 1).
* HalfCheetah: never terminates.
* MountainCarContinuous: terminated iff the car is at the flag, ``x >= 0.45`` and velocity
  ``>= 0`` (``obs = (x, velocity)``).
* SparseReacher (Reacher): never terminates (the 50-step limit truncates).

Truncated-observation variants (``AntTruncated-v5``, ``HumanoidTruncated-v5``) keep ``z`` at
``obs[0]`` and share their base environment's rule.
"""
from __future__ import annotations

from typing import Callable

import jax.numpy as jnp

__all__ = ["TERMINATIONS", "termination_fn", "terminated"]


def _hopper(o):
    healthy = ((o[..., 0] > 0.7) & (o[..., 1] > -0.2) & (o[..., 1] < 0.2)
               & jnp.all((o[..., 1:6] > -100.0) & (o[..., 1:6] < 100.0), axis=-1))
    return ~healthy


def _walker(o):
    healthy = ((o[..., 0] > 0.8) & (o[..., 0] < 2.0) & (o[..., 1] > -1.0) & (o[..., 1] < 1.0))
    return ~healthy


def _ant(o):
    healthy = jnp.all(jnp.isfinite(o), axis=-1) & (o[..., 0] >= 0.2) & (o[..., 0] <= 1.0)
    return ~healthy


def _humanoid(o):
    return ~((o[..., 0] > 1.0) & (o[..., 0] < 2.0))


def _inverted_pendulum(o):
    return ~jnp.all(jnp.isfinite(o), axis=-1) | (jnp.abs(o[..., 1]) > 0.2)


def _inverted_double_pendulum(o):
    s1, s2, c1, c2 = o[..., 1], o[..., 2], o[..., 3], o[..., 4]
    y = 0.6 * c1 + 0.6 * (c1 * c2 - s1 * s2)
    return y <= 1.0


def _mountain_car(o):
    return (o[..., 0] >= 0.45) & (o[..., 1] >= 0.0)


def _never(o):
    return jnp.zeros(o.shape[:-1], bool)


TERMINATIONS: dict[str, Callable] = {
    "Hopper": _hopper,
    "Walker2d": _walker,
    "Ant": _ant,
    "Humanoid": _humanoid,
    "HalfCheetah": _never,
    "InvertedPendulum": _inverted_pendulum,
    "InvertedDoublePendulum": _inverted_double_pendulum,
    "MountainCarContinuous": _mountain_car,
    "SparseReacher": _never,
}


def termination_fn(env: str) -> Callable:
    """The rule of an environment name (``Hopper-v5``, ``AntTruncated-v5``, ...):
    ``(..., d) observations -> (...) bool``."""
    base = env.split("-")[0].replace("Truncated", "")
    if base not in TERMINATIONS:
        raise ValueError(f"no termination function for env {env!r}; known: "
                         f"{', '.join(TERMINATIONS)}")
    return TERMINATIONS[base]


def terminated(env: str, next_obs):
    """``termination_fn(env)(next_obs)``."""
    return termination_fn(env)(jnp.asarray(next_obs))

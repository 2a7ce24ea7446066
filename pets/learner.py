"""The interface of a deep agent's base learner: what the environment loop, the PETS layer
and the evaluations call, and nothing else.

A row of the deep-agent table (``pets.agents.DEEP_AGENTS``) names its learner's factory,
``make(config, obs_dim, act_dim) -> Learner`` with ``config`` the run's ``TrainConfig``; the
factory reads the sub-configs its learner needs (and caches the object on them, so that runs
that differ only in other settings, e.g. the seeds of one sweep, share its compiled
programs). ``pets.sac.make`` (SAC) and ``pets.pomp.make`` (POMP) are the two there are; the
loop never asks which one it holds.

The learner object holds only static things (networks, optimisers, its config); every
number is in its state, a pytree the loop carries, checkpoints (``pets.loop.state``) and
passes back. A learner's state must have ``actor_params``, the policy's parameters, which is
what ``sample_action`` and ``mean_action`` take (so that an evaluation or a model rollout
needs only the policy).

The PETS layer (``pets.langevin``, ``pets.thompson``) and MBPO's model rollouts
(``pets.mbpo``) need more of it: the twin critic and the tanh-Gaussian policy as flax
modules (``critic``, ``actor``), the critic's parameters in the state
(``critic_params``) and ``soft_target``. SAC and POMP have them; a learner without them can
only be used in rows without chains and without a model round.

An optional model and plan part (``Planner``): a learner whose ``uses_model`` is true gets
the model's ``DynamicsState`` in every ``update`` (POMP's policy loss runs through the
model), and one whose ``plans`` is true acts and evaluates by ``plan`` under that model
(D3P); ``plans`` implies ``uses_model``, and both need a row with a model round.
"""
from __future__ import annotations

from typing import Any, Callable, Optional, Protocol, runtime_checkable

import jax

__all__ = ["Learner", "Planner", "LearnerFactory"]


@runtime_checkable
class Learner(Protocol):
    """A base learner for ``obs_dim``-dimensional observations and actions in
    ``[-1, 1]^act_dim``.

    Attributes:
      obs_dim, act_dim: the observation's and the action's dimension.
      gradient_steps: G, minibatches per ``update`` (one per gradient step).
      batch_size: B, transitions per minibatch (the PETS chains' minibatches too).
      uses_model: ``update`` takes the model's ``DynamicsState`` as ``aux``.
      plans: it acts and evaluates by ``plan`` (a ``Planner``).
    """

    obs_dim: int
    act_dim: int
    gradient_steps: int
    batch_size: int
    uses_model: bool
    plans: bool

    def init(self, key: jax.Array) -> Any:
        """A fresh state from ``key`` (the caller's: nothing global)."""

    def update(self, state: Any, batches: Any, aux: Optional[Any] = None) -> tuple[Any, dict]:
        """One environment step's learning: ``gradient_steps`` steps over ``batches``
        (a ``pets.replay.Batch`` with leading axes (G, B)); ``aux`` is the model's
        ``DynamicsState`` if ``uses_model``, else None. Returns the new state and a dict of
        scalar metrics (stored as training metrics)."""

    def update_donated(self, state: Any, batches: Any, aux: Optional[Any] = None
                       ) -> tuple[Any, dict]:
        """``update`` with the state's buffers donated (the loop's: the input state is
        invalid afterwards)."""

    def sample_action(self, actor_params: Any, obs: jax.Array, key: jax.Array) -> jax.Array:
        """A sample of the policy at ``obs`` (..., obs_dim) -> (..., act_dim)."""

    def mean_action(self, actor_params: Any, obs: jax.Array) -> jax.Array:
        """The deterministic evaluation action at ``obs`` (..., obs_dim) -> (..., act_dim)."""

    def soft_target(self, state: Any, batch: Any, key: jax.Array) -> jax.Array:
        """The Bellman target values y (B,) of a minibatch under the learner's target critic
        and policy: what the PETS layer's Langevin chains regress on."""


@runtime_checkable
class Planner(Learner, Protocol):
    """A ``Learner`` that acts by planning under the model (``plans`` is true)."""

    def plan(self, key: jax.Array, state: Any, dynamics: Any, obs: jax.Array,
             evaluation: bool) -> tuple[jax.Array, Any]:
        """The action (act_dim,) at one observation under the model's ``dynamics`` and
        diagnostics; ``evaluation``: the evaluation's plan (from the policy mean) rather
        than training's."""


LearnerFactory = Callable[[Any, int, int], Learner]
"""``make(train_config, obs_dim, act_dim) -> Learner``: a row's ``learner``."""

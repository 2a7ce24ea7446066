"""MBPO (Janner et al. 2019): short model rollouts branched from real states feed SAC.

What MBPO adds to SAC's environment loop (``pets.train`` calls into this module):

1. every ``model_train_freq`` environment steps (from the learning start on): retrain the
   dynamics ensemble (``pets.dynamics``) on every real transition, then branch
   ``rollout_batch_size`` rollouts of length ``k`` from real states drawn uniformly (with
   replacement) from the replay buffer: each step takes a policy sample ``a ~ π(·|s)``, a
   model step from a uniformly drawn elite (``Dynamics.sample_step``) and the environment's
   termination rule (``pets.termination``); a rollout stops at its first terminal state
   (that transition is stored with ``terminated = 1``, nothing after it);
2. the rollout length grows linearly with the epoch ``e = t // epoch_length``::

       k(e) = clip(k_min + (e - e_start) / (e_end - e_start) · (k_max - k_min), k_min, k_max)

   truncated to an integer (``rollout_schedule = (e_start, e_end, k_min, k_max)``);
3. the model buffer keeps the last ``model_retain_epochs`` epochs of rollouts: its capacity
   is ``retain · rollout_batch_size · (epoch_length / model_train_freq) · k``, re-allocated
   (newest transitions kept) whenever ``k`` changes;
4. every SAC minibatch of ``B`` rows holds ``int(B · real_ratio)`` real transitions and
   ``B - int(B · real_ratio)`` model ones (all real while the model buffer is empty).

Constants: MBPO's public configs (``jannerm/mbpo``, ``examples/config/<env>/0.py``), see
``pets.hyperparameters.MBPO_PAPER``; the defaults here are Hopper's.

Rollouts run in chunks of ``rollout_chunk`` start states, each chunk one jitted ``lax.scan``
over the ``k`` steps (compiled once per distinct ``k``).
"""
from __future__ import annotations

import dataclasses
import functools
import math
import time
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from lab import validation as v
from .dynamics import Dynamics, DynamicsConfig, DynamicsState, FitInfo, elite_step
from .networks import tanh_gaussian_sample
from .precision import jit
from .replay import Batch, ReplayBuffer
from .sac import SAC
from .termination import termination_fn
from .timings import ModelRoundTiming

__all__ = ["MBPOConfig", "ModelState", "MBPO", "rollout_length", "model_capacity", "n_real",
           "mix", "to_disk", "from_disk"]

F32 = jnp.float32


@dataclasses.dataclass(frozen=True)
class MBPOConfig:
    """MBPO's model-rollout settings (defaults: MBPO's Hopper config).

    Attributes:
      model_train_freq: environment steps between model retrains and rollout rounds
        (integer >= 1; MBPO 250, Humanoid 1000).
      rollout_batch_size: rollouts branched per round (integer >= 1; MBPO 100000).
      rollout_schedule: (e_start, e_end, k_min, k_max), the rollout length grows linearly
        from k_min at epoch e_start to k_max at epoch e_end (integers, e_end > e_start >= 0,
        k_max >= k_min >= 1; MBPO Hopper (20, 150, 1, 15)).
      epoch_length: environment steps per epoch of the schedule (integer >= 1; MBPO 1000).
      real_ratio: fraction of each SAC minibatch drawn from real transitions, in [0, 1]
        (MBPO 0.05).
      model_retain_epochs: epochs of rollouts the model buffer keeps (integer >= 1; MBPO 1).
      rollout_chunk: start states per jitted rollout call (integer >= 1; memory, not numbers,
        except through the order of the random draws).
      rollout_dynamics: what the branched rollouts step with (``ROLLOUT_STEPS``): "model"
        (MBPO: a uniformly drawn elite's Gaussian sample), "mean" (that elite's mean, MBPO's
        ``deterministic`` switch) or "true" (the environment's own dynamics: an ablation that
        only ``benchmarks/mbpo_ip_diagnosis.py`` supplies; refused elsewhere).
    """

    model_train_freq: int = 250
    rollout_batch_size: int = 100_000
    rollout_schedule: tuple = (20, 150, 1, 15)
    epoch_length: int = 1000
    real_ratio: float = 0.05
    model_retain_epochs: int = 1
    rollout_chunk: int = 20_000
    rollout_dynamics: str = "model"

    def __post_init__(self):
        c = "MBPOConfig"
        v.choice(c, "rollout_dynamics", self.rollout_dynamics, ("model", "mean", "true"))
        v.integer(c, "model_train_freq", self.model_train_freq, 1)
        v.integer(c, "rollout_batch_size", self.rollout_batch_size, 1)
        rs = self.rollout_schedule
        ok = (isinstance(rs, tuple) and len(rs) == 4
              and all(isinstance(x, int) and not isinstance(x, bool) for x in rs)
              and 0 <= rs[0] < rs[1] and 1 <= rs[2] <= rs[3])
        if not ok:
            raise v.ConfigError(f"{c}.rollout_schedule must be 4 integers (e_start, e_end, "
                                f"k_min, k_max) with 0 <= e_start < e_end and 1 <= k_min <= "
                                f"k_max, got {rs!r}")
        v.integer(c, "epoch_length", self.epoch_length, 1)
        v.in_range(c, "real_ratio", self.real_ratio, 0.0, 1.0)
        v.integer(c, "model_retain_epochs", self.model_retain_epochs, 1)
        v.integer(c, "rollout_chunk", self.rollout_chunk, 1)


# MBPOConfig.rollout_dynamics -> the model step of the rollouts (``Dynamics(model_step=...)``;
# None: ``elite_step``). "true" is added by the process that can step the real environment from
# any state (benchmarks/mbpo_ip_diagnosis.py); a run that asks for it anywhere else is refused.
ROLLOUT_STEPS: dict = {"model": None, "mean": functools.partial(elite_step, noise=False)}


def rollout_length(config: MBPOConfig, step: int) -> int:
    """k at environment step ``step`` (MBPO's linear schedule over epochs)."""
    e0, e1, k0, k1 = config.rollout_schedule
    epoch = step // config.epoch_length
    frac = (epoch - e0) / (e1 - e0)
    return int(min(max(k0 + frac * (k1 - k0), k0), k1))


def model_capacity(config: MBPOConfig, k: int) -> int:
    """Model-buffer size for rollout length k: the last ``model_retain_epochs`` epochs."""
    per_epoch = config.rollout_batch_size * config.epoch_length / config.model_train_freq
    return max(int(config.model_retain_epochs * per_epoch * k), 1)


def n_real(config: MBPOConfig, batch_size: int) -> int:
    """Real rows of a B-row minibatch: ``int(B · real_ratio)``."""
    return int(batch_size * config.real_ratio)


def mix(config: MBPOConfig, rng: np.random.Generator, real: ReplayBuffer,
        model: Optional[ReplayBuffer], num_batches: int, batch_size: int) -> Batch:
    """``num_batches`` minibatches ``(num_batches, B)``: the first ``n_real`` rows of each are
    real transitions, the others model ones (all real when the model buffer is empty)."""
    if model is None or len(model) == 0:
        return real.sample(rng, num_batches, batch_size)
    nr = n_real(config, batch_size)
    parts = [real.sample(rng, num_batches, nr)] if nr else []
    if batch_size - nr:
        parts.append(model.sample(rng, num_batches, batch_size - nr))
    return jax.tree.map(lambda *xs: np.concatenate(xs, axis=1), *parts)


def _resized(buf: Optional[ReplayBuffer], capacity: int, obs_dim: int,
             act_dim: int) -> ReplayBuffer:
    """A buffer of ``capacity`` holding the newest ``min(len(buf), capacity)`` transitions."""
    new = ReplayBuffer(capacity, obs_dim, act_dim)
    if buf is None or len(buf) == 0:
        return new
    order = (np.arange(buf.size) + (buf.pos if buf.size == buf.capacity else 0)) % buf.capacity
    order = order[-capacity:]  # oldest first, newest last
    new.add_batch(Batch(buf.obs[order], buf.action[order], buf.reward[order],
                        buf.next_obs[order], buf.terminated[order]))
    return new


class ModelState(NamedTuple):
    """MBPO's state next to SAC's (one field of the loop's checkpointed ``LoopState``).

    Attributes:
      dynamics: the DynamicsState.
      buffer: the model ReplayBuffer (None before the first rollout round).
      k: rollout length of the last round (0 before the first).
      fit: FitInfo of the last retrain (None before the first).
      key: JAX key of the next round (minibatches of the fit, rollouts).
      rng: numpy Generator of the next round (holdout split, rollout start states).
      metrics: the last round's metrics (``MBPO.round``; None before the first): the loop logs
        them at every logging step until the next round, so they are checkpointed with the
        state and a resumed run logs what the uninterrupted one does.
    """

    dynamics: DynamicsState
    buffer: Optional[ReplayBuffer]
    k: int
    fit: Optional[FitInfo]
    key: jax.Array
    rng: np.random.Generator
    metrics: Optional[dict] = None


def to_disk(state: ModelState) -> dict:
    """A picklable form of ``state`` (numpy leaves, the buffer's filled part, the generator's
    bit-generator state); ``from_disk`` inverts it."""
    host = lambda t: None if t is None else jax.tree.map(np.asarray, jax.device_get(t))  # noqa
    return {"dynamics": host(state.dynamics),
            "buffer": None if state.buffer is None else state.buffer.state_dict(),
            "k": state.k, "fit": host(state.fit), "key": np.asarray(state.key),
            "rng": state.rng.bit_generator.state, "metrics": state.metrics}


def from_disk(d: dict) -> ModelState:
    """The live ModelState of a ``to_disk`` dict."""
    dev = lambda t: None if t is None else jax.tree.map(jnp.asarray, t)  # noqa: E731
    rng = np.random.default_rng()
    rng.bit_generator.state = d["rng"]
    buf = None if d["buffer"] is None else ReplayBuffer.from_state_dict(d["buffer"])
    fit = None if d["fit"] is None else FitInfo(*dev(tuple(d["fit"])))
    dyn = d["dynamics"]
    return ModelState(DynamicsState(*dev(tuple(dyn))), buf, int(d["k"]), fit,
                      jnp.asarray(d["key"]), rng, d.get("metrics"))  # older checkpoints: none


class MBPO:
    """The model side of MBPO for one SAC agent on one environment.

    Args:
      config: MBPOConfig.
      dynamics: DynamicsConfig.
      sac: the SAC agent (its policy acts in the model).
      env: the environment name (its termination rule).
      capacity: the most real transitions the model will be trained on.
    """

    def __init__(self, config: MBPOConfig, dynamics: DynamicsConfig, sac: SAC, env: str,
                 capacity: int):
        self.config = config
        self.sac = sac
        if config.rollout_dynamics not in ROLLOUT_STEPS:
            raise v.ConfigError(f"MBPOConfig.rollout_dynamics {config.rollout_dynamics!r} needs "
                                f"a model step this process does not have "
                                f"(pets.mbpo.ROLLOUT_STEPS: {', '.join(ROLLOUT_STEPS)}); the "
                                f"true dynamics are benchmarks/mbpo_ip_diagnosis.py's")
        self.dynamics = Dynamics(dynamics, sac.obs_dim, sac.act_dim, capacity,
                                 model_step=ROLLOUT_STEPS[config.rollout_dynamics])
        self.terminated = termination_fn(env)
        self._rollout = jit(self._rollout_impl, static_argnums=0)

    def init(self, seed: np.random.SeedSequence) -> ModelState:
        """A fresh model from its own SeedSequence (two children: JAX key, numpy rng)."""
        np_seq, jax_seq = seed.spawn(2)
        key = jax.random.PRNGKey(int(jax_seq.generate_state(1, dtype=np.uint32)[0]))
        key, k_init = jax.random.split(key)
        return ModelState(self.dynamics.init(k_init), None, 0, None, key,
                          np.random.default_rng(np_seq))

    def _rollout_impl(self, k: int, dyn: DynamicsState, actor_params, key, obs):
        """k model steps from (C, d) start states under the policy.

        Returns:
          (Batch with leading (k, C), alive (k, C) bool): row (t, i) is a real transition of
          rollout i iff ``alive[t, i]`` (no earlier step of it was terminal).
        """
        def step(carry, kt):
            obs, alive = carry
            k_act, k_model = jax.random.split(kt)
            mean, log_std = self.sac.actor.apply(actor_params, obs)
            action = tanh_gaussian_sample(k_act, mean, log_std)[0]
            next_obs, reward, _ = self.dynamics.traced_sample_step(dyn, k_model, obs, action)
            term = self.terminated(next_obs)
            out = (Batch(obs, action, reward, next_obs, term.astype(F32)), alive)
            return (next_obs, alive & ~term), out

        alive0 = jnp.ones(obs.shape[:1], bool)
        _, (batch, alive) = jax.lax.scan(step, (obs, alive0), jax.random.split(key, k))
        return batch, alive

    def round(self, state: ModelState, sac_state, real: ReplayBuffer,
              step: int, timings: Optional[list] = None) -> tuple[ModelState, dict]:
        """Retrain the model on ``real`` and add one round of rollouts (at env step ``step``);
        the round's randomness comes from ``state.key`` and ``state.rng``.

        ``timings``: a list that gets the round's ``pets.timings.ModelRoundTiming`` (the dry
        run's calibration, ``pets.cost.calibrate``); the numbers do not depend on it.

        Returns:
          (state, metrics): model_holdout_mse (mean over elites), model_epochs,
          rollout_length, model_buffer_size, rollout_mean_length.
        """
        cfg = self.config
        rng = state.rng
        key, k_fit, k_roll = jax.random.split(state.key, 3)
        n = len(real)
        t0 = time.perf_counter()
        dyn, fit = self.dynamics.train(state.dynamics, k_fit, rng, real.obs[:n],
                                       real.action[:n], real.reward[:n], real.next_obs[:n])
        if timings is not None:
            jax.block_until_ready(dyn)
            n_hold = min(int(n * self.dynamics.config.holdout_ratio),
                         self.dynamics.config.max_holdout)
            t1 = time.perf_counter()
        k = rollout_length(cfg, step)
        buf = state.buffer
        if buf is None or k != state.k:
            buf = _resized(buf, model_capacity(cfg, k), self.sac.obs_dim, self.sac.act_dim)
        left, kept = cfg.rollout_batch_size, 0
        for kc in jax.random.split(k_roll, math.ceil(left / cfg.rollout_chunk)):
            c = min(left, cfg.rollout_chunk)
            starts = real.obs[rng.integers(0, n, size=cfg.rollout_chunk)]
            batch, alive = self._rollout(k, dyn, sac_state.actor_params, kc, starts)
            alive = np.asarray(alive)[:, :c].reshape(-1)
            flat = jax.tree.map(lambda x: np.asarray(x)[:, :c].reshape((-1,) + x.shape[2:]),
                                batch)
            buf.add_batch(jax.tree.map(lambda x: x[alive], flat))
            left -= c
            kept += int(alive.sum())
        if timings is not None:
            timings.append(ModelRoundTiming(step, n - n_hold, int(fit.epochs), t1 - t0, k,
                                            time.perf_counter() - t1))
        elites = np.asarray(dyn.elites)
        metrics = {"model_holdout_mse": float(np.asarray(fit.holdout_mse)[elites].mean()),
                   "model_epochs": int(fit.epochs), "rollout_length": k,
                   "model_buffer_size": len(buf),
                   "rollout_mean_length": kept / cfg.rollout_batch_size}
        return ModelState(dyn, buf, k, fit, key, rng, metrics), metrics

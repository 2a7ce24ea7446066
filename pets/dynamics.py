"""The probabilistic dynamics ensemble of MBPO (Janner et al. 2019), as one vmapped program.

``E`` Gaussian MLPs (Chua et al. 2018's "PE" model) predict, from a normalised ``(s, a)``, a
diagonal Gaussian over ``y = (r, Δs)`` with ``Δs = s' - s``::

    μ, ℓ = f_θ(norm(s, a));   ℓ ← ℓ_max - softplus(ℓ_max - ℓ);   ℓ ← ℓ_min + softplus(ℓ - ℓ_min)
    p(y | s, a) = N(μ, diag(exp ℓ))

with learned soft log-variance bounds ``ℓ_max`` (init 0.5) and ``ℓ_min`` (init -10), one
pair per member. Every parameter leaf carries a leading axis ``E`` (the members are created
and applied with ``jax.vmap``, like the Langevin chains), never a Python list.

Training (``Dynamics.train``, one jitted program per call, dispatched once per retrain):

* inputs normalised by the training split's mean and std (targets are not);
* holdout: a random ``min(holdout_ratio · N, max_holdout)`` of the data, the rest trains;
* per minibatch (each member its own ``B`` rows drawn uniformly with replacement, i.e. a
  fresh bootstrap per epoch; MBPO draws one bootstrap per retrain and reshuffles it), one
  Adam step on the summed per-member loss::

      L_e = mean_{B, dims} (μ - y)² exp(-ℓ) + mean_{B, dims} ℓ          (Gaussian NLL, no const)
      L   = Σ_e L_e + Σ_layers wd_l ‖W_l‖²/2 + 0.01 Σ ℓ_max - 0.01 Σ ℓ_min

* an epoch is ``ceil(N_train / B)`` minibatches; after each, every member's holdout MSE is
  computed; a member whose MSE improved by more than ``improvement`` (relative) over its best
  is snapshotted; training stops when no member improved for more than ``patience`` epochs
  (or at ``max_epochs``); every member returns to its best snapshot;
* the ``elites`` members with the lowest holdout MSE are the ones rollouts draw from.

Everything is padded to a fixed ``capacity`` with the true sizes passed as numbers, so one
compiled program serves every retrain of a run (the data grows; the shapes do not).

Constants (MBPO's public code, ``jannerm/mbpo``: ``mbpo/models/bnn.py``,
``mbpo/models/constructor.py``, ``examples/config/*``): 7 members, 5 elites, 4 hidden layers
of 200 swish units (400 for Humanoid), weight decays (2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4) for
the five layers, Adam 1e-3, batch 256, holdout ratio 0.2 capped at 5000, stop after more than
5 epochs without a 1% improvement of a member, bound penalty 0.01, bound inits 0.5 / -10,
elites by holdout MSE.

POMP reuses ``Dynamics.mean_step`` (differentiable in ``(s, a)``) and ``predict``.

The model step that rollouts take is ``elite_step`` (sample a uniformly drawn elite's
Gaussian); ``Dynamics(..., model_step=f)`` replaces it, e.g. by ``functools.partial(elite_step,
noise=False)`` (the drawn elite's mean, MBPO's ``deterministic`` switch) or by the true
dynamics, for diagnostics (``benchmarks/mbpo_ip_diagnosis.py``).
"""
from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple, Optional

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from lab import validation as v
from .precision import jit

__all__ = ["DynamicsConfig", "DynamicsState", "Normaliser", "GaussianMLP", "Dynamics",
           "FitInfo", "elite_step", "split_holdout"]

F32 = jnp.float32


@dataclasses.dataclass(frozen=True)
class DynamicsConfig:
    """The probabilistic ensemble and its training (MBPO's values; module docstring).

    Attributes:
      ensemble_size: E, members of the ensemble (integer >= 1; MBPO 7).
      elites: members with the lowest holdout MSE that rollouts draw from (integer in
        [1, ensemble_size]; MBPO 5).
      model_hidden: hidden widths of each member (each >= 1; MBPO 4 x 200, 400 for Humanoid).
      weight_decays: L2 coefficient of each layer's kernel, one per layer including the
        output layer (len(model_hidden) + 1 numbers >= 0; MBPO 2.5e-5 .. 1e-4).
      model_lr: Adam learning rate of the ensemble (> 0; MBPO 1e-3).
      model_batch_size: minibatch size of each member (integer >= 1; MBPO 256).
      holdout_ratio: fraction of the data held out for early stopping and elites, in
        [0, 1) (MBPO 0.2).
      max_holdout: cap on the holdout size (integer >= 1; MBPO 5000).
      patience: training stops after more than this many epochs without any member
        improving (integer >= 0; MBPO 5).
      improvement: relative holdout-MSE decrease that counts as an improvement, in [0, 1)
        (MBPO 0.01).
      max_epochs: cap on the epochs of one retrain (integer >= 1), or None for none (MBPO:
        None, early stopping only).
    """

    ensemble_size: int = 7
    elites: int = 5
    model_hidden: tuple = (200, 200, 200, 200)
    weight_decays: tuple = (2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4)
    model_lr: float = 1e-3
    model_batch_size: int = 256
    holdout_ratio: float = 0.2
    max_holdout: int = 5000
    patience: int = 5
    improvement: float = 0.01
    max_epochs: Optional[int] = None

    def __post_init__(self):
        c = "DynamicsConfig"
        v.integer(c, "ensemble_size", self.ensemble_size, 1)
        v.integer(c, "elites", self.elites, 1)
        if self.elites > self.ensemble_size:
            raise v.ConfigError(f"{c}.elites must be in [1, ensemble_size="
                                f"{self.ensemble_size}], got {self.elites!r}")
        if not (isinstance(self.model_hidden, tuple) and self.model_hidden
                and all(isinstance(h, int) and not isinstance(h, bool) and h >= 1
                        for h in self.model_hidden)):
            raise v.ConfigError(f"{c}.model_hidden must be a non-empty tuple of integers "
                                f">= 1, got {self.model_hidden!r}")
        if not (isinstance(self.weight_decays, tuple)
                and len(self.weight_decays) == len(self.model_hidden) + 1):
            raise v.ConfigError(f"{c}.weight_decays must be a tuple of len(model_hidden) + 1 "
                                f"= {len(self.model_hidden) + 1} numbers >= 0, got "
                                f"{self.weight_decays!r}")
        for i, wd in enumerate(self.weight_decays):
            v.non_negative(c, f"weight_decays[{i}]", wd)
        v.positive(c, "model_lr", self.model_lr)
        v.integer(c, "model_batch_size", self.model_batch_size, 1)
        v.in_range(c, "holdout_ratio", self.holdout_ratio, 0.0, 1.0, hi_open=True)
        v.integer(c, "max_holdout", self.max_holdout, 1)
        v.integer(c, "patience", self.patience, 0)
        v.in_range(c, "improvement", self.improvement, 0.0, 1.0, hi_open=True)
        if self.max_epochs is not None:
            v.integer(c, "max_epochs", self.max_epochs, 1)


class Normaliser(NamedTuple):
    """Input standardisation ``(x - mean) / std`` of ``x = (s, a)``: each (d + m,) float32."""

    mean: jax.Array
    std: jax.Array


class DynamicsState(NamedTuple):
    """The ensemble.

    Attributes:
      params: flax parameters, every leaf with a leading axis E.
      opt: the optax Adam state of ``params`` (kept across retrains, as MBPO's optimiser).
      norm: the Normaliser of the last retrain.
      elites: (elites,) int32 indices of the elite members, best first.
      holdout_mse: (E,) float32 holdout MSE of each member after the last retrain.
    """

    params: dict
    opt: optax.OptState
    norm: Normaliser
    elites: jax.Array
    holdout_mse: jax.Array


class FitInfo(NamedTuple):
    """Diagnostics of one retrain: epochs run, (E,) holdout MSE and NLL, last train loss."""

    epochs: jax.Array
    holdout_mse: jax.Array
    holdout_nll: jax.Array
    train_loss: jax.Array


class GaussianMLP(nn.Module):
    """One member: ``x (..., d_in) -> (μ (..., d_out), log-variance (..., d_out))``.

    Swish hidden layers; the log variance is softly bounded by the learned ``max_logvar`` /
    ``min_logvar`` (module docstring). Dense layers are ``Dense_0 .. Dense_L`` (the weight
    decay of layer l applies to ``Dense_l``'s kernel).
    """

    hidden: tuple
    out_dim: int

    @nn.compact
    def __call__(self, x):
        for width in self.hidden:
            x = nn.swish(nn.Dense(width, dtype=F32, param_dtype=F32)(x))
        out = nn.Dense(2 * self.out_dim, dtype=F32, param_dtype=F32)(x)
        mean, logvar = jnp.split(out, 2, axis=-1)
        max_lv = self.param("max_logvar", lambda k, s: jnp.full(s, 0.5, F32), (self.out_dim,))
        min_lv = self.param("min_logvar", lambda k, s: jnp.full(s, -10.0, F32), (self.out_dim,))
        logvar = max_lv - jax.nn.softplus(max_lv - logvar)
        logvar = min_lv + jax.nn.softplus(logvar - min_lv)
        return mean, logvar


def split_holdout(rng: np.random.Generator, n: int, ratio: float, max_holdout: int):
    """(train indices, holdout indices) of a random split of ``n`` rows (MBPO's rule).

    The holdout has ``min(int(n · ratio), max_holdout)`` rows.
    """
    n_hold = min(int(n * ratio), max_holdout)
    perm = rng.permutation(n)
    return perm[n_hold:], perm[:n_hold]


class Dynamics:
    """The ensemble for ``obs_dim``-dimensional states and ``act_dim``-dimensional actions.

    Holds only static things (module, optimiser, config); numbers live in DynamicsState.

    Args:
      config: DynamicsConfig.
      obs_dim: d.
      act_dim: m.
      capacity: the largest dataset ``train`` will see (rows); fixes its compiled shapes.
      model_step: the model step of rollouts, ``(dynamics, state, key, obs (B, d), action
        (B, m)) -> (next_obs (B, d), reward (B,), member (B,) int32)``, traced inside the
        rollout program; None (the default) is ``elite_step``.
    """

    def __init__(self, config: DynamicsConfig, obs_dim: int, act_dim: int, capacity: int,
                 model_step: Optional[Callable] = None):
        self.config = config
        self.model_step = elite_step if model_step is None else model_step
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.in_dim, self.out_dim = obs_dim + act_dim, obs_dim + 1
        self.capacity = int(capacity)
        self.max_hold = min(int(capacity * config.holdout_ratio), config.max_holdout)
        self.net = GaussianMLP(tuple(config.model_hidden), self.out_dim)
        self.tx = optax.adam(config.model_lr)
        self.init = jit(self._init)
        self._fit = jit(self._fit_impl)
        self.predict = jit(self._predict)
        self.sample_step = jit(self.traced_sample_step)

    # -- state -------------------------------------------------------------------------

    def _init(self, key: jax.Array) -> DynamicsState:
        """E independent initialisations from ``key``."""
        E = self.config.ensemble_size
        x = jnp.zeros((1, self.in_dim), F32)
        params = jax.vmap(lambda k: self.net.init(k, x))(jax.random.split(key, E))
        norm = Normaliser(jnp.zeros(self.in_dim, F32), jnp.ones(self.in_dim, F32))
        return DynamicsState(params, self.tx.init(params), norm,
                             jnp.arange(self.config.elites, dtype=jnp.int32),
                             jnp.full((E,), jnp.inf, F32))

    # -- prediction (one member's parameters, unbatched leading axes) ------------------------

    def apply_member(self, params_e, norm: Normaliser, obs, action):
        """One member: ``(s (..., d), a (..., m)) -> (μ (..., d+1), log-var (..., d+1))``,
        over ``y = (r, Δs)``."""
        x = jnp.concatenate([obs.astype(F32), action.astype(F32)], axis=-1)
        return self.net.apply(params_e, (x - norm.mean) / norm.std)

    def mean_step(self, state: DynamicsState, member, obs, action):
        """The mean prediction of ``member``: ``(s', r)`` with ``s' = s + μ_Δs``.

        Differentiable in ``obs`` and ``action`` (POMP's planner takes its Jacobians);
        ``member`` may be traced. Shapes: (..., d), (..., m) -> ((..., d), (...)).
        """
        p = jax.tree.map(lambda x: x[member], state.params)
        mu, _ = self.apply_member(p, state.norm, obs, action)
        return obs + mu[..., 1:], mu[..., 0]

    def _predict(self, state: DynamicsState, obs, action):
        """Every member's Gaussian: (B, d), (B, m) -> (μ (E, B, d+1), log-var (E, B, d+1))."""
        return jax.vmap(self.apply_member, in_axes=(0, None, None, None))(
            state.params, state.norm, obs, action)

    def traced_sample_step(self, state: DynamicsState, key, obs, action):
        """The rollouts' model step (``model_step``; by default ``elite_step``), unjitted: what
        a caller that is itself traced (MBPO's rollout scan) calls; ``sample_step`` is its jit."""
        return self.model_step(self, state, key, obs, action)

    # -- training ----------------------------------------------------------------------

    def _loss(self, params, x, y):
        """Summed Gaussian NLL of all members + weight decay + bound penalty.

        x: (E, B, d+m) normalised; y: (E, B, d+1). Returns (total, (E,) NLL terms).
        """
        cfg = self.config

        def member_nll(p, xe, ye):
            mu, logvar = self.net.apply(p, xe)
            return jnp.mean((mu - ye) ** 2 * jnp.exp(-logvar)) + jnp.mean(logvar)

        nll = jax.vmap(member_nll)(params, x, y)
        p = params["params"]
        decay = sum(wd * 0.5 * jnp.sum(p[f"Dense_{i}"]["kernel"] ** 2)
                    for i, wd in enumerate(cfg.weight_decays))
        bounds = 0.01 * jnp.sum(p["max_logvar"]) - 0.01 * jnp.sum(p["min_logvar"])
        return jnp.sum(nll) + decay + bounds, nll

    def _holdout(self, params, norm, hx, hy, hmask):
        """(E,) holdout MSE and Gaussian NLL (per dimension, with the log 2π constant)."""
        mu, logvar = jax.vmap(self.apply_member, in_axes=(0, None, None, None))(
            params, norm, hx[:, : self.obs_dim], hx[:, self.obs_dim:])
        w = hmask / jnp.maximum(hmask.sum(), 1.0)
        mse = jnp.einsum("ebk,b->e", (mu - hy) ** 2, w) / self.out_dim
        nll = 0.5 * jnp.einsum("ebk,b->e", (mu - hy) ** 2 * jnp.exp(-logvar) + logvar
                               + jnp.log(2 * jnp.pi), w) / self.out_dim
        return mse, nll

    def _fit_impl(self, state: DynamicsState, key, x, y, n_train, hx, hy, hmask, norm):
        cfg = self.config
        E, B = cfg.ensemble_size, cfg.model_batch_size
        xn = (x - norm.mean) / norm.std
        n_batches = (n_train + B - 1) // B
        max_epochs = cfg.max_epochs if cfg.max_epochs is not None else jnp.iinfo(jnp.int32).max

        def sgd(i, carry):
            params, opt, key, _ = carry
            key, k = jax.random.split(key)
            idx = jax.random.randint(k, (E, B), 0, n_train, jnp.int32)
            (loss, _), g = jax.value_and_grad(self._loss, has_aux=True)(params, xn[idx], y[idx])
            upd, opt = self.tx.update(g, opt, params)
            return optax.apply_updates(params, upd), opt, key, loss

        def epoch(c):
            params, opt, key, loss, best_p, best, since, ep = c
            params, opt, key, loss = jax.lax.fori_loop(0, n_batches, sgd,
                                                       (params, opt, key, loss))
            mse, _ = self._holdout(params, norm, hx, hy, hmask)
            better = (best - mse) / best > cfg.improvement  # MBPO's relative 1% rule
            pick = lambda new, old: jnp.where(  # noqa: E731
                better.reshape((E,) + (1,) * (new.ndim - 1)), new, old)
            best_p = jax.tree.map(pick, params, best_p)
            best = jnp.where(better, mse, best)
            since = jnp.where(better.any(), 0, since + 1)
            return params, opt, key, loss, best_p, best, since, ep + 1

        def go_on(c):
            return (c[6] <= cfg.patience) & (c[7] < max_epochs)

        init = (state.params, state.opt, key, jnp.zeros((), F32), state.params,
                jnp.full((E,), 1e10, F32), jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))
        _, opt, _, loss, params, _, _, epochs = jax.lax.while_loop(go_on, epoch, init)
        mse, nll = self._holdout(params, norm, hx, hy, hmask)
        elites = jnp.argsort(mse)[: cfg.elites].astype(jnp.int32)
        return (DynamicsState(params, opt, norm, elites, mse),
                FitInfo(epochs, mse, nll, loss))

    def train(self, state: DynamicsState, key, rng: np.random.Generator, obs, action,
              reward, next_obs):
        """Retrain on all ``N`` transitions (numpy (N, ...) arrays); returns (state, FitInfo).

        ``rng`` draws the holdout split; ``key`` the minibatches. ``N`` must be in
        [1, capacity] and leave at least one training row.
        """
        obs, action, next_obs = (np.asarray(a, np.float32) for a in (obs, action, next_obs))
        n = obs.shape[0]
        if not 1 <= n <= self.capacity:
            raise ValueError(f"Dynamics.train: N must be in [1, capacity={self.capacity}], "
                             f"got {n}")
        x = np.concatenate([obs, action], axis=-1)
        y = np.concatenate([np.asarray(reward, np.float32)[:, None], next_obs - obs], axis=-1)
        tr, ho = split_holdout(rng, n, self.config.holdout_ratio, self.config.max_holdout)
        if len(tr) == 0:
            raise ValueError("Dynamics.train: the holdout leaves no training row")
        std = x[tr].std(0)
        norm = Normaliser(jnp.asarray(x[tr].mean(0)),
                          jnp.asarray(np.where(std < 1e-12, 1.0, std).astype(np.float32)))
        # Padded to fixed shapes: one compiled program for every N.
        X = np.zeros((self.capacity, self.in_dim), np.float32)
        Y = np.zeros((self.capacity, self.out_dim), np.float32)
        X[: len(tr)], Y[: len(tr)] = x[tr], y[tr]
        m = max(self.max_hold, 1)
        HX, HY, HM = (np.zeros((m, self.in_dim), np.float32),
                      np.zeros((m, self.out_dim), np.float32), np.zeros((m,), np.float32))
        if len(ho):
            HX[: len(ho)], HY[: len(ho)], HM[: len(ho)] = x[ho], y[ho], 1.0
        else:  # no holdout (tiny data): judge on the training rows (MBPO does the same)
            k = min(len(tr), m)
            HX[:k], HY[:k], HM[:k] = x[tr[:k]], y[tr[:k]], 1.0
        return self._fit(state, key, X, Y, jnp.int32(len(tr)), HX, HY, HM, norm)


def elite_step(dynamics: Dynamics, state: DynamicsState, key, obs, action, *,
               noise: bool = True):
    """MBPO's model step: each row draws one elite uniformly and samples its Gaussian (with
    ``noise=False``, takes its mean: the same elites drawn from the same key).

    Args:
      obs: (B, d); action: (B, m).

    Returns:
      (next_obs (B, d), reward (B,), member (B,) int32 used per row).
    """
    k_member, k_noise = jax.random.split(key)
    mu, logvar = dynamics._predict(state, obs, action)
    B = obs.shape[0]
    pick = jax.random.randint(k_member, (B,), 0, state.elites.shape[0], jnp.int32)
    member = state.elites[pick]
    mu, logvar = mu[member, jnp.arange(B)], logvar[member, jnp.arange(B)]
    y = mu + jnp.exp(0.5 * logvar) * jax.random.normal(k_noise, mu.shape, F32) if noise else mu
    return obs + y[:, 1:], y[:, 0], member

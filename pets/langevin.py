"""Langevin critics: ``n`` twin-Q networks as one vmapped ensemble, trained by noisy Adam.

These are PETS's ``n`` parallel posterior samples (paper Sec. 3.2, Algorithm 1 lines 21-24):
chain ``i`` holds parameters ``w^(i)`` of a twin critic, every leaf carrying a leading axis
``n``. Each environment step **every chain** takes a Langevin step on its own minibatch
(the paper's n chains "each trained on different batches ... independently in parallel"),
all n in one vmapped program, toward the *main* SAC target (the main target critic and the
main policy's ``α log π``), with the Gaussian prior of Eq. 8 as an option::

    L_i(w) = Σ_{j=1,2} mean_B (Q_j(x, a; w) - y)² + λ ‖w‖²,   y = SAC.soft_target (no gradient)

Two deviations are options: ``chains_per_step = k < n`` updates only k chains drawn
uniformly without replacement (cheaper; a public fork updates one chain per critic
update), so each chain sees k/n of the updates and acts from a staler Q; and ``burn_in =
L > 1`` gives every updated chain L successive Langevin steps per environment step, each
on its own minibatch. With ``n_chains = 1, burn_in = n`` the latter is the paper's
Figure 5b alternative: one chain with a burn-in of n Langevin steps between samples.

**The noisy-Adam convention** (one step of one chain, every parameter tensor)::

    w ← w - η · m̂ / (√v̂ + ε_adam)  +  sqrt(2 η / β) · ξ,      ξ ~ N(0, I)

i.e. the Adam update of ``∇L`` (``optax.adam(η)``), then the Langevin noise of Eq. 11
added to the parameters, with ``β`` the inverse temperature: the target of plain LMC is
``∝ exp(-β L)`` and ``β = ∞`` gives exactly Adam. The noise is added to *every* leaf (a
public fork noises only the first tensor; REFERENCES.md) and is not passed through Adam's
preconditioner, so it scales as √η (``optax.noisy_sgd`` scales it differently and is not
Langevin). With Adam's preconditioning the stationary law is only approximately
``exp(-β L)``: this is the practical Adam-LMC of deep Langevin RL, not Algorithm 3's exact
LMC (``lmclsvi.lmc``).

Default β = 1e2, from a measurement (``benchmarks/pets_beta_spread.py``, committed as
``docs/results/pets_beta_spread.csv``; the paper reports no β): PETS-SAC on Hopper-v5, 2000
steps (1000 random), seed 0, n = 10, for β ∈ {1e2, 1e4, 1e6, 1e8, ∞}. The chains' relative
Q spread (std across chains / |Q| at replay states) was 0.0229 / 0.0196 / 0.0196 / 0.0188 /
0.0208 and the Thompson action's std 0.308 / 0.255 / 0.259 / 0.255 / 0.277: for β ≥ 1e4 the
noise changes nothing measurable (the spread comes from the initialisations and the
minibatches; ∞ and 1e8 differ by 11% with no noise at all, the run-to-run scale), and only
β = 1e2 (a per-step noise of 2.4e-3 per weight, ≈ 8 Adam steps of η = 3e-4) spreads the
chains more, by 10-22% (Q spread; 11-21% in action std), with the chains' loss unchanged (3.79 against 3.55-3.87). One seed
and a short budget: the effect is small and of the order of the noise between runs.
"""
from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import optax

from lab import validation as v
from .networks import TwinCritic
from .precision import jit
from .replay import Batch
from .sac import SAC, TrainState

__all__ = ["LangevinConfig", "LangevinState", "LangevinCritics", "noisy_adam_step"]

F32 = jnp.float32
CHAIN_LOOPS = ("map", "vmap")


@dataclasses.dataclass(frozen=True)
class LangevinConfig:
    """The Langevin critic ensemble.

    Attributes:
      n_chains: n, the number of parallel posterior samples (integer >= 1).
      chains_per_step: k, chains updated per environment step, each on its own minibatch;
        None means all n (the paper); an integer in [1, n_chains] below n is a deviation
        (k random chains per step, the others left stale).
      burn_in: L, Langevin steps each updated chain takes per environment step, each on
        its own minibatch (integer >= 1); n_chains=1 with burn_in=n is Figure 5b's one chain
        with a burn-in of n steps per sample.
      chain_lr: η, the Adam step of each chain (> 0).
      inverse_temperature: β of the noise sqrt(2η/β)·ξ (> 0; inf means no noise, i.e. Adam).
      prior_weight: λ of the Gaussian prior term λ‖w‖² of Eq. 8 (>= 0; 0: no prior).
      chain_hidden: hidden widths of each chain's critic; None means the SAC critic's.
      chain_loop: how one program runs the k chains' gradients: "map" (lax.map, one chain
        after the other; on CPU about twice the throughput of the batched form, measured
        by benchmarks/pets_chain_flops.py) or "vmap" (batched matmuls, for accelerators).
    """

    n_chains: int = 10
    chains_per_step: Optional[int] = None
    burn_in: int = 1
    chain_lr: float = 3e-4
    inverse_temperature: float = 1e2
    prior_weight: float = 0.0
    chain_hidden: Optional[tuple] = None
    chain_loop: str = "map"

    def __post_init__(self):
        c = "LangevinConfig"
        v.integer(c, "n_chains", self.n_chains, 1)
        if self.chains_per_step is not None:
            v.integer(c, "chains_per_step", self.chains_per_step, 1)
            if self.chains_per_step > self.n_chains:
                raise v.ConfigError(f"{c}.chains_per_step must be in [1, n_chains="
                                    f"{self.n_chains}] or none, got {self.chains_per_step!r}")
        v.integer(c, "burn_in", self.burn_in, 1)
        v.positive(c, "chain_lr", self.chain_lr)
        v.positive(c, "inverse_temperature", self.inverse_temperature, allow_inf=True)
        v.non_negative(c, "prior_weight", self.prior_weight)
        v.choice(c, "chain_loop", self.chain_loop, CHAIN_LOOPS)
        if self.chain_hidden is not None and not (
                isinstance(self.chain_hidden, tuple) and self.chain_hidden
                and all(isinstance(h, int) and h >= 1 for h in self.chain_hidden)):
            raise v.ConfigError(f"{c}.chain_hidden must be None or a tuple of integers >= 1, "
                                f"got {self.chain_hidden!r}")

    @property
    def chains(self) -> int:
        """k, the number of chains updated per environment step (n unless set lower)."""
        return self.n_chains if self.chains_per_step is None else self.chains_per_step


class LangevinState(NamedTuple):
    """The ensemble.

    Attributes:
      params: twin-critic parameter tree, every leaf (n, 2, ...).
      opt: Adam state of every chain, leaves (n, ...); each chain its own step count.
      key: PRNG key of the next update.
    """

    params: dict
    opt: optax.OptState
    key: jax.Array


def noisy_adam_step(key, params, grads, opt_state, tx: optax.GradientTransformation,
                    lr: float, inverse_temperature: float):
    """One noisy-Adam Langevin step of ONE chain (the module docstring's formula).

    Args:
      key: PRNG key of the noise ξ.
      params, grads: matching pytrees (``grads = ∇L(params)``).
      opt_state: ``tx``'s state; ``tx`` must be ``optax.adam(lr)``.
      lr: η (the same η as inside ``tx``).
      inverse_temperature: β (> 0, may be inf).

    Returns:
      (new_params, new_opt_state, noise_norm) with ``noise_norm = ‖sqrt(2η/β) ξ‖``.
    """
    updates, opt_state = tx.update(grads, opt_state, params)
    scale = math.sqrt(2.0 * lr / inverse_temperature)  # 0 when β = inf: plain Adam
    if scale == 0.0:  # draw nothing: on a CPU the Gaussians cost half the chains' update
        return (jax.tree.map(lambda w, u: w + u, params, updates), opt_state,
                jnp.zeros((), F32))
    leaves, treedef = jax.tree.flatten(params)
    keys = jax.random.split(key, len(leaves))
    noise = [scale * jax.random.normal(k, x.shape, dtype=x.dtype) for k, x in zip(keys, leaves)]
    noise = jax.tree.unflatten(treedef, noise)
    new = jax.tree.map(lambda w, u, e: w + u + e, params, updates, noise)
    noise_norm = jnp.sqrt(sum(jnp.sum(e * e) for e in jax.tree.leaves(noise)))
    return new, opt_state, noise_norm


class LangevinCritics:
    """The ``n``-chain ensemble next to one ``SAC`` agent (whose target it regresses on)."""

    def __init__(self, config: LangevinConfig, sac: SAC):
        self.config = config
        self.sac = sac
        self.critic = TwinCritic(config.chain_hidden or sac.config.hidden)
        self.tx = optax.adam(config.chain_lr)
        self.init = jit(self._init)
        self.update = jit(self._update)
        # The same program with the ensemble's buffers donated: the k-chain scatter then
        # writes in place instead of copying all n chains' parameters and Adam moments
        # every step (what ``train`` uses; the input state is invalid afterwards).
        self.update_donated = jit(self._update, donate_argnums=0)
        self.q = jit(self._q)

    def _init(self, key: jax.Array) -> LangevinState:
        """n independent initialisations (different keys, so members differ from the start)."""
        k_init, k_next = jax.random.split(key)
        obs = jnp.zeros((1, self.sac.obs_dim), F32)
        act = jnp.zeros((1, self.sac.act_dim), F32)
        keys = jax.random.split(k_init, self.config.n_chains)
        params = jax.vmap(lambda k: self.critic.init(k, obs, act))(keys)
        return LangevinState(params=params, opt=jax.vmap(self.tx.init)(params), key=k_next)

    def _q(self, params_i, obs, action):
        """Twin Q of one chain's parameters: (..., d), (..., m) -> (2, ...)."""
        return self.critic.apply(params_i, obs, action)

    def chain(self, state: LangevinState, i) -> dict:
        """Parameters of chain i (works with a traced index)."""
        return jax.tree.map(lambda x: x[i], state.params)

    def _update(self, state: LangevinState, sac_state: TrainState, batches: Batch):
        """One environment step's Langevin updates: L steps on each of k chains.

        Args:
          state: the ensemble.
          sac_state: the main agent (its target critic, policy and α give the target y).
          batches: Batch with leading axes (L, k, B): one minibatch per burn-in step and
            updated chain (L = ``burn_in``, k = ``chains``); (k, B) is taken as L = 1.

        Returns:
          (state, metrics) with metrics ``langevin_loss`` (mean over the k chains of the
          last burn-in step's loss) and ``langevin_noise_norm``.
        """
        cfg = self.config
        n, k = cfg.n_chains, cfg.chains
        batches = jax.tree.map(lambda x: jnp.asarray(x, F32), batches)
        if batches.reward.ndim == 2:
            batches = jax.tree.map(lambda x: x[None], batches)
        key, k_pick, k_target, k_noise = jax.random.split(state.key, 4)
        if k == n:  # every chain, in order: no gather or scatter
            params, opt = state.params, state.opt
        else:
            idx = jax.random.choice(k_pick, n, (k,), replace=False)
            params = jax.tree.map(lambda x: x[idx], state.params)
            opt = jax.tree.map(lambda x: x[idx], state.opt)

        def loss(p, batch, y):
            q = self.critic.apply(p, batch.obs, batch.action)  # (2, B)
            fit = jnp.mean((q - y) ** 2, axis=-1).sum()
            if cfg.prior_weight == 0.0:
                return fit
            return fit + cfg.prior_weight * sum(jnp.sum(w * w) for w in jax.tree.leaves(p))

        grad = jax.value_and_grad(loss)
        if cfg.chain_loop == "vmap":
            over_chains = jax.vmap(grad)
        else:
            over_chains = lambda *a: jax.lax.map(lambda x: grad(*x), a)  # noqa: E731
        step = lambda kn, p, g, o: noisy_adam_step(kn, p, g, o, self.tx, cfg.chain_lr,
                                                   cfg.inverse_temperature)

        def langevin_step(carry, inputs):  # one step of all k chains
            params, opt = carry
            batch, kt, kn = inputs
            # The targets of all k minibatches in one pass of the main networks (the same
            # networks for every chain): one (k B)-row batch, not k small ones.
            flat = jax.tree.map(lambda x: x.reshape((k * x.shape[1],) + x.shape[2:]), batch)
            y = jax.lax.stop_gradient(self.sac.soft_target(sac_state, flat, kt))
            losses, grads = over_chains(params, batch, y.reshape(k, -1))
            params, opt, noise_norm = jax.vmap(step)(jax.random.split(kn, k), params, grads,
                                                     opt)
            return (params, opt), (losses, noise_norm)

        steps = batches.reward.shape[0]
        if steps == 1:  # keys as without burn-in (one step: no scan)
            (params, opt), (losses, noise_norm) = langevin_step(
                (params, opt), (jax.tree.map(lambda x: x[0], batches), k_target, k_noise))
        else:
            (params, opt), (losses, noise_norm) = jax.lax.scan(
                langevin_step, (params, opt),
                (batches, jax.random.split(k_target, steps), jax.random.split(k_noise, steps)))
            losses, noise_norm = losses[-1], noise_norm[-1]
        if k == n:
            new = LangevinState(params=params, opt=opt, key=key)
        else:
            scatter = lambda full, part: full.at[idx].set(part)
            new = LangevinState(params=jax.tree.map(scatter, state.params, params),
                                opt=jax.tree.map(scatter, state.opt, opt), key=key)
        return new, {"langevin_loss": jnp.mean(losses),
                     "langevin_noise_norm": jnp.mean(noise_norm)}

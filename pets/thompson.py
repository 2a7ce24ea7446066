"""The Thompson-sampling action of PETS: pick one Langevin chain, maximise its Q(x, ·).

With probability ε (``epsilon_at``: constant, or linearly decayed to 0 by a given step) the
agent acts by Thompson sampling (paper Sec. 3.4, Algorithm 1): draw one chain
``i ~ Uniform{1..n}`` (Sec. 3.2) and approximately solve ``max_a Q_i(x, a)`` (Eq. 2) from
policy samples; otherwise it acts with SAC. ``Q_i`` is the mean of chain i's twin heads
(a public fork maximises q1 + q2, the same maximiser).

Both searches work in the *pre-tanh* space ``u ∈ R^m``, ``a = tanh(u)``, like the policy:
the box ``(-1, 1)^m`` needs no projection there, and the policy's samples are Gaussian.

* ``adam_search`` — Eq. 12 with Adam (Sec. 3.3.2): ``n_init`` starts drawn from the policy
  (App. B.3), ``n_grad_steps`` Adam steps of size ``lr`` on ``-Q_i(x, tanh(u))`` each.
* ``dbas_search`` — Algorithm 2 (App. B.1, Brookes & Listgarten 2018): the set starts as
  ``M`` policy samples; each iteration fits a Gaussian mixture by EM to the set
  (``fit_gmm``, warm-started from the previous iteration's mixture), draws ``M`` new
  samples from it, scores them with ``Q_i`` and keeps all but the ``q`` fraction of
  least-performing ones (a hard cut; the original DbAS weights by a survival function). A
  fixed number of iterations replaces "while not converged", so the whole search is one
  jitted program with static shapes.

Which candidate is returned (``select``): the paper's Algorithm 2 returns "set_0" — an
element of the final retained set, unspecified; Sec. 3.3.1 says "one of the actions in
A_n". Our default ``"chain"`` returns the best candidate (final Adam iterates, or final
elites plus the best sample seen) under the chosen chain ``Q_i``: the Thompson-sampling
argmax of Eq. 2. ``"critic"`` ranks them by the main SAC critic ``min_j Q_j`` instead, as a
public fork's gradient-ascent branch does; ``"log-prob"`` returns the candidate with the
highest policy log-probability log π(a|x), as that fork's DBAS branch does (the elite the
policy finds most plausible). The number of mixture components (``dbas_components``) is not
given by the paper; that fork uses 10, our default 5.
"""
from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
import optax

from lab import validation as v

from .networks import tanh_gaussian_log_prob
from .precision import jit

_LOG_2PI = np.float32(math.log(2.0 * math.pi))  # a float32 constant in every mode

__all__ = ["ThompsonConfig", "epsilon_at", "adam_search", "GMM", "fit_gmm",
           "gmm_sample", "init_gmm", "dbas_search", "ThompsonActor", "METHODS", "SELECTS"]

F32 = jnp.float32
METHODS = ("adam", "dbas")
SELECTS = ("chain", "critic", "log-prob")
COVARIANCES = ("full", "diag")
# Ridge added to every mixture covariance, in pre-tanh units: keeps the Cholesky factor
# defined when a component collapses onto a few elites.
COV_RIDGE = 1e-3


@dataclasses.dataclass(frozen=True)
class ThompsonConfig:
    """The ε-Thompson-sampling action (PETS-specific hyperparameters, App. B.2).

    Attributes:
      epsilon: ε, probability of a Thompson-sampling action, in [0, 1].
      epsilon_decay_until: None for a constant ε; else the environment step (>= 1) by which
        ε has decayed linearly to 0, ε_t = ε (1 - t / t_end)⁺ (a public fork's schedule).
      action_search: "adam" (gradient ascent, Sec. 3.3.2) or "dbas" (Algorithm 2).
      n_init: policy samples that start the Adam search (integer >= 1).
      n_grad_steps: Adam steps per start (integer >= 0); the paper's "steps".
      grad_lr: Adam step size η' of the ascent (> 0).
      dbas_samples: M, samples per DBAS iteration (integer >= 2; the paper's 1000).
      dbas_quantile: q, the fraction of least-performing samples discarded, in (0, 1)
        (the paper's 0.9); at least one sample is always kept.
      dbas_iterations: DBAS iterations (integer >= 1; the paper's 10-20).
      dbas_components: Gaussians in the mixture (integer >= 1).
      dbas_em_steps: EM iterations per fit (integer >= 1; warm-started, so a few suffice).
      dbas_covariance: "full" or "diag" covariance of each mixture component.
      select: which candidate is returned: "chain" (best under the chosen chain; default),
        "critic" (best under the main SAC critic) or "log-prob" (highest policy
        log-probability); see the module docstring.
    """

    epsilon: float = 0.4
    epsilon_decay_until: Optional[int] = None
    action_search: str = "adam"
    n_init: int = 10
    n_grad_steps: int = 40
    grad_lr: float = 0.01
    dbas_samples: int = 1000
    dbas_quantile: float = 0.9
    dbas_iterations: int = 15
    dbas_components: int = 5
    dbas_em_steps: int = 3
    dbas_covariance: str = "full"
    select: str = "chain"

    def __post_init__(self):
        c = "ThompsonConfig"
        v.in_range(c, "epsilon", self.epsilon, 0.0, 1.0)
        if self.epsilon_decay_until is not None:
            v.integer(c, "epsilon_decay_until", self.epsilon_decay_until, 1)
        v.choice(c, "action_search", self.action_search, METHODS)
        v.integer(c, "n_init", self.n_init, 1)
        v.integer(c, "n_grad_steps", self.n_grad_steps, 0)
        v.positive(c, "grad_lr", self.grad_lr)
        v.integer(c, "dbas_samples", self.dbas_samples, 2)
        v.in_range(c, "dbas_quantile", self.dbas_quantile, 0.0, 1.0, lo_open=True,
                   hi_open=True)
        v.integer(c, "dbas_iterations", self.dbas_iterations, 1)
        v.integer(c, "dbas_components", self.dbas_components, 1)
        if self.dbas_components > self.dbas_elites:
            raise v.ConfigError(
                f"{c}.dbas_components must be in [1, {self.dbas_elites}] (the retained set "
                f"(1-q)M), got {self.dbas_components!r}")
        v.integer(c, "dbas_em_steps", self.dbas_em_steps, 1)
        v.choice(c, "dbas_covariance", self.dbas_covariance, COVARIANCES)
        v.choice(c, "select", self.select, SELECTS)

    @property
    def dbas_elites(self) -> int:
        """Size of the retained set, max(1, round((1 - q) M))."""
        return max(1, int(round((1.0 - self.dbas_quantile) * self.dbas_samples)))


def epsilon_at(config: ThompsonConfig, step: int) -> float:
    """ε at environment step ``step`` (constant, or ε (1 - t/t_end)⁺)."""
    if config.epsilon_decay_until is None:
        return config.epsilon
    return config.epsilon * max(0.0, 1.0 - step / config.epsilon_decay_until)


# --------------------------------------------------------------------------------------
# Gradient ascent (Eq. 12) with Adam in pre-tanh space
# --------------------------------------------------------------------------------------


def adam_search(q_fn, u0, n_steps: int, lr: float):
    """Adam ascent of ``Q(tanh(u))`` from each start.

    The objective is summed over starts; Adam is elementwise, so the starts evolve exactly
    as independent searches would.

    Args:
      q_fn: actions (N, m) in (-1, 1) -> values (N,).
      u0: (N, m) pre-tanh starts.
      n_steps: Adam steps (static).
      lr: Adam step size.

    Returns:
      (u (N, m) final iterates, q (N,) their values).
    """
    tx = optax.adam(lr)

    def neg(u):
        return -jnp.sum(q_fn(jnp.tanh(u)))

    def body(carry, _):
        u, opt = carry
        g = jax.grad(neg)(u)
        upd, opt = tx.update(g, opt, u)
        return (optax.apply_updates(u, upd), opt), None

    (u, _), _ = jax.lax.scan(body, (u0, tx.init(u0)), None, length=n_steps)
    return u, q_fn(jnp.tanh(u))


# --------------------------------------------------------------------------------------
# Gaussian mixture by EM, and DBAS (Algorithm 2)
# --------------------------------------------------------------------------------------


class GMM(NamedTuple):
    """A K-component Gaussian mixture on R^m.

    Attributes:
      log_weights: (K,) log mixing weights (log-sum-exp 0).
      means: (K, m).
      chols: (K, m, m) lower Cholesky factors of the covariances.
    """

    log_weights: jax.Array
    means: jax.Array
    chols: jax.Array


def _component_log_probs(gmm: GMM, x):
    """log w_k + log N(x_n | μ_k, Σ_k): (N, m) -> (N, K)."""
    m = x.shape[-1]
    diff = x[None, :, :] - gmm.means[:, None, :]  # (K, N, m)
    # z = L⁻¹ (x - μ) per component: ‖z‖² is the Mahalanobis distance.
    z = jax.vmap(lambda L, d: jax.scipy.linalg.solve_triangular(L, d.T, lower=True).T)(
        gmm.chols, diff)
    log_det = 2.0 * jnp.sum(jnp.log(jnp.diagonal(gmm.chols, axis1=-2, axis2=-1)), axis=-1)
    log_n = -0.5 * (jnp.sum(z * z, axis=-1) + log_det[:, None] + m * _LOG_2PI)
    return (gmm.log_weights[:, None] + log_n).T


def gmm_sample(key, gmm: GMM, n: int):
    """n samples (n, m)."""
    k_comp, k_noise = jax.random.split(key)
    comp = jax.random.categorical(k_comp, gmm.log_weights, shape=(n,))
    xi = jax.random.normal(k_noise, (n, gmm.means.shape[-1]), dtype=gmm.means.dtype)
    return gmm.means[comp] + jnp.einsum("nij,nj->ni", gmm.chols[comp], xi)


def init_gmm(key, x, n_components: int) -> GMM:
    """Means at ``n_components`` distinct random points of x (N, m); covariances that of x."""
    n, m = x.shape
    idx = jax.random.choice(key, n, (n_components,), replace=False)
    cov = jnp.cov(x, rowvar=False).reshape(m, m) + COV_RIDGE * jnp.eye(m, dtype=x.dtype)
    chol = jnp.linalg.cholesky(cov)
    return GMM(jnp.full((n_components,), -jnp.log(n_components), x.dtype), x[idx],
               jnp.broadcast_to(chol, (n_components, m, m)))


def fit_gmm(x, gmm: GMM, n_steps: int, covariance: str = "full") -> GMM:
    """``n_steps`` EM iterations on the points x (N, m), starting from ``gmm``.

    E-step: responsibilities r_nk ∝ w_k N(x_n | μ_k, Σ_k). M-step: w_k = mean_n r_nk,
    μ_k = Σ_n r_nk x_n / N_k, Σ_k = Σ_n r_nk (x_n - μ_k)(x_n - μ_k)ᵀ / N_k + ridge·I (the
    off-diagonal zeroed for "diag"). A component that loses all its points keeps its mean
    and covariance (guarded division) with weight ~0.
    """
    m = x.shape[-1]
    eye = jnp.eye(m, dtype=x.dtype)

    def em(g: GMM, _):
        log_r = _component_log_probs(g, x)
        r = jnp.exp(log_r - jax.nn.logsumexp(log_r, axis=-1, keepdims=True))  # (N, K)
        nk = jnp.sum(r, axis=0)  # (K,)
        safe = jnp.maximum(nk, 1e-8)
        means = jnp.where(nk[:, None] > 1e-8, (r.T @ x) / safe[:, None], g.means)
        diff = x[None, :, :] - means[:, None, :]  # (K, N, m)
        cov = jnp.einsum("nk,kni,knj->kij", r, diff, diff) / safe[:, None, None]
        if covariance == "diag":
            cov = cov * eye
        old = jnp.einsum("kij,klj->kil", g.chols, g.chols)
        cov = jnp.where(nk[:, None, None] > 1e-8, cov, old) + COV_RIDGE * eye
        log_w = jnp.log(safe) - jnp.log(jnp.sum(safe))
        return GMM(log_w, means, jnp.linalg.cholesky(cov)), None

    gmm, _ = jax.lax.scan(em, gmm, None, length=n_steps)
    return gmm


def dbas_search(key, q_fn, u_init, config: ThompsonConfig):
    """Algorithm 2 in pre-tanh space.

    Args:
      key: PRNG key (component initialisation and the samples of every iteration).
      q_fn: actions (N, m) -> values (N,) (the oracle O of Algorithm 2).
      u_init: (M0, m) the initial set x_init (policy samples in pre-tanh space).
      config: M = dbas_samples, q = dbas_quantile, iterations, components, EM steps.

    Returns:
      (candidates (E + 1, m): the final retained set and the best sample seen, their values
      (E + 1,) under q_fn, the final GMM).
    """
    cfg = config
    n_elite = cfg.dbas_elites
    k_init, k_loop = jax.random.split(key)
    # Line 6 on x_init, with the mixture initialised from it; later fits warm-start.
    gmm = fit_gmm(u_init, init_gmm(k_init, u_init, cfg.dbas_components), cfg.dbas_em_steps,
                  cfg.dbas_covariance)
    m = u_init.shape[-1]

    def iteration(carry, k):
        gmm, best_u, best_q = carry
        u = gmm_sample(k, gmm, cfg.dbas_samples)  # line 7
        q = q_fn(jnp.tanh(u))  # line 8
        top_q, top_i = jax.lax.top_k(q, n_elite)  # line 9: drop the q-fraction worst
        elite = u[top_i]
        better = top_q[0] > best_q
        best_u = jnp.where(better, elite[0], best_u)
        best_q = jnp.where(better, top_q[0], best_q)
        gmm = fit_gmm(elite, gmm, cfg.dbas_em_steps, cfg.dbas_covariance)  # next line 6
        return (gmm, best_u, best_q), (elite, top_q)

    init = (gmm, jnp.zeros((m,), u_init.dtype), jnp.asarray(-jnp.inf, u_init.dtype))
    keys = jax.random.split(k_loop, cfg.dbas_iterations)
    (gmm, best_u, best_q), (elites, elite_q) = jax.lax.scan(iteration, init, keys)
    cands = jnp.concatenate([elites[-1], best_u[None]], axis=0)
    return cands, jnp.concatenate([elite_q[-1], best_q[None]]), gmm


# --------------------------------------------------------------------------------------
# The acting rule
# --------------------------------------------------------------------------------------


class ThompsonInfo(NamedTuple):
    """Diagnostics of one Thompson action (scalars).

    Attributes:
      chain: index of the chosen chain.
      q_start: best Q_i over the policy samples that started the search.
      q_found: Q_i of the returned action.
    """

    chain: jax.Array
    q_start: jax.Array
    q_found: jax.Array


class _Policy(NamedTuple):
    """The part of the learner's state the search reads."""
    actor_params: object
    critic_params: object


class _Chains(NamedTuple):
    """The part of the ensemble's state the search reads (``LangevinCritics.chain``)."""
    params: object


class ThompsonActor:
    """``act(key, sac_state, ens_state, obs (d,), extra=None, chain=None) -> (action (m,),
    ThompsonInfo)``,
    jitted.

    ``extra`` (m,), if given, is one more candidate action in (-1, 1) added to the policy
    samples: an Adam start, or a member of DBAS's initial set (PETS-POMP passes the D3P
    planner's action there, ``pets.pomp``). ``chain``, if given, is the chain to maximise
    instead of a uniformly drawn one (the key is split the same way either way).
    """

    def __init__(self, config: ThompsonConfig, sac, critics):
        self.config = config
        self.sac = sac
        self.critics = critics
        self._program = jit(self._act)

    def act(self, key, sac_state, ens_state, obs, extra=None, chain=None):
        """The jitted search, given only the parameters it reads: the policy's (and the main
        critic's for ``select="critic"``) and the chains'. The same program on the same
        numbers as passing the whole states, bit for bit, without flattening and checking
        their optimiser states at every call (``benchmarks/pets_search_speed.py``)."""
        critic = sac_state.critic_params if self.config.select == "critic" else None
        return self._program(key, _Policy(sac_state.actor_params, critic),
                             _Chains(ens_state.params), obs, extra, chain)

    def _act(self, key, sac_state, ens_state, obs, extra=None, chain=None):
        cfg = self.config
        obs = jnp.asarray(obs, F32)
        k_chain, k_policy, k_search = jax.random.split(key, 3)
        if chain is None:  # §3.2: a chain per action decision
            i = jax.random.randint(k_chain, (), 0, self.critics.config.n_chains, jnp.int32)
        else:              # a chain the caller committed to (pets.explore)
            i = jnp.asarray(chain, jnp.int32)
        params_i = self.critics.chain(ens_state, i)

        def q_chain(a):  # (N, m) -> (N,): mean of chain i's twin heads
            x = jnp.broadcast_to(obs, a.shape[:-1] + obs.shape)
            return self.critics.critic.apply(params_i, x, a).mean(0)

        def q_main(a):  # the main SAC critic, min over its twin heads
            x = jnp.broadcast_to(obs, a.shape[:-1] + obs.shape)
            return self.sac.critic.apply(sac_state.critic_params, x, a).min(0)

        n_start = cfg.n_init if cfg.action_search == "adam" else cfg.dbas_samples
        mean, log_std = self.sac.actor.apply(sac_state.actor_params, obs)
        xi = jax.random.normal(k_policy, (n_start,) + mean.shape, dtype=F32)
        u0 = mean + jnp.exp(log_std) * xi  # pre-tanh policy samples (App. B.3)
        if extra is not None:  # the clip keeps arctanh finite at the box's faces
            u_extra = jnp.arctanh(jnp.clip(jnp.asarray(extra, F32), -1 + 1e-6, 1 - 1e-6))
            u0 = jnp.concatenate([u0, u_extra[None]], axis=0)
        q_start = jnp.max(q_chain(jnp.tanh(u0)))

        if cfg.action_search == "adam":
            cands, q_cands = adam_search(q_chain, u0, cfg.n_grad_steps, cfg.grad_lr)
        else:
            cands, q_cands, _ = dbas_search(k_search, q_chain, u0, cfg)
        actions = jnp.tanh(cands)
        if cfg.select == "chain":
            score = q_cands
        elif cfg.select == "critic":
            score = q_main(actions)
        else:  # log π of each candidate, from its pre-tanh value
            score = tanh_gaussian_log_prob(mean, log_std, cands)
        best = jnp.argmax(score)
        return actions[best], ThompsonInfo(i, q_start, q_cands[best])

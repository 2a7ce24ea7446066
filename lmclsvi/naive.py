"""Reference regression that recomputes Eq. 17 over all past data: for tests and benchmarks.

It keeps every transition (a buffer of K episodes) and, at every LMC step, evaluates

    grad L_h^k(w) = 2 sum_{tau<k} (phi_tau^T w - r_tau - V_{h+1}(x'_tau)) phi_tau + 2 lambda w

from scratch, and Lambda_h^k from scratch for eta_k and kappa_k: the cost of an episode grows
with k. ``episode.make_agent(..., regression=FullHistory(...))`` swaps it in for the sufficient
statistics; with the same keys the trajectories agree to rounding (the sums are ordered
differently), which is what ``tests/test_algorithm3.py`` checks.
"""

from __future__ import annotations

from typing import NamedTuple

from .jax64 import jax, jnp


class History(NamedTuple):
    """phi (K, H, d), reward (K, H), next_state (K, H) int; count = episodes stored."""

    phi: jax.Array
    reward: jax.Array
    next_state: jax.Array
    count: jax.Array


class FullHistory:
    """Same interface as ``stats.SufficientStatistics``, recomputing over all past data."""

    def __init__(self, horizon: int, feature_dim: int, n_states: int, regularization: float,
                 n_episodes: int):
        self.H, self.d, self.S = horizon, feature_dim, n_states
        self.regularization, self.K = regularization, n_episodes

    def init(self) -> History:
        return History(jnp.zeros((self.K, self.H, self.d)), jnp.zeros((self.K, self.H)),
                       jnp.zeros((self.K, self.H), dtype=jnp.int64), jnp.asarray(0))

    def add_episode(self, data: History, phis, rewards, next_states, k):
        return History(data.phi.at[k].set(phis), data.reward.at[k].set(rewards),
                       data.next_state.at[k].set(next_states), data.count + 1)

    def _past(self, data):
        return (jnp.arange(self.K) < data.count).astype(jnp.float64)        # (K,) mask tau < k

    def gram(self, data, h):
        phi = data.phi[:, h] * self._past(data)[:, None]
        return self.regularization * jnp.eye(self.d) + phi.T @ phi

    def targets(self, data, h, v_next):
        y = data.reward[:, h] + v_next[data.next_state[:, h]]
        return (data.phi[:, h] * (self._past(data) * y)[:, None]).sum(axis=0)

    def loss_grad(self, data, h, v_next):
        phi, mask = data.phi[:, h], self._past(data)
        y = data.reward[:, h] + v_next[data.next_state[:, h]]

        def grad(w):   # the loss of Eq. 17, differentiated term by term over all past data
            residual = (phi @ w - y) * mask
            return 2.0 * (phi.T @ residual) + 2.0 * self.regularization * w
        return grad

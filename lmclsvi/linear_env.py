"""A ``synthetic_mdps.LinearMDP`` seen from JAX: sampling episodes and exact policy values.

The agent only ever uses ``features`` (phi is known in a linear MDP) and, in theory mode, the
family's analytic action constants; ``theta`` and ``mu`` are used to *simulate* transitions
and to *evaluate* the committed policy exactly, never to learn.
"""

from __future__ import annotations

import copy

import numpy as np

from .jax64 import jax, jnp

from synthetic_mdps import LinearMDP
from synthetic_mdps.noise import NOISE_STREAM


def _array_attributes(feature_map) -> dict:
    """The feature map's array attributes (numpy, or jax / traced inside a program)."""
    return {k: v for k, v in vars(feature_map).items() if isinstance(v, (np.ndarray, jax.Array))}


class LinearEnv:
    """JAX view of a linear MDP. Steps h are 0-based (the paper's h is h + 1).

    Attributes:
        theta: (H, d), mu: (H, d, S) float64 arrays; initial_state: int scalar.
        n_states, horizon, feature_dim, action_dim: ints.
        feature_map: the family's ``FeatureMap`` (its methods accept ``xp=jnp``).

    One compiled program serves every instance of the same structure: ``arrays()`` are the
    instance's numbers (theta, mu, the initial state and the feature map's arrays), to pass to
    the program as arguments, and ``with_arrays(arrays)`` rebuilds the view around them inside
    it (traced). ``structure()`` is what the program depends on besides: the family's class,
    the sizes and the feature map's non-array attributes, and the kind of reward noise (its
    SIGMA is a number of ``arrays()``; without noise ``arrays()`` is what it always was).
    """

    def __init__(self, mdp: LinearMDP):
        self.theta = jnp.asarray(mdp.theta)
        self.mu = jnp.asarray(mdp.mu)
        self.initial_state = int(mdp.initial_state)
        self.feature_map = mdp.feature_map
        self.reward_noise = mdp.reward_noise.kind
        self.noise_sigma = jnp.asarray(mdp.reward_noise.sigma)
        self._set_sizes()

    def _set_sizes(self):
        self.horizon, self.feature_dim, self.n_states = self.mu.shape
        self.action_dim = self.feature_map.action_dim
        self.states = jnp.arange(self.n_states)

    def arrays(self) -> dict:
        """The instance's numbers: a pytree of arrays (the compiled program's argument)."""
        out = dict(theta=self.theta, mu=self.mu, initial_state=jnp.asarray(self.initial_state),
                   feature_map=_array_attributes(self.feature_map))
        if self.reward_noise == "gaussian":
            out["noise_sigma"] = self.noise_sigma
        return out

    def structure(self) -> tuple:
        """Everything but ``arrays()`` that a program built on this view depends on (hashable)."""
        arrays = _array_attributes(self.feature_map)
        fm = tuple(sorted((k, v) for k, v in vars(self.feature_map).items() if k not in arrays))
        shapes = jax.tree_util.tree_map(lambda x: (np.shape(x), np.asarray(x).dtype.str),
                                        self.arrays())
        return (type(self.feature_map), fm, str(shapes), self.reward_noise)

    def with_arrays(self, arrays: dict) -> "LinearEnv":
        """The same view with the numbers ``arrays`` (e.g. traced arguments of a program)."""
        env = copy.copy(self)
        env.feature_map = copy.copy(self.feature_map)
        vars(env.feature_map).update(arrays["feature_map"])
        env.theta, env.mu, env.initial_state = (arrays["theta"], arrays["mu"],
                                                arrays["initial_state"])
        env.noise_sigma = arrays.get("noise_sigma", self.noise_sigma)
        env._set_sizes()
        return env

    @property
    def maximizes_in_program(self) -> bool:
        """Whether ``maximize`` is a closed form inside the program (no host callback), so a
        diagnostic can afford it at every step of every episode."""
        return getattr(self.feature_map, "maximize_actions", None) is not None

    def maximize(self, w):
        """The family's certified argmax of a -> phi(x, a)^T w for every state: actions (S, m).

        A family whose argmax is a closed form written for any array module
        (``maximize_actions(w, xp)``, e.g. pl-curved's) runs it inside the program; otherwise a
        host callback (``FeatureMap.maximize`` is numpy), with the feature map's arrays
        travelling with ``w`` as operands, so the same program works for any instance."""
        in_program = getattr(self.feature_map, "maximize_actions", None)
        if in_program is not None:
            a = in_program(w, xp=jnp)
            return jnp.broadcast_to(a, (self.n_states, self.action_dim))
        host_arrays = _array_attributes(self.feature_map)
        template = self.feature_map

        def on_host(w_host, arrays_host):
            fm = copy.copy(template)
            vars(fm).update({k: np.asarray(v) for k, v in arrays_host.items()})
            return fm.maximize(np.asarray(w_host)).actions

        shape = jax.ShapeDtypeStruct((self.n_states, self.action_dim), jnp.float64)
        return jax.pure_callback(on_host, shape, w, host_arrays, vmap_method="sequential")

    def features(self, x, a):
        """phi(x, a): x int (...,), a (..., m) -> (..., d)."""
        return self.feature_map.features(x, a, xp=jnp)

    def lipschitz(self, w):
        """Analytic gradient-Lipschitz constant of a -> phi(x, a)^T w for every state: (S,)."""
        return self.feature_map.lipschitz_bound(w, x=self.states, xp=jnp)

    def policy_values(self, actions):
        """Exact V^pi (H+1, S) of the deterministic Markov policy ``actions`` (H, S, m).

        V_h(x) = phi(x, pi_h(x))^T (theta_h + mu_h V_{h+1}): the JAX twin of
        ``synthetic_mdps.policy_values`` (tests check they agree).
        """
        phi = self.features(self.states[None, :], actions)                # (H, S, d)

        def backward(v_next, h):
            v = phi[h] @ (self.theta[h] + self.mu[h] @ v_next)
            return v, v

        _, vs = jax.lax.scan(backward, jnp.zeros(self.n_states), jnp.arange(self.horizon)[::-1])
        return jnp.concatenate([vs[::-1], jnp.zeros((1, self.n_states))])

    def rollout(self, key, actions):
        """One episode under ``actions`` (H, S, m) from the initial state.

        Returns states (H+1,) ints, features (H, d) of the visited (x_h, a_h), rewards (H,).
        The next state is drawn from P_h(.|x, a) = phi^T mu_h. The rewards are what the agent
        observes: the mean r_h(x, a) = phi^T theta_h, with the MDP's reward noise on top
        (``observe``), drawn from its own key stream so the transitions do not change with it.
        """
        def forward(x, inputs):
            h, k = inputs
            phi = self.features(x, actions[h, x])
            reward = phi @ self.theta[h]
            p = phi @ self.mu[h]
            x_next = jax.random.categorical(k, jnp.log(jnp.maximum(p, 0.0)))
            return x_next, (x, phi, reward, x_next)

        keys = jax.random.split(key, self.horizon)
        x0 = jnp.asarray(self.initial_state)
        _, (xs, phis, rewards, x_next) = jax.lax.scan(forward, x0, (jnp.arange(self.horizon), keys))
        return jnp.concatenate([xs, x_next[-1:]]), phis, self.observe(key, rewards)

    def observe(self, key, mean_rewards):
        """The observed rewards (H,) given their means (H,) in [0, 1], by ``reward_noise``:
        "none" returns the means (and draws nothing), "bernoulli" a 0/1 draw with that mean,
        "gaussian" the mean plus sigma N(0, 1). The key is ``fold_in(key, NOISE_STREAM)``."""
        if self.reward_noise == "none":
            return mean_rewards
        k = jax.random.fold_in(key, NOISE_STREAM)
        if self.reward_noise == "bernoulli":
            p = jnp.clip(mean_rewards, 0.0, 1.0)              # rounding may leave [0, 1] by an ulp
            return jax.random.bernoulli(k, p).astype(mean_rewards.dtype)
        return mean_rewards + self.noise_sigma * jax.random.normal(k, mean_rewards.shape)


def optimal_initial_value(mdp: LinearMDP) -> tuple[float, float]:
    """(V*_1(x_1), gap_bound) from the certified planner, computed once per MDP."""
    from synthetic_mdps import optimal_values
    plan = optimal_values(mdp)
    return float(plan.V[0, mdp.initial_state]), float(plan.gap_bound)


__all__ = ["LinearEnv", "optimal_initial_value"]

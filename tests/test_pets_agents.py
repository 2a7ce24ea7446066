"""pets.agents: the deep-agent table's acting rules."""
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("optax")

from pets.agents import ActInputs, uniform_or_policy  # noqa: E402


class _Params(NamedTuple):
    actor_params: object


class _Policy:
    """A policy whose sample is a function of the key alone, far from uniform: tanh of
    0.6 + 0.1 N(0, 1) per dimension."""

    def sample_action(self, actor_params, obs, key):
        return jnp.tanh(0.6 + 0.1 * jax.random.normal(key, (3,)))


def _inputs(coin, epsilon, m=3):
    return ActInputs(_Policy(), None, _Params(None), None, None, np.zeros(4, np.float32), coin,
                     epsilon, m)


def test_eps_sac_takes_a_uniform_action_on_the_whole_box_from_its_own_generator():
    """At ε = 1 every action is an ε action: uniform on [-1, 1]^3 in every dimension
    (Kolmogorov-Smirnov, p > 0.001 each), not correlated with the policy's sample of the same
    key, the same whatever the key (it is drawn from the coin's generator, not the JAX key),
    and exactly the generator's ``uniform(-1, 1, m)`` right after its coin ``random()``."""
    from scipy import stats

    n, coin = 3000, np.random.default_rng(5)
    replay = np.random.default_rng(5)
    keys = jax.random.split(jax.random.key(0), n)
    actions = []
    for k in keys:
        a, explored = uniform_or_policy(k, _inputs(coin, 1.0))
        assert explored and a.dtype == np.float32 and a.shape == (3,)
        replay.random()
        np.testing.assert_array_equal(a, replay.uniform(-1.0, 1.0, 3).astype(np.float32))
        actions.append(a)
    actions = np.array(actions)
    policy = np.array(jax.vmap(lambda k: _Policy().sample_action(None, None, k))(keys))
    for j in range(3):
        assert stats.kstest(actions[:, j], "uniform", args=(-1.0, 2.0)).pvalue > 1e-3, j
        assert abs(np.corrcoef(actions[:, j], policy[:, j])[0, 1]) < 4 / np.sqrt(n), j
    a1, _ = uniform_or_policy(keys[0], _inputs(np.random.default_rng(9), 1.0))
    a2, _ = uniform_or_policy(keys[1], _inputs(np.random.default_rng(9), 1.0))
    np.testing.assert_array_equal(a1, a2)


def test_eps_sac_otherwise_acts_with_the_policy_after_one_coin():
    """At ε = 0 the action is the policy's sample of the key and the generator gave one coin;
    at ε = 0.3 about 30% of the actions are ε actions."""
    coin, replay = np.random.default_rng(1), np.random.default_rng(1)
    key = jax.random.key(4)
    a, explored = uniform_or_policy(key, _inputs(coin, 0.0))
    assert not explored
    np.testing.assert_array_equal(np.asarray(a), np.asarray(_Policy().sample_action(None, None,
                                                                                     key)))
    replay.random()
    assert coin.random() == replay.random()
    coin = np.random.default_rng(2)
    share = np.mean([uniform_or_policy(key, _inputs(coin, 0.3))[1] for _ in range(2000)])
    assert abs(share - 0.3) < 4 * np.sqrt(0.3 * 0.7 / 2000)

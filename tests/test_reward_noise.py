"""Reward noise (``synthetic_mdps.noise``): what the agents observe changes, the exact regret
and everything drawn from the other key streams do not."""

import numpy as np
import pytest

import synthetic_mdps as sm
from lmclsvi import AgentConfig
from lmclsvi.jax64 import jax, jnp
from lmclsvi.linear_env import LinearEnv
from lmclsvi.runner import run
from synthetic_mdps import noise

FAST = dict(lmc_steps=5, ascent_steps=5)


def _mdp(spec, **kw):
    return sm.make("pl-curved", seed=1, feature_dim=4, horizon=3, n_states=4,
                   reward_noise=spec, **kw)


@pytest.mark.parametrize("spec,parsed", [
    ("none", noise.RewardNoise("none")), ("bernoulli", noise.RewardNoise("bernoulli")),
    ("gaussian:0.25", noise.RewardNoise("gaussian", 0.25)),
    (" Gaussian:1e-1 ", noise.RewardNoise("gaussian", 0.1)),
    ("gaussian:0", noise.RewardNoise("gaussian", 0.0))])
def test_specs_parse(spec, parsed):
    assert noise.parse(spec) == parsed
    assert noise.parse(parsed.spec) == parsed                 # the recorded spec round-trips


@pytest.mark.parametrize("spec,match", [
    ("gauss", r"reward_noise must be 'none', 'bernoulli' or 'gaussian:SIGMA'"),
    ("gaussian", r"reward_noise must be 'none', 'bernoulli' or 'gaussian:SIGMA'"),
    (0.1, r"reward_noise must be .*got 0.1"),
    ("gaussian:-0.1", r"SIGMA of 'gaussian:SIGMA' must be a finite number >= 0, got '-0.1'"),
    ("gaussian:nan", r"SIGMA .* got 'nan'"), ("gaussian:inf", r"SIGMA .* got 'inf'"),
    ("gaussian:x", r"SIGMA .* got 'x'")])
def test_bad_specs_are_one_line_errors_naming_the_field(spec, match):
    with pytest.raises(sm.InvalidMDPError, match=match) as err:
        _mdp(spec)
    assert "\n" not in str(err.value)


def test_none_records_nothing_and_noise_changes_no_number_of_the_mdp():
    plain, quiet = sm.make("pl-curved", seed=1), sm.make("pl-curved", seed=1, reward_noise="none")
    assert plain.params == quiet.params and "reward_noise" not in plain.params
    loud = sm.make("pl-curved", seed=1, reward_noise="bernoulli")
    assert loud.params == {**plain.params, "reward_noise": "bernoulli"}
    assert np.array_equal(loud.theta, plain.theta) and np.array_equal(loud.mu, plain.mu)
    assert sm.optimal_values(loud).V[0, 0] == sm.optimal_values(plain).V[0, 0]


@pytest.mark.parametrize("spec", ["bernoulli", "gaussian:0.3"])
def test_observed_rewards_have_the_mean_and_the_variance_of_their_law(spec):
    env = LinearEnv(_mdp(spec))
    mean = jnp.array([0.1, 0.5, 0.9])
    keys = jax.random.split(jax.random.key(0), 20000)
    draws = np.asarray(jax.vmap(lambda k: env.observe(k, mean))(keys))
    var = np.asarray(mean * (1 - mean)) if spec == "bernoulli" else np.full(3, 0.09)
    np.testing.assert_allclose(draws.mean(0), mean, atol=4 * np.sqrt(var.max() / 20000))
    np.testing.assert_allclose(draws.var(0), var, rtol=0.05)
    if spec == "bernoulli":
        assert set(np.unique(draws)) == {0.0, 1.0}            # bounded rewards: {0, 1}
    assert np.array_equal(np.asarray(LinearEnv(_mdp("none")).observe(keys[0], mean)), mean)


def test_same_policies_same_exact_regret_with_and_without_noise():
    """``random`` commits to policies that do not depend on what it observes: its exact regret
    is the same, bit for bit, under every noise, since noise changes no V* and no V^pi; the
    learning agent observes something else and so commits to other policies."""
    random = AgentConfig(agent="random")
    base = run(_mdp("none"), random, 30, (0, 1), progress=False).regret
    for spec in ("bernoulli", "gaussian:0.5"):
        assert np.array_equal(run(_mdp(spec), random, 30, (0, 1), progress=False).regret, base)
    alg3 = AgentConfig(agent="lmc-lsvi", **FAST)
    quiet = run(_mdp("none"), alg3, 30, (0,), progress=False).regret
    loud = run(_mdp("bernoulli"), alg3, 30, (0,), progress=False).regret
    assert not np.array_equal(quiet, loud)                     # the negative control


def test_noise_has_its_own_key_stream():
    """gaussian:0 observes the means, so if the noise drew from the transitions' keys its runs
    would differ from none's; they are the same bit for bit, while gaussian:0.3 (same keys for
    the transitions) makes the learner's observations, and so its regret, differ."""
    alg3 = AgentConfig(agent="lmc-lsvi", **FAST)
    quiet = run(_mdp("none"), alg3, 40, (0, 3), progress=False).regret
    assert np.array_equal(run(_mdp("gaussian:0"), alg3, 40, (0, 3), progress=False).regret, quiet)
    env = LinearEnv(_mdp("gaussian:0.3"))
    actions = jnp.zeros((3, 4, 1))
    states, _, _ = env.rollout(jax.random.key(7), actions)
    states_quiet, _, _ = LinearEnv(_mdp("none")).rollout(jax.random.key(7), actions)
    assert np.array_equal(np.asarray(states), np.asarray(states_quiet))


def test_posterior_inverse_temperature():
    # exp(-beta L) has covariance (2 beta Lambda)^-1 = s^2 Lambda^-1 at beta = 1 / (2 s^2).
    assert noise.posterior_inverse_temperature(0.25) == 2.0
    with pytest.raises(ValueError):
        noise.posterior_inverse_temperature(0.0)


@pytest.mark.parametrize("spec", ["bernoulli", "gaussian:0.3"])
def test_observed_rewards_are_the_draw_of_the_folded_key_exactly(spec):
    """An episode's observed rewards are the draw of its law from ``fold_in(key, 0x6E6F6973)``
    ("nois") given the means phi^T theta_h of the visited pairs (bit for bit up to the last
    bits of the means, which the test recomputes):
    not from the episode key itself, nor from another fold, nor from a per-step key of the
    transitions (each of which agrees with the means' law, so only the exact stream tells)."""
    env = LinearEnv(_mdp(spec))
    actions = jnp.linspace(-0.8, 0.8, 3 * 4).reshape(3, 4, 1)
    keys = jax.random.split(jax.random.key(11), 64)

    def episode(key):
        _, phis, observed = env.rollout(key, actions)
        return phis, observed

    phis, observed = jax.vmap(episode)(keys)
    means = jnp.einsum("khd,hd->kh", phis, env.theta)

    def law(k, mean):
        if spec == "bernoulli":
            return jax.random.bernoulli(k, jnp.clip(mean, 0.0, 1.0)).astype(mean.dtype)
        return mean + 0.3 * jax.random.normal(k, mean.shape)

    assert noise.NOISE_STREAM == 0x6E6F6973
    folded = jax.vmap(lambda k, m: law(jax.random.fold_in(k, 0x6E6F6973), m))(keys, means)
    np.testing.assert_allclose(np.asarray(observed), np.asarray(folded), rtol=0, atol=1e-12)
    wrong = {"the episode key": jax.vmap(law)(keys, means),
             "another fold": jax.vmap(lambda k, m: law(jax.random.fold_in(k, 1), m))(keys, means),
             "the first step's key": jax.vmap(
                 lambda k, m: law(jax.random.split(k, 3)[0], m))(keys, means)}
    for name, draw in wrong.items():
        assert np.abs(np.asarray(observed) - np.asarray(draw)).max() > 1e-3, name

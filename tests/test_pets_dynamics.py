"""The dynamics ensemble (pets.dynamics) and the termination functions (pets.termination)."""
from __future__ import annotations

import numpy as np
import pytest

jax = pytest.importorskip("jax")
pytest.importorskip("flax")

import jax.numpy as jnp  # noqa: E402

from lab import validation as v  # noqa: E402
from pets.dynamics import Dynamics, DynamicsConfig, split_holdout  # noqa: E402
from pets.termination import TERMINATIONS, termination_fn  # noqa: E402

D, M = 3, 2
SIGMA = np.array([0.1, 0.1, 0.2, 0.15], np.float32)  # noise std of (r, Δs_1..3)


def _linear_gaussian(seed: int, n: int):
    """s' = s + A s + B a + ε_s,  r = c·s + ε_r, with known diagonal noise SIGMA."""
    rng = np.random.default_rng(seed)
    A = np.array([[0.1, -0.2, 0.0], [0.0, 0.3, 0.1], [-0.1, 0.0, 0.2]], np.float32)
    Bm = np.array([[0.5, 0.0], [0.0, -0.4], [0.3, 0.3]], np.float32)
    c = np.array([0.3, -0.2, 0.1], np.float32)
    s = rng.normal(size=(n, D)).astype(np.float32)
    a = rng.uniform(-1, 1, size=(n, M)).astype(np.float32)
    eps = rng.normal(size=(n, D + 1)).astype(np.float32) * SIGMA
    r = s @ c + eps[:, 0]
    s2 = s + s @ A.T + a @ Bm.T + eps[:, 1:]
    return s, a, r, s2


# Tiny members and a larger step than MBPO's 1e-3 so that the fit converges in seconds;
# every improvement counts (MBPO's 1% rule stops while the variance head still lags).
CFG = DynamicsConfig(ensemble_size=3, elites=2, model_hidden=(32, 32),
                     weight_decays=(2.5e-5, 5e-5, 1e-4), model_lr=3e-3, improvement=0.0,
                     patience=10, max_epochs=200)
N = 3000


@pytest.fixture(scope="module")
def fitted():
    s, a, r, s2 = _linear_gaussian(0, N)
    dyn = Dynamics(CFG, D, M, capacity=N)
    state = dyn.init(jax.random.PRNGKey(0))
    state, info = dyn.train(state, jax.random.PRNGKey(1), np.random.default_rng(2), s, a, r, s2)
    return dyn, state, info


def test_fits_linear_gaussian_system(fitted):
    dyn, state, info = fitted
    # Fresh test data from the same system: the model's NLL per dimension is within 0.1 nat
    # of the true noise's entropy, and its predicted variances within 20% of SIGMA².
    s, a, r, s2 = _linear_gaussian(1, 2000)
    mu, logvar = dyn.predict(state, s, a)
    y = np.concatenate([r[:, None], s2 - s], -1)
    var = np.exp(np.asarray(logvar))
    nll = 0.5 * ((np.asarray(mu) - y) ** 2 / var + np.log(var) + np.log(2 * np.pi))
    entropy = 0.5 * np.log(2 * np.pi * np.e * SIGMA ** 2)
    for e in np.asarray(state.elites):
        assert abs(nll[e].mean() - entropy.mean()) < 0.1, (e, nll[e].mean(), entropy.mean())
        ratio = var[e].mean(0) / SIGMA ** 2
        assert np.all(np.abs(ratio - 1) < 0.2), ratio
    assert int(info.epochs) >= CFG.patience + 1  # early stopping ran, not a single epoch


def test_elites_are_lowest_holdout_mse(fitted):
    dyn, state, _ = fitted
    # Recompute each member's holdout MSE from the same split, with predict.
    s, a, r, s2 = _linear_gaussian(0, N)
    _, ho = split_holdout(np.random.default_rng(2), N, CFG.holdout_ratio, CFG.max_holdout)
    assert len(ho) == 600
    mu, _ = dyn.predict(state, s[ho], a[ho])
    y = np.concatenate([r[ho, None], s2[ho] - s[ho]], -1)
    mse = ((np.asarray(mu) - y) ** 2).mean(axis=(1, 2))
    np.testing.assert_allclose(mse, np.asarray(state.holdout_mse), rtol=1e-4)
    assert set(np.asarray(state.elites).tolist()) == set(np.argsort(mse)[:CFG.elites].tolist())
    assert mse[np.asarray(state.elites)].max() <= np.delete(mse, state.elites).min()


def test_shuffled_targets_do_not_fit():
    # Negative control: targets permuted against the inputs carry no signal; the held-out
    # NLL stays far above the true noise's entropy.
    s, a, r, s2 = _linear_gaussian(0, N)
    perm = np.random.default_rng(5).permutation(N)
    dyn = Dynamics(CFG, D, M, capacity=N)
    state = dyn.init(jax.random.PRNGKey(0))
    state, info = dyn.train(state, jax.random.PRNGKey(1), np.random.default_rng(2), s, a,
                            r[perm], s[perm] + (s2 - s)[perm])
    entropy = 0.5 * np.log(2 * np.pi * np.e * SIGMA ** 2).mean()
    assert float(np.min(info.holdout_nll)) > entropy + 0.5


def test_same_seed_same_bits_and_padding_invariance():
    s, a, r, s2 = _linear_gaussian(3, 500)
    cfg = DynamicsConfig(ensemble_size=2, elites=1, model_hidden=(8,), weight_decays=(0., 0.),
                         max_epochs=3)
    outs = []
    for cap in (500, 500, 800):  # a larger capacity (padding) must not change the numbers
        dyn = Dynamics(cfg, D, M, capacity=cap)
        st, info = dyn.train(dyn.init(jax.random.PRNGKey(0)), jax.random.PRNGKey(1),
                             np.random.default_rng(0), s, a, r, s2)
        outs.append(jax.tree.leaves(st.params))
        assert int(info.epochs) == 3
    for other in outs[1:]:
        for x, y in zip(outs[0], other):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_sample_step_draws_only_elites_and_mean_step_is_differentiable(fitted):
    dyn, state, _ = fitted
    s, a, *_ = _linear_gaussian(4, 256)
    s2, r, member = dyn.sample_step(state, jax.random.PRNGKey(0), s, a)
    assert s2.shape == (256, D) and r.shape == (256,)
    assert set(np.asarray(member).tolist()) <= set(np.asarray(state.elites).tolist())
    # Jacobian of the mean next state in the action equals B (the system is linear).
    jac = jax.jacfwd(lambda act: dyn.mean_step(state, state.elites[0], jnp.zeros(D), act)[0])(
        jnp.zeros(M))
    Bm = np.array([[0.5, 0.0], [0.0, -0.4], [0.3, 0.3]])
    np.testing.assert_allclose(np.asarray(jac), Bm, atol=0.1)


@pytest.mark.parametrize("field,value", [("elites", 8), ("ensemble_size", 0),
                                         ("weight_decays", (1e-4,)), ("holdout_ratio", 1.0),
                                         ("max_epochs", 0), ("model_lr", -1.0)])
def test_bad_config_one_line(field, value):
    with pytest.raises(v.ConfigError, match=field.split("[")[0]) as e:
        DynamicsConfig(**{field: value})
    assert "\n" not in str(e.value)


# -- termination functions against the real environments --------------------------------

gym = pytest.importorskip("gymnasium")

# (qpos index, thresholds) where the rule changes: perturbed states straddle each of them.
_EDGES = {
    "Hopper": [(1, (0.7,)), (2, (-0.2, 0.2))],
    "Walker2d": [(1, (0.8, 2.0)), (2, (-1.0, 1.0))],
    "Ant": [(2, (0.2, 1.0))],
    "Humanoid": [(2, (1.0, 2.0))],
    "InvertedPendulum": [(1, (-0.2, 0.2))],
    "InvertedDoublePendulum": [(1, (-0.6, 0.6))],
    "HalfCheetah": [],
    # Random actions never reach MountainCar's flag and Reacher never terminates: their rules
    # are checked on the terminating side by tests/test_pets_envs.py (a bang-bang controller).
    "MountainCarContinuous": [],
    "SparseReacher": [],
}
# The Gymnasium id behind a rule's name (the MuJoCo tasks are NAME-v5).
_GYM_IDS = {"MountainCarContinuous": "MountainCarContinuous-v0", "SparseReacher": "Reacher-v5"}


def _within_rounding_of_a_threshold(fn, obs, rel=1e-5):
    """(n,) bool: observations whose rule flips when every component is scaled by 1 ± rel,
    i.e. states within float32 rounding (relative 6e-8, grown by the rule's arithmetic) of a
    threshold, where the env's float64 rule and the model's float32 one may disagree."""
    up = np.asarray(fn(jnp.asarray(obs * (1 + rel), jnp.float32)))
    down = np.asarray(fn(jnp.asarray(obs * (1 - rel), jnp.float32)))
    return up != down


@pytest.mark.parametrize("name", sorted(TERMINATIONS))
def test_termination_agrees_with_env(name):
    env = gym.make(_GYM_IDS.get(name, f"{name}-v5"))
    rng = np.random.default_rng(0)
    fn = termination_fn(f"{name}-v5")           # the rule by its own name
    obs_list, flags = [], []
    env.reset(seed=0)
    env.action_space.seed(0)                        # the same actions in every run
    for _ in range(600 if _EDGES[name] else 1200):  # random-action rollouts
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        obs_list.append(obs), flags.append(term)
        if term or trunc:
            env.reset()
    u = env.unwrapped
    for i in range(600 if _EDGES[name] else 0):  # states on both sides of each threshold
        env.reset()
        idx, thresholds = _EDGES[name][i % len(_EDGES[name])]
        qpos, qvel = u.data.qpos.copy(), u.data.qvel.copy()
        qpos[idx] = thresholds[rng.integers(len(thresholds))] + rng.uniform(-0.05, 0.05)
        if name == "InvertedDoublePendulum":
            qpos[2] = rng.uniform(-0.6, 0.6)
        u.set_state(qpos, qvel)
        obs, _, term, _, _ = env.step(0.1 * env.action_space.sample())
        obs_list.append(obs), flags.append(term)
    env.close()
    flags, obs = np.array(flags), np.array(obs_list)
    # float32, as the model's predictions are (and whatever jax_enable_x64 is in this worker)
    pred = np.asarray(fn(jnp.asarray(obs, jnp.float32)))
    assert len(flags) >= 600
    # float32 rounding can flip a rule only within a hair of a threshold: CI once failed on one
    # of 1200 InvertedDoublePendulum states, terminated by the float32 rule and not by the env
    near = _within_rounding_of_a_threshold(fn, obs)
    assert near.mean() < 0.01
    np.testing.assert_array_equal(pred[~near], flags[~near])
    if _EDGES[name]:                     # a rule that can fire under these states
        assert 0 < flags.sum() < len(flags)  # both sides were visited: the test can fail

"""pets.sac / pets.networks: the update lowers TD error, scan equals a loop, densities."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("flax")
pytest.importorskip("optax")

from pets.networks import tanh_gaussian_log_prob  # noqa: E402
from pets.replay import Batch  # noqa: E402
from pets.sac import SAC, SACConfig  # noqa: E402
from lab.validation import ConfigError  # noqa: E402

TINY = dict(hidden=(32, 32), batch_size=64)


def _batch(rng, leading, d=4, m=2):
    obs = rng.normal(size=leading + (d,)).astype(np.float32)
    act = rng.uniform(-1, 1, size=leading + (m,)).astype(np.float32)
    rew = np.sin(obs[..., 0]) + act[..., 0]  # a learnable reward
    term = (rng.uniform(size=leading) < 0.1).astype(np.float32)
    return Batch(obs, act, rew.astype(np.float32), rng.normal(size=leading + (d,)).astype(
        np.float32), term)


def _plain(tree):
    """Typed PRNG keys as their raw uint32 data, so every leaf compares as an array."""
    def f(x):
        return jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else x
    return jax.tree.map(f, tree)


def _td_error(sac, state, batch):
    return float(sac.td_loss(state.critic_params, state, batch, jax.random.key(7)))


@pytest.mark.parametrize("lr, must_drop", [(1e-3, True), (1e-7, False)])
def test_update_lowers_td_error_on_a_fixed_batch(lr, must_drop):
    sac = SAC(SACConfig(critic_lr=lr, gradient_steps=50, **TINY), obs_dim=4, act_dim=2)
    state = sac.init(jax.random.key(0))
    one = _batch(np.random.default_rng(0), (64,))
    before = _td_error(sac, state, one)
    fixed = jax.tree.map(lambda x: np.broadcast_to(x, (50,) + x.shape), one)
    for _ in range(4):
        state, metrics = sac.update(state, fixed)
    after = _td_error(sac, state, one)
    assert np.isfinite(float(metrics["critic_loss"]))
    # Negative control: a critic that (almost) does not learn must not pass the same bar.
    assert (after < 0.3 * before) == must_drop, (before, after)


def test_scan_of_g_steps_equals_g_single_steps():
    sac = SAC(SACConfig(gradient_steps=3, **TINY), obs_dim=4, act_dim=2)
    state = sac.init(jax.random.key(1))
    batches = _batch(np.random.default_rng(1), (3, 64))
    scanned, _ = sac.update(state, batches)
    looped = state
    for g in range(3):
        looped, _ = sac.update_step(looped, jax.tree.map(lambda x: jnp.asarray(x[g]), batches))
    for a, b in zip(jax.tree.leaves(_plain(scanned)), jax.tree.leaves(_plain(looped))):
        np.testing.assert_allclose(np.asarray(a, np.float64), np.asarray(b, np.float64),
                                   rtol=1e-5, atol=1e-6)


def test_seeds_differ_and_twin_heads_differ():
    sac = SAC(SACConfig(**TINY), obs_dim=4, act_dim=2)
    a, b = sac.init(jax.random.key(0)), sac.init(jax.random.key(1))
    leaf_a = jax.tree.leaves(a.critic_params)[-1]
    assert leaf_a.shape[0] == 2 and leaf_a.dtype == jnp.float32
    assert not np.allclose(leaf_a[0], leaf_a[1])  # twin heads are independent
    assert not np.allclose(leaf_a, jax.tree.leaves(b.critic_params)[-1])
    assert sac.target_entropy == -2.0
    assert SAC(SACConfig(target_entropy=-1.0, **TINY), 4, 2).target_entropy == -1.0


def test_squashed_density_integrates_to_one_and_matches_change_of_variables():
    a = np.linspace(-1 + 1e-6, 1 - 1e-6, 200001)
    u = np.arctanh(a)
    mean, log_std = jnp.array([0.7]), jnp.array([np.log(1.3)])
    logp = np.asarray(tanh_gaussian_log_prob(mean, log_std, jnp.asarray(u[:, None])))
    assert abs(np.trapezoid(np.exp(logp), a) - 1.0) < 2e-3
    # p_a(a) = N(u; μ, σ²) / (1 - a²) at an interior point.
    i = 150000
    ref = np.exp(-0.5 * ((u[i] - 0.7) / 1.3) ** 2) / (1.3 * np.sqrt(2 * np.pi)) / (1 - a[i] ** 2)
    assert np.isclose(np.exp(logp[i]), ref, rtol=1e-4)


@pytest.mark.parametrize("kwargs, field", [
    (dict(gamma=1.0), "SACConfig.gamma must be in [0.0, 1.0)"),
    (dict(tau=0.0), "SACConfig.tau must be in (0.0, 1.0]"),
    (dict(batch_size=0), "SACConfig.batch_size must be an integer >= 1"),
    (dict(critic_lr=-1.0), "SACConfig.critic_lr must be a finite number > 0"),
    (dict(hidden=(256, 0)), "SACConfig.hidden must be"),
])
def test_bad_hyperparameters_give_one_line_errors(kwargs, field):
    with pytest.raises(ConfigError) as err:
        SACConfig(**kwargs)
    assert str(err.value).startswith(field) and "\n" not in str(err.value)

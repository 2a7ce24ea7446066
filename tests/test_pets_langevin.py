"""pets.langevin: noisy Adam = Adam at β = ∞, the noise law, ensemble members differ."""
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

pytest.importorskip("flax")

from pets.langevin import LangevinConfig, LangevinCritics, noisy_adam_step  # noqa: E402
from pets.replay import Batch  # noqa: E402
from pets.sac import SAC, SACConfig  # noqa: E402
from lab.validation import ConfigError  # noqa: E402


def _tree(key):
    k1, k2 = jax.random.split(key)
    return {"w": jax.random.normal(k1, (64, 32), jnp.float32),
            "b": jax.random.normal(k2, (500,), jnp.float32)}


def test_zero_noise_is_exactly_adam():
    lr = 1e-2
    tx = optax.adam(lr)
    params = _tree(jax.random.key(0))
    ref_params, ref_opt = params, tx.init(params)
    ours, opt = params, tx.init(params)
    for t in range(5):
        grads = _tree(jax.random.key(10 + t))
        upd, ref_opt = tx.update(grads, ref_opt, ref_params)
        ref_params = optax.apply_updates(ref_params, upd)
        ours, opt, noise_norm = noisy_adam_step(jax.random.key(t), ours, grads, opt, tx, lr,
                                                math.inf)
        assert float(noise_norm) == 0.0
    for a, b in zip(jax.tree.leaves(ours), jax.tree.leaves(ref_params)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("lr, beta", [(3e-4, 1e4), (1e-2, 10.0)])
def test_noise_spread_matches_sqrt_2_lr_over_beta(lr, beta):
    # With zero gradient Adam's update is exactly 0, so after t steps each weight is
    # w_0 + N(0, t · 2η/β): its spread must match the formula (and not, say, η/β or √η).
    tx = optax.adam(lr)
    params = jax.tree.map(jnp.zeros_like, _tree(jax.random.key(0)))
    zeros, opt = params, tx.init(params)
    steps = 4
    for t in range(steps):
        params, opt, _ = noisy_adam_step(jax.random.key(t), params, zeros, opt, tx, lr, beta)
    flat = np.concatenate([np.ravel(x) for x in jax.tree.leaves(params)])  # 2548 weights
    expected = math.sqrt(steps * 2 * lr / beta)
    assert abs(flat.mean()) < 4 * expected / math.sqrt(flat.size)
    assert abs(flat.std() / expected - 1) < 0.05  # 5% ≈ 3.6 standard errors of the std
    assert all(np.std(np.ravel(x)) > 0.8 * expected for x in jax.tree.leaves(params))


@functools.lru_cache(maxsize=None)  # shared by the tests: one compilation of the update
def _setup(n=4, k=2, beta=1e5, lr=3e-3):
    sac = SAC(SACConfig(hidden=(16, 16)), obs_dim=3, act_dim=2)
    ens = LangevinCritics(LangevinConfig(n_chains=n, chains_per_step=k, chain_lr=lr,
                                         inverse_temperature=beta), sac)
    return sac, sac.init(jax.random.key(0)), ens


def _batches(k, b=32, seed=0, terminated=0.0):
    rng = np.random.default_rng(seed)
    return Batch(rng.normal(size=(k, b, 3)).astype(np.float32),
                 rng.uniform(-1, 1, (k, b, 2)).astype(np.float32),
                 rng.normal(size=(k, b)).astype(np.float32),
                 rng.normal(size=(k, b, 3)).astype(np.float32),
                 np.full((k, b), terminated, np.float32))


def _flat(params):
    """(n, P): every chain's parameters as one vector."""
    leaves = jax.tree.leaves(params)
    return np.concatenate([np.reshape(x, (x.shape[0], -1)) for x in leaves], axis=1)


def test_members_differ_and_only_k_chains_move_per_step():
    sac, sac_state, ens = _setup()
    state = ens.init(jax.random.key(3))
    assert all(x.shape[:2] == (4, 2) for x in jax.tree.leaves(state.params))
    first = _flat(state.params)
    for i in range(4):
        for j in range(i):
            assert not np.allclose(first[i], first[j])
    new, metrics = ens.update(state, sac_state, _batches(2))
    moved = [not all(np.array_equal(a[i], b[i]) for a, b in
                     zip(jax.tree.leaves(new.params), jax.tree.leaves(state.params)))
             for i in range(4)]
    assert sum(moved) == 2 and np.isfinite(float(metrics["langevin_loss"]))
    counts = np.asarray(jax.tree.leaves(new.opt)[0])  # Adam step counts, one per chain
    assert sorted(counts.tolist()) == [0, 0, 1, 1]


def test_chains_fit_the_target_and_different_keys_give_different_chains():
    sac, sac_state, ens = _setup()
    a, b = ens.init(jax.random.key(1)), ens.init(jax.random.key(2))
    # All transitions terminal: the target is the reward itself, so the loss can only fall
    # by fitting (a bootstrapped target would add the policy's sampling noise to it).
    same = _batches(2, seed=5, terminated=1.0)
    first_loss = None
    for _ in range(300):
        a, ma = ens.update(a, sac_state, same)
        b, _ = ens.update(b, sac_state, same)
        first_loss = first_loss if first_loss is not None else float(ma["langevin_loss"])
    assert float(ma["langevin_loss"]) < 0.5 * first_loss
    assert not np.allclose(_flat(a.params), _flat(b.params))


def test_bad_langevin_settings_give_one_line_errors():
    with pytest.raises(ConfigError, match=r"^LangevinConfig.chains_per_step must be in \[1, "):
        LangevinConfig(n_chains=3, chains_per_step=4)
    with pytest.raises(ConfigError, match=r"^LangevinConfig.inverse_temperature must be a number > 0 or inf"):
        LangevinConfig(inverse_temperature=0.0)
    LangevinConfig(inverse_temperature=math.inf)  # allowed: plain Adam


def test_by_default_every_chain_moves_at_every_step():
    sac = SAC(SACConfig(hidden=(16, 16)), obs_dim=3, act_dim=2)
    ens = LangevinCritics(LangevinConfig(n_chains=3, chain_lr=3e-3), sac)
    assert ens.config.chains == 3
    state = ens.init(jax.random.key(3))
    before = _flat(state.params)
    new, _ = ens.update(state, sac.init(jax.random.key(0)), _batches(3))
    after = _flat(new.params)
    assert all(not np.array_equal(after[i], before[i]) for i in range(3))
    assert np.asarray(jax.tree.leaves(new.opt)[0]).tolist() == [1, 1, 1]  # Adam counts


def test_burn_in_gives_one_chain_n_langevin_steps_per_sample():
    sac = SAC(SACConfig(hidden=(16, 16)), obs_dim=3, act_dim=2)
    one = LangevinCritics(LangevinConfig(n_chains=1, burn_in=4, chain_lr=3e-3), sac)
    sac_state = sac.init(jax.random.key(0))
    state = one.init(jax.random.key(3))
    b = _batches(4)  # (L=4, B): one minibatch per burn-in step
    batches = jax.tree.map(lambda x: x[:, None], b)  # (L, k=1, B)
    new, _ = one.update(state, sac_state, batches)
    assert np.asarray(jax.tree.leaves(new.opt)[0]).tolist() == [4]
    # Negative control: one step (burn-in 1) on the first minibatch is not the same chain.
    single = LangevinCritics(LangevinConfig(n_chains=1, chain_lr=3e-3), sac)
    short, _ = single.update(state, sac_state, jax.tree.map(lambda x: x[:1], batches))
    assert np.asarray(jax.tree.leaves(short.opt)[0]).tolist() == [1]
    assert not np.allclose(_flat(short.params), _flat(new.params))


def test_prior_term_pulls_the_weights_to_zero():
    # λ‖w‖² of Eq. 8 on a target it cannot fit better by growing: the chain's norm shrinks
    # against the same run without the prior (β = ∞: the comparison is noise-free).
    sac = SAC(SACConfig(hidden=(16, 16)), obs_dim=3, act_dim=2)
    sac_state = sac.init(jax.random.key(0))
    norms = {}
    for lam in (0.0, 1.0):
        ens = LangevinCritics(LangevinConfig(n_chains=2, chain_lr=1e-2, prior_weight=lam,
                                             inverse_temperature=math.inf), sac)
        state = ens.init(jax.random.key(3))
        for i in range(30):
            state, _ = ens.update(state, sac_state, _batches(2, seed=i, terminated=1.0))
        norms[lam] = np.linalg.norm(_flat(state.params))
    assert norms[1.0] < 0.8 * norms[0.0]
    with pytest.raises(ConfigError, match="^LangevinConfig.prior_weight must be a finite number >= 0"):
        LangevinConfig(prior_weight=-1.0)
    with pytest.raises(ConfigError, match="^LangevinConfig.burn_in must be an integer >= 1"):
        LangevinConfig(burn_in=0)

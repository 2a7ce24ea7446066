"""pets.thompson: Adam ascent finds a concave maximum, DBAS a multimodal one, EM fits."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("optax")

from pets.thompson import (GMM, ThompsonConfig, adam_search, dbas_search,  # noqa: E402
                           epsilon_at, fit_gmm, gmm_sample, init_gmm)
from lab.validation import ConfigError  # noqa: E402

A_STAR = jnp.array([0.3, -0.5, 0.7])


def concave(a):
    return -jnp.sum((a - A_STAR) ** 2, axis=-1)


GLOBAL, LOCAL = jnp.array([0.6, -0.4]), jnp.array([-0.5, 0.5])


def bumps(a):
    """Two Gaussian bumps on [-1,1]^2: global max ~1 at GLOBAL, a local one 0.85 at LOCAL.

    The local bump is the wider one (σ 0.25 vs 0.15), so more of the box climbs to it.
    """
    g = jnp.exp(-jnp.sum((a - GLOBAL) ** 2, -1) / (2 * 0.15 ** 2))
    l_ = 0.85 * jnp.exp(-jnp.sum((a - LOCAL) ** 2, -1) / (2 * 0.25 ** 2))
    return g + l_


def test_adam_ascent_finds_the_maximum_of_a_concave_function():
    u0 = jax.random.normal(jax.random.key(0), (5, 3))
    u, q = jax.jit(lambda u: adam_search(concave, u, 300, 0.05))(u0)
    np.testing.assert_allclose(np.tanh(u), np.broadcast_to(A_STAR, (5, 3)), atol=1e-3)
    assert np.all(q > -1e-5)
    # Negative control: too few steps do not get there.
    u_few, _ = adam_search(concave, u0, 3, 0.05)
    assert np.max(np.abs(np.tanh(u_few) - A_STAR)) > 0.05


@pytest.mark.parametrize("covariance", ["full", "diag"])
def test_dbas_finds_the_global_maximum_of_a_multimodal_function(covariance):
    cfg = ThompsonConfig(action_search="dbas", dbas_samples=500, dbas_iterations=15,
                         dbas_components=3, dbas_covariance=covariance)
    # Initial set: an untrained policy's samples, N(0, I) in pre-tanh space.
    u_init = jax.random.normal(jax.random.key(1), (500, 2))
    search = jax.jit(lambda k, u: dbas_search(k, bumps, u, cfg))
    cands, q, _ = search(jax.random.key(2), u_init)
    best = np.tanh(np.asarray(cands[np.argmax(q)]))
    np.testing.assert_allclose(best, GLOBAL, atol=0.03)
    assert float(jnp.max(q)) > float(bumps(GLOBAL)) - 1e-3
    # Negative control: Adam from the local mode stays there (so the test is multimodal).
    u, qa = adam_search(bumps, jnp.arctanh(jnp.array([[-0.45, 0.45]])), 200, 0.05)
    assert float(qa[0]) < 0.86 and np.allclose(np.tanh(u[0]), LOCAL, atol=0.02)


def test_em_recovers_a_two_component_mixture():
    true = GMM(jnp.log(jnp.array([0.3, 0.7])), jnp.array([[-2.0, 0.0], [2.0, 1.0]]),
               jnp.array([[[0.5, 0.0], [0.2, 0.3]], [[0.4, 0.0], [-0.1, 0.6]]]))
    x = gmm_sample(jax.random.key(0), true, 20000)
    fit = fit_gmm(x, init_gmm(jax.random.key(1), x, 2), 50, "full")
    order = jnp.argsort(fit.means[:, 0])
    np.testing.assert_allclose(fit.means[order], true.means, atol=0.05)
    np.testing.assert_allclose(jnp.exp(fit.log_weights[order]), [0.3, 0.7], atol=0.02)
    cov = lambda L: L @ jnp.swapaxes(L, -1, -2)  # noqa: E731
    np.testing.assert_allclose(cov(fit.chols[order]), cov(true.chols), atol=0.05)


def test_epsilon_schedule():
    assert epsilon_at(ThompsonConfig(epsilon=0.4), 10 ** 6) == 0.4
    decayed = ThompsonConfig(epsilon=0.8, epsilon_decay_until=100)
    assert [epsilon_at(decayed, t) for t in (0, 50, 100, 200)] == [0.8, 0.4, 0.0, 0.0]


@pytest.mark.parametrize("kwargs, msg", [
    (dict(epsilon=1.5), r"^ThompsonConfig.epsilon must be in \[0.0, 1.0\]"),
    (dict(action_search="cem"), "^ThompsonConfig.action_search must be one of adam, dbas"),
    (dict(dbas_quantile=1.0), r"^ThompsonConfig.dbas_quantile must be in \(0.0, 1.0\)"),
    (dict(dbas_samples=100, dbas_components=20), r"^ThompsonConfig.dbas_components must be "
                                                 r"in \[1, 10\]"),
    (dict(select="best"), "^ThompsonConfig.select must be one of chain, critic, log-prob"),
])
def test_bad_thompson_settings_give_one_line_errors(kwargs, msg):
    with pytest.raises(ConfigError, match=msg):
        ThompsonConfig(**kwargs)


def test_log_prob_select_returns_the_candidate_the_policy_finds_most_likely():
    import jax

    from pets.langevin import LangevinConfig, LangevinCritics
    from pets.networks import tanh_gaussian_log_prob
    from pets.sac import SAC, SACConfig
    from pets.thompson import ThompsonActor

    sac = SAC(SACConfig(hidden=(16, 16)), obs_dim=3, act_dim=2)
    critics = LangevinCritics(LangevinConfig(n_chains=2), sac)
    sac_state, ens = sac.init(jax.random.key(0)), critics.init(jax.random.key(1))
    obs = np.array([0.3, -0.2, 0.1], np.float32)
    mean, log_std = sac.actor.apply(sac_state.actor_params, obs)
    out = {}
    for select in ("chain", "log-prob"):
        cfg = ThompsonConfig(action_search="dbas", dbas_samples=64, dbas_quantile=0.75,
                             dbas_iterations=2, dbas_components=2, select=select)
        a, info = ThompsonActor(cfg, sac, critics).act(jax.random.key(7), sac_state, ens, obs)
        u = np.arctanh(np.clip(np.asarray(a, np.float64), -1 + 1e-6, 1 - 1e-6))
        out[select] = (float(tanh_gaussian_log_prob(mean, log_std, u)), float(info.q_found))
    # Same key, same candidates: each rule wins on its own score.
    assert out["log-prob"][0] >= out["chain"][0] - 1e-3
    assert out["chain"][1] >= out["log-prob"][1]
    assert out["chain"] != out["log-prob"]


def _actor(n_chains=5, **ts):
    from pets.langevin import LangevinConfig, LangevinCritics
    from pets.sac import SAC, SACConfig
    from pets.thompson import ThompsonActor

    sac = SAC(SACConfig(hidden=(8,)), 3, 2)
    critics = LangevinCritics(LangevinConfig(n_chains=n_chains), sac)
    actor = ThompsonActor(ThompsonConfig(n_init=2, n_grad_steps=10, grad_lr=0.1, **ts), sac,
                          critics)
    return actor, sac.init(jax.random.key(0)), critics.init(jax.random.key(1))


def test_the_chain_is_uniform_over_the_chains_and_its_parameters_are_searched():
    """Over 2000 action keys the chosen chain is uniform on {0, ..., n-1} (chi-square, 4 df,
    p > 0.001, every chain chosen), and the action is the search of that chain: with every
    chain replaced by the chosen one's parameters the same key gives the same action, with
    every chain replaced by another one's it does not (up to the last bits that the vmap over
    keys changes)."""
    from scipy import stats

    n = 5
    actor, sac_state, ens = _actor(n)
    obs = jnp.array([0.1, -0.3, 0.5])
    keys = jax.random.split(jax.random.key(2), 2000)
    actions, info = jax.jit(jax.vmap(lambda k: actor._act(k, sac_state, ens, obs)))(keys)
    counts = np.bincount(np.asarray(info.chain), minlength=n)
    assert len(counts) == n and counts.min() > 0
    assert stats.chisquare(counts).pvalue > 1e-3, counts

    def only(i):  # the ensemble whose n chains all hold chain i's parameters
        return ens._replace(params=jax.tree.map(lambda x: jnp.broadcast_to(x[i], x.shape),
                                                ens.params))

    for j in range(4):
        i = int(info.chain[j])
        same, _ = actor.act(keys[j], sac_state, only(i), obs)
        other, _ = actor.act(keys[j], sac_state, only((i + 1) % n), obs)
        np.testing.assert_allclose(np.asarray(same), np.asarray(actions[j]), rtol=0, atol=1e-5)
        assert np.abs(np.asarray(other) - np.asarray(actions[j])).max() > 1e-3


@pytest.mark.parametrize("kw", [dict(action_search="adam", n_grad_steps=6),
                                dict(action_search="adam", n_grad_steps=6, select="critic"),
                                pytest.param(dict(action_search="dbas", dbas_samples=40,
                                                  dbas_iterations=2, dbas_components=2,
                                                  select="log-prob"), marks=pytest.mark.slow)])
def test_the_lean_search_gives_the_actions_of_the_search_on_the_whole_states_bit_for_bit(kw):
    """``ThompsonActor.act`` passes its program only the parameters it reads; the program
    called on the whole learner and ensemble states (as it was) gives the same action, the
    same chain and the same values, bit for bit, with and without an extra start. Negative
    control: another key gives another action."""
    import jax

    from pets.langevin import LangevinConfig, LangevinCritics
    from pets.precision import jit
    from pets.sac import SAC, SACConfig
    from pets.thompson import ThompsonActor, ThompsonConfig

    sac = SAC(SACConfig(hidden=(16, 16)), 3, 2)
    critics = LangevinCritics(LangevinConfig(n_chains=3), sac)
    s, e = sac.init(jax.random.PRNGKey(0)), critics.init(jax.random.PRNGKey(1))
    actor = ThompsonActor(ThompsonConfig(**kw), sac, critics)
    whole = jit(actor._act)
    obs = np.array([0.3, -0.2, 0.1], np.float32)
    for i in range(5):
        key = jax.random.PRNGKey(i)
        for extra in (None, np.array([0.5, -0.5], np.float32)):
            a, info = actor.act(key, s, e, obs, extra)
            b, ref = whole(key, s, e, obs, extra)
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
            for x, y in zip(info, ref):
                np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    other, _ = actor.act(jax.random.PRNGKey(99), s, e, obs)
    assert not np.array_equal(np.asarray(other), np.asarray(actor.act(jax.random.PRNGKey(0), s, e,
                                                                     obs)[0]))

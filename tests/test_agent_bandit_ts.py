"""bandit-ts and the posterior sampler against their definitions.

The posterior sampler draws w_h ~ N(w_hat_h, (2 beta Lambda_h)^-1) afresh (J = infinity);
bandit-ts regresses the immediate reward only, so its w_hat_h = Lambda_h^-1 sum phi r (no
N_h V_{h+1}), and acts on the certified argmax of its sample. The negative control is the
same sampler under lmc-lsvi-exact, whose mean carries N_h V_{h+1}^k.
"""

import numpy as np

import lmclsvi
from agent_definitions import H, greedy_step, plans, ridge_mean

BETA = 2.0
N_KEYS = 3000


def _whitened(chains_h, gram_h, mean):
    """sqrt(2 beta) C^T (w - mean) with Lambda = C C^T: N(0, I) under the posterior law."""
    C = np.linalg.cholesky(gram_h)
    return np.sqrt(2 * BETA) * (chains_h - mean) @ C


def _assert_standard_normal(z):
    n, d = z.shape
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=4 / np.sqrt(n))
    np.testing.assert_allclose(np.cov(z.T), np.eye(d), atol=5 * np.sqrt(2 / n))


def _plans(agent):
    return plans(lmclsvi.AgentConfig(agent=agent, lmc_sampler="posterior",
                                     inverse_temperature=BETA), N_KEYS)


def test_bandit_ts_samples_the_immediate_reward_posterior_at_every_step():
    mdp, data, _, actions, values, chains = _plans("bandit-ts")
    gram = data[0]
    for h in range(H):
        mean = ridge_mean(data, h, np.zeros(mdp.n_states))
        _assert_standard_normal(_whitened(chains[:, h, 0], gram[h], mean))
    for n in range(5):                       # it acts on the certified argmax of its sample
        for h in range(H):
            a, _ = greedy_step(mdp, chains[n, h, 0], h)
            np.testing.assert_allclose(actions[n, h], a, atol=1e-12)


def test_bootstrapping_agent_is_not_the_immediate_reward_posterior():
    """Negative control: lmc-lsvi-exact's draw at the first step is centred on
    Lambda^-1 (sum phi r + N V_2^k) with its own V_2^k, not on the bandit mean."""
    mdp, data, _, _, values, chains = _plans("lmc-lsvi-exact")
    gram = data[0]
    bandit_mean = ridge_mean(data, 0, np.zeros(mdp.n_states))
    z = _whitened(chains[:, 0, 0], gram[0], bandit_mean)
    assert np.abs(z.mean(axis=0)).max() > 1.0
    # conditional on each key's V_2^k the draw is the bootstrapped posterior
    conditional = np.stack([ridge_mean(data, 0, values[n, 1]) for n in range(N_KEYS)])
    C = np.linalg.cholesky(gram[0])
    _assert_standard_normal(np.sqrt(2 * BETA) * (chains[:, 0, 0] - conditional) @ C)
    # the last step has no future: both agents draw from the same law there
    last = ridge_mean(data, H - 1, np.zeros(mdp.n_states))
    _assert_standard_normal(_whitened(chains[:, H - 1, 0], gram[H - 1], last))


def test_posterior_draws_do_not_depend_on_the_warm_start():
    """J = infinity forgets the previous episode's chain: the same key gives the same draw
    whatever the chains held (the exact-law sampler at J = 20 does not)."""
    from lmclsvi.backward_pass import run_chains
    from lmclsvi.jax64 import jax, jnp
    mdp, data, consts, *_ = plans(lmclsvi.AgentConfig(agent="lmc-lsvi-exact",
                                                      lmc_sampler="posterior"), 1)
    gram, targets = jnp.asarray(data[0][0]), jnp.asarray(data[1][0])
    key = jax.random.key(3)
    starts = [jnp.zeros((2, mdp.feature_dim)), jnp.ones((2, mdp.feature_dim)) * 5.0]
    post = [np.asarray(run_chains("posterior", consts, key, w0, gram, targets, None)[0])
            for w0 in starts]
    np.testing.assert_array_equal(post[0], post[1])
    fixed = consts._replace(lmc_steps=20, lmc_step_size=0.0)
    law = [np.asarray(run_chains("exact-law", fixed, key, w0, gram, targets, None)[0])
           for w0 in starts]
    assert not np.allclose(law[0], law[1])


def test_bandit_control_is_linear_on_the_rl_test_bed_and_learns_on_the_bandit_like_one():
    """The control that tells whether an instance tests RL: ignoring V_{h+1}, its regret per
    episode stays at the myopic policy's loss on pl-rotated (the future matters), and falls on
    pl-curved (whose myopic policy is optimal)."""
    import synthetic_mdps as sm
    from synthetic_mdps.hardness import hardness
    cfg = lmclsvi.AgentConfig(agent="bandit-ts", lmc_sampler="posterior",
                              inverse_temperature=BETA)
    K = 1000
    rl = sm.make("pl-rotated", seed=0, reward_noise="bernoulli")
    regret = lmclsvi.run(rl, cfg, K, seeds=(0, 1)).regret.mean(axis=0)
    myopic = hardness(rl).myopic.regret
    late = regret[-K // 4:].mean()
    assert late >= 0.8 * myopic and late >= 0.8 * regret[K // 4: K // 2].mean()
    bandit_like = sm.make("pl-curved", seed=0, feature_dim=4, horizon=5, optimum_offset=0.7,
                          reward_noise="bernoulli")
    regret = lmclsvi.run(bandit_like, cfg, K, seeds=(0, 1)).regret.mean(axis=0)
    assert regret[-K // 4:].mean() < 0.5 * regret[:K // 4].mean()

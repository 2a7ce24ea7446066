"""lmclsvi.stats: the sufficient statistics of Eq. 17 are the ridge regression they stand for,
at any lambda (Lambda_h = lambda I + sum phi phi^T, not I + ...)."""
import numpy as np
import pytest

import lmclsvi
import synthetic_mdps as sm
from lmclsvi import stats
from lmclsvi.jax64 import jnp


def _episodes(rng, n, H, d, S):
    """n episodes of random simplex features, rewards in [0, 1] and next states."""
    phis = rng.dirichlet(np.ones(d), (n, H))
    return phis, rng.uniform(0.0, 1.0, (n, H)), rng.integers(0, S, (n, H))


@pytest.mark.parametrize("lam", [0.01, 1.0, 4.0])
def test_the_statistics_give_the_closed_form_ridge_solution(lam):
    """After n episodes, solve(Lambda_h, b_h) is argmin_w sum (y - phi^T w)^2 + lam ||w||^2 with
    y = r + V_{h+1}(x'), computed here as the least-squares solution of the augmented system
    [X; sqrt(lam) I] w = [y; 0] (no Gram matrix), and the loss gradient vanishes there."""
    H, d, S, n = 3, 4, 5, 7
    rng = np.random.default_rng(0)
    phis, rewards, nxt = _episodes(rng, n, H, d, S)
    reg = stats.SufficientStatistics(H, d, S, lam)
    data = reg.init()
    for k in range(n):
        data = reg.add_episode(data, jnp.asarray(phis[k]), jnp.asarray(rewards[k]),
                               jnp.asarray(nxt[k]), k)
    v_next = rng.uniform(0.0, 2.0, S)
    for h in range(H):
        X, y = phis[:, h], rewards[:, h] + v_next[nxt[:, h]]
        aug_X = np.vstack([X, np.sqrt(lam) * np.eye(d)])
        aug_y = np.concatenate([y, np.zeros(d)])
        w_ridge = np.linalg.lstsq(aug_X, aug_y, rcond=None)[0]
        gram, b = np.asarray(reg.gram(data, h)), np.asarray(reg.targets(data, h, v_next))
        np.testing.assert_allclose(gram, lam * np.eye(d) + X.T @ X, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.linalg.solve(gram, b), w_ridge, rtol=1e-9, atol=1e-10)
        grad = np.asarray(reg.loss_grad(data, h, jnp.asarray(v_next))(jnp.asarray(w_ridge)))
        np.testing.assert_allclose(grad, 0.0, atol=1e-9)
        # the negative control: the ridge solution of another lambda is not a stationary point
        w_other = np.linalg.lstsq(np.vstack([X, np.sqrt(lam * 3) * np.eye(d)]), aug_y,
                                  rcond=None)[0]
        assert np.abs(np.linalg.solve(gram, b) - w_other).max() > 1e-4


def test_no_data_is_lambda_times_the_identity():
    for lam in (0.01, 2.5):
        data = stats.init(2, 3, 4, lam)
        np.testing.assert_array_equal(np.asarray(data.gram), np.broadcast_to(lam * np.eye(3),
                                                                             (2, 3, 3)))


def test_a_run_at_lambda_not_1_is_its_naive_recomputation_and_not_lambda_1s():
    """The whole agent at lambda = 0.01: the sufficient statistics give the trajectory of the
    naive recomputation over all past data (``naive.FullHistory``, which builds lambda I + X^T X
    itself), and not the trajectory of lambda = 1."""
    mdp = sm.make("pl-bump", seed=0, n_states=5, feature_dim=4, action_dim=1, horizon=3)

    def cfg(lam):
        return lmclsvi.AgentConfig(agent="lmc-lsvi", lmc_steps=15, ascent_steps=8,
                                   regularization=lam)

    fast = lmclsvi.run(mdp, cfg(0.01), 20, seeds=[3], record_policies=True, progress=False)
    naive = lmclsvi.run(mdp, cfg(0.01), 20, seeds=[3], record_policies=True, progress=False,
                        naive_reference=True)
    np.testing.assert_allclose(fast.policies, naive.policies, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.regret, naive.regret, rtol=0, atol=1e-9)
    one = lmclsvi.run(mdp, cfg(1.0), 20, seeds=[3], record_policies=True, progress=False)
    assert not np.allclose(fast.regret, one.regret, rtol=0, atol=1e-9)

"""far-trap: a near-centre local maximum and a far global one under w*_h, by construction; its
in-program argmax against the branch and bound, its exact trap diagnostic against a brute-force
ascent (and a PL family as the negative control), and ``mdp check``'s verdicts on it."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import synthetic_mdps as sm
from synthetic_mdps.families.far_trap import TrapFeatures
from synthetic_mdps.hardness import ascent_trap_fraction
from synthetic_mdps.testing.family_check import check_family


@pytest.fixture(scope="module")
def instance():
    mdp = sm.make("far-trap", seed=0)
    return mdp, sm.optimal_values(mdp)


def test_features_are_on_the_simplex_and_the_jacobian_is_their_derivative(instance):
    mdp, _ = instance
    rng = np.random.default_rng(0)
    x = rng.integers(0, mdp.n_states, 200)
    a = rng.uniform(-1, 1, (200, 1))
    phi = mdp.features(x, a)
    np.testing.assert_allclose(phi.sum(axis=1), 1.0, atol=1e-13)
    assert phi.min() >= 0.0
    h = 1e-6
    fd = (mdp.features(x, a + h) - mdp.features(x, a - h)) / (2 * h)
    np.testing.assert_allclose(mdp.feature_map.jacobian(x, a)[..., 0], fd, atol=1e-6)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(0.1, 3.0))
def test_in_program_argmax_matches_the_branch_and_bound(instance, seed, scale):
    mdp, plan = instance
    fm = mdp.feature_map
    rng = np.random.default_rng(seed)
    w = plan.Q_weights[rng.integers(mdp.horizon)] + scale * rng.normal(size=mdp.feature_dim)
    states = np.arange(mdp.n_states)
    grid_value = fm.q_value(states, fm.maximize_actions(w), w)
    certified = fm.maximize(w)
    # never above the certified maximum (plus its error), and within L h^2 / 8 below it
    assert np.all(grid_value <= certified.values + certified.error + 1e-12)
    h = 2.0 / 2048
    assert np.all(grid_value >= certified.values - fm.lipschitz_bound(w) * h ** 2 / 8 - 1e-12)


def test_the_in_program_argmax_is_array_generic(instance):
    from lmclsvi.jax64 import jnp                 # float64, as inside an agent's program
    mdp, plan = instance
    w = plan.Q_weights[0]
    np.testing.assert_allclose(np.asarray(mdp.feature_map.maximize_actions(jnp.asarray(w), jnp)),
                               mdp.feature_map.maximize_actions(w), atol=1e-12)


def _brute_force_ascent(fm, w, x, start=0.0, step=1e-4, steps=40_000):
    """Fixed-step projected gradient ascent on a -> phi(x, a)^T w, far past convergence."""
    a = np.full((len(x), 1), start)
    for _ in range(steps):
        a = np.clip(a + step * fm.q_gradient(x, a, w), -1, 1)
    return fm.q_value(x, a, w)


def test_trap_diagnostic_matches_a_brute_force_ascent(instance):
    mdp, plan = instance
    trapped = ascent_trap_fraction(mdp, plan)
    states = np.arange(mdp.n_states)
    for h in (0, mdp.horizon - 1):
        w = plan.Q_weights[h]
        reached = _brute_force_ascent(mdp.feature_map, w, states)
        best = mdp.feature_map.maximize(w).values
        np.testing.assert_array_equal(best - reached > 1e-4, trapped[h])


def test_the_trap_springs_where_the_future_matters_on_every_test_instance():
    for seed in range(8):
        mdp = sm.make("far-trap", seed=seed, reward_noise="bernoulli")
        plan = sm.optimal_values(mdp)
        trapped = ascent_trap_fraction(mdp, plan)
        # every non-last step traps most states; at the last step the near bump is optimal
        assert trapped[:-1].mean() >= 0.5, (seed, trapped.mean(axis=1))
        assert not trapped[-1].any()
        # and the optimum is far: |a*| >= 0.6 wherever ascent from the centre is trapped
        assert np.all(np.abs(plan.actions[:-1, :, 0][trapped[:-1]]) >= 0.6)


def test_negative_control_a_pl_family_never_traps():
    mdp = sm.make("pl-rotated", seed=0)
    assert not ascent_trap_fraction(mdp).any()


def test_trap_diagnostic_refuses_more_than_one_action_dimension():
    mdp = sm.make("pl-rotated", seed=0, feature_dim=8, action_dim=2)
    with pytest.raises(sm.InvalidMDPError, match="one action dimension"):
        ascent_trap_fraction(mdp)


def test_bad_input_is_one_line_naming_the_field():
    with pytest.raises(sm.InvalidMDPError, match="feature_dim") as err:
        sm.make("far-trap", feature_dim=4)
    assert "\n" not in str(err.value)
    with pytest.raises(sm.InvalidMDPError, match="bandwidth"):
        sm.make("far-trap", bandwidth=0.01)


def test_mdp_check_reports_no_pl_claim_and_holds_its_other_claims():
    results = {r.claim: r for r in check_family("far-trap", {"n_states": 5, "horizon": 2},
                                                max_examples=8, seed=0)}
    assert results["pl"].error == "no PL claim"
    for claim in ("valid", "maximum", "lipschitz"):
        assert results[claim].violation is None, (claim, results[claim])


def test_negative_control_a_copy_that_claims_pl_is_caught(monkeypatch):
    """Claim mu = 0.05 (a tenth of the trap's scale) at every state: the near plateau, where
    the gradient vanishes while max Q - Q does not, breaks it."""
    monkeypatch.setattr(TrapFeatures, "claims_pl", True)
    monkeypatch.setattr(TrapFeatures, "pl_constant",
                        lambda self, w, x=None, xp=np: xp.full(self.n_states if x is None
                                                               else np.shape(x), 0.05))
    (result,) = check_family("far-trap", {"n_states": 5, "horizon": 2}, max_examples=20,
                             seed=0, claims=("pl",))
    assert result.violation is not None

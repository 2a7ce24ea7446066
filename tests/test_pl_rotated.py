"""pl-rotated: per-state turned arcs whose closed-form argmax, PL and L hold state by state,
and the RL test bed's instances reach the hardness its preset requires (synthetic_mdps.hardness),
where the bandit-like pl-curved instance does not."""

import math

import numpy as np
import pytest

import synthetic_mdps as sm
from lmclsvi.presets import TESTBED_RL_REQUIRES
from synthetic_mdps.families.pl_curved import layout
from synthetic_mdps.hardness import hardness


def _instance(seed=0, **params):
    return sm.make("pl-rotated", seed=seed, **params)


@pytest.mark.parametrize("m", [1, 2])
def test_features_are_turned_arcs_of_the_inscribed_circle(m):
    mdp = _instance(seed=3, feature_dim=3 * m + 3, action_dim=m, n_states=7)
    fm = mdp.feature_map
    rng = np.random.default_rng(0)
    x = np.repeat(np.arange(mdp.n_states), 50)
    a = rng.uniform(-1, 1, (len(x), m))
    phi = mdp.features(x, a)
    np.testing.assert_allclose(phi.sum(axis=1), 1.0, atol=1e-14)
    assert phi.min() >= -1e-15
    # the norm depends on the state only (the arcs lie on circles around the face centres)
    norms = np.linalg.norm(phi, axis=1).reshape(mdp.n_states, -1)
    np.testing.assert_allclose(norms, np.broadcast_to(norms[:, :1], norms.shape), atol=1e-13)
    # in state x the g direction of each triple sits at a_i = o_{x,i} = -c_{x,i} / Theta
    _, b, g, c = layout(mdp.feature_dim, m)
    at_g = -fm.arc_turn / fm.half_width                                     # (S, m)
    phi_g = mdp.features(np.arange(mdp.n_states), at_g)
    for i in range(m):
        assert np.all(phi_g[:, g[i]] >= phi_g[:, b[i]] - 1e-15)
        np.testing.assert_allclose(phi_g[:, b[i]], phi_g[:, c[i]], atol=1e-14)
    # the turns differ between states: no two rich states share one
    assert len(np.unique(np.round(fm.arc_turn[1:], 12), axis=0)) == mdp.n_states - 1


def test_jacobian_is_the_derivative_of_the_features():
    mdp = _instance(seed=1, feature_dim=8, action_dim=2)
    rng = np.random.default_rng(1)
    x = rng.integers(0, mdp.n_states, 20)
    a = rng.uniform(-0.9, 0.9, (20, 2))
    h = 1e-6
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        fd = (mdp.features(x, a + e) - mdp.features(x, a - e)) / (2 * h)
        np.testing.assert_allclose(mdp.feature_map.jacobian(x, a)[..., j], fd, atol=1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_closed_form_argmax_matches_a_dense_grid_in_every_state(seed):
    mdp = _instance(seed=seed)
    rng = np.random.default_rng(seed)
    grid = np.linspace(-1, 1, 20001)[:, None]
    for w in [sm.optimal_values(mdp).Q_weights[0], rng.normal(size=mdp.feature_dim)]:
        best = mdp.feature_map.maximize(w)
        for x in range(mdp.n_states):
            q = mdp.features(np.full(len(grid), x), grid) @ w
            assert best.values[x] >= q.max() - 1e-9
            assert abs(best.values[x] - q.max()) < 1e-7
    # negative control: the argmax differs between states (pl-curved's is shared)
    assert np.ptp(best.actions[:, 0]) > 0.1


def test_pl_and_lipschitz_constants_hold_on_a_grid_at_every_state():
    mdp = _instance(seed=2)
    plan = sm.optimal_values(mdp)
    fm = mdp.feature_map
    grid = np.linspace(-1, 1, 4001)[:, None]
    for h, w in enumerate(plan.Q_weights):
        mu, L = fm.pl_constant(w), fm.lipschitz_bound(w)
        assert np.all(mu > 0), f"PL not certified at step {h}"
        for x in range(mdp.n_states):
            xs = np.full(len(grid), x)
            grad = fm.q_gradient(xs, grid, w)[:, 0]
            gap = plan.V[h, x] - fm.q_value(xs, grid, w)
            assert np.all(0.5 * grad ** 2 >= mu[x] * gap - 1e-12)
            curvature = np.abs(np.diff(grad)) / np.diff(grid[:, 0])
            assert curvature.max() <= L[x] * (1 + 1e-6)
            # the constants are not loose by orders of magnitude: PL is tight to a factor 50
            ratio = 0.5 * grad ** 2 / np.maximum(gap, 1e-300)
            assert ratio[gap > 1e-9].min() <= 50 * mu[x]


def test_pl_claim_is_withdrawn_where_the_sign_condition_fails():
    mdp = _instance(seed=0)
    fm = mdp.feature_map
    # a w pointing opposite the g direction puts the circle's minimum on some arc
    w = np.zeros(mdp.feature_dim)
    _, b, g, c = layout(mdp.feature_dim, 1)
    w[b], w[c] = 1.0, 1.0
    bad = ~fm.sign_condition(w).all(axis=-1)
    assert bad.any()
    assert np.all(fm.pl_constant(w)[bad] == 0.0)
    assert np.all(fm.pl_constant(w)[~bad] > 0.0)


@pytest.mark.parametrize("mdp_seed", range(8))
def test_rl_test_bed_instances_reach_the_required_hardness(mdp_seed):
    mdp = _instance(seed=mdp_seed, reward_noise="bernoulli")
    diag = hardness(mdp)
    for name, level in TESTBED_RL_REQUIRES.items():
        value = float(diag.spread.min()) if name == "spread_min" else getattr(diag, name).fraction
        assert value >= level, f"{name} = {value:.4f} < {level} on mdp seed {mdp_seed}"
    assert 0.3 <= diag.positive_fraction <= 0.7
    plan = sm.optimal_values(mdp)
    assert all(np.all(mdp.feature_map.pl_constant(w) > 0) for w in plan.Q_weights)


def test_sign_of_the_optimum_is_balanced_over_instances():
    positive = [hardness(_instance(seed=s, reward_noise="bernoulli")).positive_fraction
                for s in range(8)]
    assert 0.4 <= np.mean(positive) <= 0.6


def test_bandit_like_test_bed_is_caught_by_the_same_diagnostics():
    """Negative control: pl-curved's optimum is the same in every state (spread exactly 0) and
    its myopic policy is optimal, so it fails every RL requirement but always-centre's."""
    mdp = sm.make("pl-curved", seed=0, feature_dim=4, horizon=5, optimum_offset=0.7,
                  reward_noise="bernoulli")
    diag = hardness(mdp)
    assert np.all(diag.spread == 0.0)
    assert diag.myopic.fraction < 1e-6
    assert diag.best_per_step.fraction < 1e-6
    assert diag.best_fixed.fraction < 0.01
    assert diag.positive_fraction == 1.0


@pytest.mark.parametrize("params, field", [
    ({"state_rotation": 1.0}, "state_rotation"), ({"transition_tilt": 0.2}, "transition_tilt"),
    ({"n_states": 3}, "n_states"), ({"feature_dim": 5, "action_dim": 2}, "action_dim")])
def test_bad_parameters_get_one_line_naming_the_field(params, field):
    with pytest.raises(sm.InvalidMDPError) as err:
        _instance(**params)
    assert field in str(err.value) and "\n" not in str(err.value)


def test_same_seed_same_instance_bit_for_bit():
    a, b = _instance(seed=5), _instance(seed=5)
    for name in ("theta", "mu"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert np.array_equal(a.feature_map.arc_turn, b.feature_map.arc_turn)
    assert not np.array_equal(a.feature_map.arc_turn, _instance(seed=6).feature_map.arc_turn)
    assert math.isclose(a.feature_map.half_width, 1.45)

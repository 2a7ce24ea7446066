"""Hypothesis properties of every family: valid linear MDPs; PL / Lipschitz where claimed."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import synthetic_mdps as sm
from mdp_strategies import PL_FAMILIES, family_instances

actions_seed = st.integers(0, 2**31 - 1)


@given(family_instances(), actions_seed)
def test_transitions_are_distributions_and_rewards_in_unit_interval(mdp, seed):
    rng = np.random.default_rng(seed)
    n = 64
    x = rng.integers(0, mdp.n_states, n)
    a = rng.uniform(-1, 1, (n, mdp.action_dim))
    a[: n // 4] = np.sign(a[: n // 4])                     # box vertices too
    phi = mdp.features(x, a)
    assert np.all(phi >= -1e-12)
    np.testing.assert_allclose(phi.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(np.linalg.norm(phi, axis=1) <= 1 + 1e-12)
    for h in range(mdp.horizon):
        P = mdp.transition(h, x, a)
        assert np.all(P >= -1e-12)
        np.testing.assert_allclose(P.sum(axis=1), 1.0, atol=1e-12)
        r = mdp.rewards(h, x, a)
        assert np.all((r >= -1e-12) & (r <= 1 + 1e-12))
    sm.validate(mdp)


@given(family_instances(), actions_seed)
def test_jacobian_matches_finite_differences(mdp, seed):
    rng = np.random.default_rng(seed)
    x = rng.integers(0, mdp.n_states, 8)
    a = rng.uniform(-0.9, 0.9, (8, mdp.action_dim))
    J = mdp.feature_map.jacobian(x, a)
    eps = 1e-6
    for i in range(mdp.action_dim):
        e = np.zeros(mdp.action_dim)
        e[i] = eps
        fd = (mdp.features(x, a + e) - mdp.features(x, a - e)) / (2 * eps)
        np.testing.assert_allclose(J[..., i], fd, atol=1e-6)


def _pl_points(mdp, plan, seed):
    rng = np.random.default_rng(seed)
    h = int(rng.integers(mdp.horizon))
    x = int(rng.integers(mdp.n_states))
    a = np.concatenate([rng.uniform(-1, 1, (64, mdp.action_dim)),
                        np.sign(rng.uniform(-1, 1, (8, mdp.action_dim))),
                        plan.actions[h, x] + 1e-3 * rng.standard_normal((8, mdp.action_dim))])
    return h, x, np.clip(a, -1, 1)


@given(family_instances(families=PL_FAMILIES), actions_seed)
def test_pl_family_satisfies_pl_with_its_analytic_mu(mdp, seed):
    plan = sm.optimal_values(mdp)
    h, x, a = _pl_points(mdp, plan, seed)
    fm, w = mdp.feature_map, plan.Q_weights[h]
    mu = fm.pl_constant(w)[x]
    assert mu > 0, "the default transition_sensitivity must certify PL for w*"
    xs = np.full(len(a), x)
    lhs = 0.5 * (fm.q_gradient(xs, a, w) ** 2).sum(axis=1)
    gap = plan.V[h, x] - fm.q_value(xs, a, w)
    assert np.all(lhs >= mu * gap - 1e-12)


@given(family_instances(families=PL_FAMILIES), actions_seed)
def test_pl_family_gradient_is_lipschitz_with_its_analytic_L(mdp, seed):
    plan = sm.optimal_values(mdp)
    h, x, a = _pl_points(mdp, plan, seed)
    b = np.clip(a + 0.3 * np.random.default_rng(seed + 1).standard_normal(a.shape), -1, 1)
    fm, w = mdp.feature_map, plan.Q_weights[h]
    xs = np.full(len(a), x)
    dg = np.linalg.norm(fm.q_gradient(xs, a, w) - fm.q_gradient(xs, b, w), axis=1)
    assert np.all(dg <= fm.lipschitz_bound(w)[x] * np.linalg.norm(a - b, axis=1) + 1e-12)


@settings(max_examples=10)
@given(family_instances(families=("multimodal", "random", "chain", "lower-bound")), actions_seed)
def test_other_families_gradients_are_lipschitz_with_their_bound(mdp, seed):
    plan = sm.optimal_values(mdp)
    rng = np.random.default_rng(seed)
    h, x = int(rng.integers(mdp.horizon)), int(rng.integers(mdp.n_states))
    a = rng.uniform(-1, 1, (256, mdp.action_dim))
    b = np.clip(a + 10 ** rng.uniform(-4, 0, (256, 1)) * rng.standard_normal(a.shape), -1, 1)
    fm, w = mdp.feature_map, plan.Q_weights[h]
    xs = np.full(len(a), x)
    dg = np.linalg.norm(fm.q_gradient(xs, a, w) - fm.q_gradient(xs, b, w), axis=1)
    assert np.all(dg <= fm.lipschitz_bound(w)[x] * np.linalg.norm(a - b, axis=1) + 1e-12)


@pytest.mark.parametrize("family", PL_FAMILIES)
def test_pl_checker_accepts_the_analytic_constants_of_the_pl_family(family):
    mdp = sm.make(family, seed=1)
    plan = sm.optimal_values(mdp)
    fm = mdp.feature_map
    H = mdp.horizon
    for h, x in [(0, 0), (min(4, H - 1), 7), (H - 1, mdp.n_states - 1)]:
        w = plan.Q_weights[h]
        check = sm.check_constants(mdp, x, w, fm.pl_constant(w)[x], fm.lipschitz_bound(w)[x])
        assert check.holds, check.summary()
        # The analytic mu is attained at the PL ratio's infimum, where L-BFGS lands on it up
        # to rounding of a ratio of small differences (7e-11 relative seen with scipy 1.17.1).
        assert check.measured.mu >= fm.pl_constant(w)[x] * (1 - 1e-9)
        assert check.measured.L <= fm.lipschitz_bound(w)[x] * (1 + 1e-6)


def test_pl_checker_rejects_overclaimed_constants():
    """Analytic L is tight at the bump centre; measured mu is the infimum found."""
    mdp = sm.make("pl-bump", seed=1)
    plan = sm.optimal_values(mdp)
    fm, w, x = mdp.feature_map, plan.Q_weights[0], 0
    measured = sm.measure_constants(mdp, x, w)
    check = sm.check_constants(mdp, x, w, mu=2 * measured.mu, L=0.5 * fm.lipschitz_bound(w)[x])
    assert not check.pl_holds and not check.lipschitz_holds
    a = check.pl_counterexample[None]
    lhs = 0.5 * (fm.q_gradient(np.array([x]), a, w) ** 2).sum()
    assert lhs < 2 * measured.mu * (measured.q_star - fm.q_value(np.array([x]), a, w)[0])


def test_pl_fails_outside_the_sign_condition():
    """kappa = w.(q - p) < 0: the bump centre is a stationary non-maximiser."""
    mdp = sm.make("pl-bump", seed=2)
    fm = mdp.feature_map
    d = mdp.feature_dim
    w = np.concatenate([np.zeros(d // 2), np.ones(d // 2)])        # favours p: kappa < 0
    assert np.all(fm.kappa(w) < 0) and np.all(fm.pl_constant(w) == 0)
    check = sm.check_constants(mdp, 3, w, mu=1e-6, L=fm.lipschitz_bound(w)[3])
    assert not check.pl_holds and check.lipschitz_holds


@settings(max_examples=8)
@given(st.integers(0, 10_000), st.integers(1, 2))
def test_multimodal_family_violates_pl_negative_control(seed, m):
    """Some Q*_h(x, .) of every instance has a certified PL counterexample (not every one
    need: a state whose best bump dominates can be unimodal)."""
    mdp = sm.make("multimodal", seed=seed, n_states=4, action_dim=m, horizon=3, bandwidth=0.2)
    plan = sm.optimal_values(mdp)
    fm = mdp.feature_map
    found = []
    for h in range(mdp.horizon):
        w = plan.Q_weights[h]
        for x in range(mdp.n_states):
            check = sm.check_constants(mdp, x, w, mu=1e-3, L=fm.lipschitz_bound(w)[x],
                                       n_samples=256)
            assert check.lipschitz_holds
            if not check.pl_holds:
                found.append((h, x))
                a = check.pl_counterexample[None]
                xs = np.array([x])
                lhs = 0.5 * (fm.q_gradient(xs, a, w) ** 2).sum()
                assert lhs < 1e-3 * (plan.V[h, x] - fm.q_value(xs, a, w)[0])
                break
        if found:
            break
    assert found, "multimodal Q must have a PL counterexample somewhere"


def test_pl_quadratic_maximiser_moves_with_w_while_pl_bump_does_not():
    """pl-bump's argmax is the bump centre for every w with kappa > 0; pl-quadratic's is a
    continuous function of w (why the second PL family exists)."""
    rng = np.random.default_rng(0)
    for family, moves in (("pl-bump", False), ("pl-quadratic", True)):
        mdp = sm.make(family, seed=0)
        w = sm.optimal_values(mdp).Q_weights[0]
        a0 = mdp.feature_map.maximize(w).actions
        w2 = w + 0.05 * rng.standard_normal(w.shape)
        assert mdp.feature_map.pl_constant(w2).min() > 0         # still in the PL region
        shift = np.abs(mdp.feature_map.maximize(w2).actions - a0).max()
        assert (shift > 1e-3) == moves, (family, shift)


def test_pl_quadratic_fails_pl_outside_the_sign_condition():
    mdp = sm.make("pl-quadratic", seed=3)
    d = mdp.feature_dim
    w = np.concatenate([np.zeros(d // 2), np.ones(d // 2)])     # favours the end anchors
    fm = mdp.feature_map
    assert np.all(fm.kappa(w) < 0) and np.all(fm.pl_constant(w) == 0)
    check = sm.check_constants(mdp, 2, w, mu=1e-6, L=fm.lipschitz_bound(w)[2])
    assert not check.pl_holds and check.lipschitz_holds


def test_the_property_tests_cover_every_built_in_family_and_pl_where_it_is_claimed():
    """The lists come from the registry: every built-in family is drawn, and the PL properties
    run on the families whose members claim PL (the multimodal one, which violates PL, not)."""
    from mdp_strategies import BUILTIN
    assert BUILTIN == sm.registry.BUILTIN_NAMES and len(BUILTIN) >= 8
    assert {"pl-bump", "pl-quadratic", "pl-curved", "pl-rotated"} <= set(PL_FAMILIES)
    assert not {"multimodal", "chain", "random", "lower-bound"} & set(PL_FAMILIES)

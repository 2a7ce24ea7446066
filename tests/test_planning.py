"""Exact planning against dense-grid brute force; exact policy evaluation; validity checks."""

import numpy as np
import pytest

import synthetic_mdps as sm
from mdp_strategies import default_params
from synthetic_mdps.families.chain import random_policy_reach_probability


def grid_backward_induction(mdp, grid):
    """Brute force: V_h(x) = max over a fixed action grid (G, m); a lower bound on V*."""
    S, H = mdp.n_states, mdp.horizon
    x = np.repeat(np.arange(S), len(grid))
    phi = mdp.features(x, np.tile(grid, (S, 1))).reshape(S, len(grid), -1)
    V = np.zeros((H + 1, S))
    for h in range(H - 1, -1, -1):
        V[h] = (phi @ (mdp.theta[h] + mdp.mu[h] @ V[h + 1])).max(axis=1)
    return V


def action_grid(m, n):
    ticks = np.linspace(-1, 1, n)
    return np.array(np.meshgrid(*([ticks] * m), indexing="ij")).reshape(m, -1).T


# The built-in families (installed plugin families are tested in test_user_families.py).
BUILTIN = sm.registry.BUILTIN_NAMES
# far-trap has one action dimension (its trap lies on the action line).
CASES = [(family, m, {}) for family in BUILTIN for m in (1, 2)
         if not (family == "far-trap" and m > 1)] + [
    ("pl-curved", m, {"optimum_offset": 0.7}) for m in (1, 2)]


@pytest.mark.parametrize("family,m,extra", CASES)
def test_optimal_values_agree_with_dense_grid(family, m, extra):
    kwargs = dict(action_dim=m, horizon=4, **extra)
    kwargs.update(n_states=5) if family == "chain" else kwargs.update(n_states=6, feature_dim=6)
    if family == "pl-curved":
        kwargs.update(feature_dim=7)           # 3m + 1 <= d
    if family == "pl-rotated":
        kwargs.update(feature_dim=3 * m + 2)   # 3m + 2 <= d
    if family == "lower-bound":
        kwargs.update(n_states=2, feature_dim=2 * m + 1, **default_params(family))
    mdp = sm.make(family, seed=11, **kwargs)
    plan = sm.optimal_values(mdp)
    grid = action_grid(m, 4001 if m == 1 else 161)
    # The grid must contain the closed-form maximisers of the pl-bump family's far vertices
    # and the chain's corners; it does (both ends of every axis).
    V_grid = grid_backward_induction(mdp, grid)
    assert np.all(V_grid <= plan.V + plan.gap_bound + 1e-12), "grid beat a certified maximum"
    spacing = 2 / (len(np.unique(grid[:, 0])) - 1)
    # A grid point lies within spacing*sqrt(m)/2 of the maximiser: it loses at most L r^2 / 2
    # per step near an interior max (or first order at a boundary max). Loose on purpose.
    assert np.max(plan.V - V_grid) <= 2e-2 * spacing * mdp.horizon
    assert plan.gap_bound < 1e-6 * mdp.horizon


def test_pl_family_gap_bound_is_rounding_only():
    plan = sm.optimal_values(sm.make("pl-bump", seed=0, horizon=20))
    assert plan.gap_bound < 1e-10 * 20


@pytest.mark.parametrize("family", BUILTIN)
def test_policy_values_of_the_plan_equal_plan_values(family):
    mdp = sm.make(family, seed=5, **default_params(family))
    plan = sm.optimal_values(mdp)
    V = sm.policy_values(mdp, plan.actions)
    np.testing.assert_allclose(V, plan.V, atol=plan.gap_bound + 1e-12, rtol=0)


@pytest.mark.parametrize("family", BUILTIN)
def test_no_other_policy_beats_the_optimum(family):
    mdp = sm.make(family, seed=6, **default_params(family))
    plan = sm.optimal_values(mdp)
    rng = np.random.default_rng(0)
    shape = plan.actions.shape
    for scale in (None, 1e-3, 1e-1, 1.0):
        actions = (rng.uniform(-1, 1, shape) if scale is None
                   else np.clip(plan.actions + scale * rng.standard_normal(shape), -1, 1))
        V = sm.policy_values(mdp, actions)
        assert np.all(V <= plan.V + plan.gap_bound + 1e-12)
    V_random = sm.policy_values(mdp, rng.uniform(-1, 1, shape))
    assert V_random[0, mdp.initial_state] < plan.V[0, mdp.initial_state] - 1e-3   # not vacuous


def test_policy_values_by_explicit_transition_matrices():
    """Independent evaluation: build P_h (S, S) and r_h (S,) for the policy and recurse."""
    mdp = sm.make("random", seed=2, n_states=7, horizon=5)
    actions = np.random.default_rng(1).uniform(-1, 1, (5, 7, mdp.action_dim))
    V = np.zeros((6, 7))
    for h in range(4, -1, -1):
        P = mdp.transition(h, np.arange(7), actions[h])
        r = mdp.rewards(h, np.arange(7), actions[h])
        V[h] = r + P @ V[h + 1]
    np.testing.assert_allclose(sm.policy_values(mdp, actions), V, rtol=0, atol=1e-12)


def test_chain_optimum_has_closed_form():
    mdp = sm.make("chain", seed=0, n_states=8)                      # H = 16
    plan = sm.optimal_values(mdp)
    assert plan.V[0, 0] == pytest.approx(16 - 8 + 1, abs=1e-12)
    # Along the optimal path (state min(h, N-1) at step h) the maximiser is the advance corner;
    # from far-behind states late in the episode the goal is out of reach and the lure wins.
    on_path = plan.actions[np.arange(16), np.minimum(np.arange(16), 7)]
    assert np.all(on_path == 1.0)
    assert np.all(plan.actions[15, :7] == -1.0)


def test_chain_random_policy_needs_exponentially_many_episodes():
    probs = [random_policy_reach_probability(sm.make("chain", n_states=n, action_dim=1))
             for n in (4, 6, 8, 10)]
    ratios = np.array(probs[1:]) / np.array(probs[:-1])
    # two more advances in a row, each with probability 1/3 (p = 2, m = 1), and a horizon
    # that grows by 4: the ratio stays near (1/3)^2 * (small polynomial factor)
    assert np.all(ratios < 0.25)
    assert probs[-1] < 1e-3


def test_chain_reach_probability_matches_simulation():
    mdp = sm.make("chain", n_states=4, action_dim=1, horizon=6)
    rng = np.random.default_rng(0)
    n, hits = 40_000, 0
    state = np.zeros(n, dtype=int)
    reached = np.zeros(n, dtype=bool)
    for h in range(mdp.horizon):
        P = mdp.transition(h, state, rng.uniform(-1, 1, (n, 1)))
        u = rng.uniform(size=n)
        state = (P.cumsum(axis=1) < u[:, None]).sum(axis=1)
        reached |= state == mdp.n_states - 1
    hits = reached.mean()
    p = random_policy_reach_probability(mdp)
    assert abs(hits - p) < 4 * np.sqrt(p * (1 - p) / n)


def test_same_seed_same_mdp_bit_for_bit_and_seeds_differ():
    for family in BUILTIN:
        params = default_params(family)
        a, b = sm.make(family, seed=3, **params), sm.make(family, seed=3, **params)
        assert np.array_equal(a.mu, b.mu) and np.array_equal(a.theta, b.theta)
        x, act = np.arange(a.n_states), np.zeros((a.n_states, a.action_dim))
        assert np.array_equal(a.features(x, act), b.features(x, act))
        assert np.array_equal(sm.optimal_values(a).V, sm.optimal_values(b).V)
        if family != "chain":                      # the chain is deterministic by design
            # pl-rotated's mu can coincide across seeds (at rho = 1 it depends only on which
            # of b, c is the lean coordinate), so the instance's theta is compared too
            c = sm.make(family, seed=4, **params)
            assert not (np.array_equal(a.mu, c.mu) and np.array_equal(a.theta, c.theta))


# -- validate: negative controls ------------------------------------------------------------


def _replace(mdp, **changes):
    import dataclasses
    return dataclasses.replace(mdp, **changes)


def test_validate_accepts_every_default_family():
    for family in BUILTIN:
        sm.validate(sm.make(family, seed=0, **default_params(family)))


def test_validate_rejects_perturbed_mu():
    mdp = sm.make("random", seed=0)
    mu = mdp.mu.copy()
    mu[2, 3, 0] += 0.01
    with pytest.raises(sm.InvalidMDPError, match=r"mu\[h=2, i=3\] sums to"):
        sm.validate(_replace(mdp, mu=mu))
    mu = mdp.mu.copy()
    mu[1, 0, [0, 1]] += [-0.5, 0.5]
    mu[1, 0] = mu[1, 0] / mu[1, 0].sum()
    if mu[1, 0].min() < 0:
        with pytest.raises(sm.InvalidMDPError, match=r"mu\[h=1, i=0, x'=\d+\] .* negative"):
            sm.validate(_replace(mdp, mu=mu))


def test_validate_rejects_reward_outside_unit_interval():
    mdp = sm.make("pl-bump", seed=0)
    theta = mdp.theta.copy()
    theta[4, 1] = 1.5
    with pytest.raises(sm.InvalidMDPError, match=r"theta\[h=4, i=1\] = 1.5 is outside \[0, 1\]"):
        sm.validate(_replace(mdp, theta=theta))


def test_validate_rejects_negative_feature():
    import copy
    mdp = sm.make("pl-bump", seed=0)
    fm = copy.copy(mdp.feature_map)
    fm.p = fm.p.copy()
    fm.p[5, 4] -= 0.3
    fm.p[5, 5] += 0.3                                      # still sums to 1, but negative
    with pytest.raises(sm.InvalidMDPError, match=r"phi\(x=5, .*\)\[4\] = .* is negative"):
        sm.validate(_replace(mdp, feature_map=fm))


def test_policy_values_rejects_bad_actions():
    mdp = sm.make("chain", seed=0)
    with pytest.raises(sm.InvalidMDPError, match="shape"):
        sm.policy_values(mdp, np.zeros((2, 2, 2)))
    bad = np.zeros((mdp.horizon, mdp.n_states, mdp.action_dim))
    bad[0, 0, 0] = 1.5
    with pytest.raises(sm.InvalidMDPError, match="inside the box"):
        sm.policy_values(mdp, bad)


@pytest.mark.parametrize("family,params,match", [
    ("pl-bump", dict(n_states=0), r"n_states must be an integer in \[1, 100000\], got 0"),
    ("pl-bump", dict(feature_dim=7), r"feature_dim must be an even integer"),
    ("pl-bump", dict(reward_margin=2.0), r"reward_margin must be a number in \[0.001, 1\]"),
    ("multimodal", dict(action_dim=4), r"action_dim must be an integer in \[1, 3\], got 4"),
    ("chain", dict(feature_dim=5), r"feature_dim is fixed to n_states \+ 1 = 9, got 5"),
    ("random", dict(horizon=2.5), r"horizon must be an integer"),
    ("random", dict(bogus=1), r"unknown parameter 'bogus' for family 'random'"),
    ("nope", {}, r"unknown family 'nope'"),
])
def test_make_rejects_bad_parameters_naming_them(family, params, match):
    with pytest.raises(sm.InvalidMDPError, match=match):
        sm.make(family, seed=0, **params)


def test_every_module_of_the_families_folder_is_a_registered_family_or_a_named_helper():
    """The folder's contract (``families/__init__``): a module is a family of ``REGISTRY``
    (NAME, PARAMS, make) or one of ``HELPERS``, never neither."""
    import importlib
    from pathlib import Path

    families = importlib.import_module("synthetic_mdps.families")
    folder = Path(families.__file__).parent
    names = {p.stem for p in folder.glob("*.py") if p.stem != "__init__"}
    registered = {m.__name__.rsplit(".", 1)[1] for m in families.REGISTRY.values()}
    assert names == registered | set(families.HELPERS) and not registered & set(families.HELPERS)
    for name in families.HELPERS:
        module = importlib.import_module(f"synthetic_mdps.families.{name}")
        assert not hasattr(module, "NAME") and not hasattr(module, "make"), name
    for module in families.REGISTRY.values():
        assert callable(module.make) and isinstance(module.PARAMS, dict), module.NAME

"""synthetic_mdps.hardness against brute force on small instances: the closed forms equal
independent computations, the maximisations are at least as good as dense grids, and the
certified lower bounds are below the brute-force optima."""

import numpy as np
import pytest

import synthetic_mdps as sm
from synthetic_mdps.hardness import (hardness, per_step_lower_bound, per_step_values,
                                     uniform_features)
from synthetic_mdps.planning import policy_values


def small(seed=0, H=2, **params):
    return sm.make("pl-rotated", seed=seed, n_states=5, horizon=H, **params)


def _brute_grid(n=2001):
    return np.linspace(-1.0, 1.0, n)[:, None]


@pytest.mark.parametrize("seed", range(3))
def test_myopic_and_centre_equal_their_tables_brute_forced(seed):
    mdp = small(seed, H=3)
    diag = hardness(mdp)
    grid = _brute_grid(200_001)                 # argmax within 1e-5: regret within ~1e-5
    S, H = mdp.n_states, mdp.horizon
    table = np.zeros((H, S, 1))
    for h in range(H):
        for x in range(S):
            r = mdp.features(np.full(len(grid), x), grid) @ mdp.theta[h]
            table[h, x] = grid[np.argmax(r)]
    v_star = sm.optimal_values(mdp).V[0, mdp.initial_state]
    brute = v_star - policy_values(mdp, table)[0, mdp.initial_state]
    assert abs(diag.myopic.regret - brute) < 1e-5
    centre = v_star - policy_values(mdp, np.zeros((H, S, 1)))[0, mdp.initial_state]
    assert diag.always_centre.regret == pytest.approx(centre, abs=1e-15)
    assert diag.always_centre.fraction == pytest.approx(centre / v_star)


def test_uniform_law_equals_a_fine_trapezoid_rule_and_the_arc_closed_form():
    mdp = small(1)
    phi_u, err = uniform_features(mdp)
    grid = np.linspace(-1, 1, 200_001)
    for x in range(mdp.n_states):
        phi = mdp.features(np.full(len(grid), x), grid[:, None])
        trapezoid = np.trapezoid(phi, grid, axis=0) / 2.0
        np.testing.assert_allclose(phi_u[x], trapezoid, atol=1e-9)
    # closed form: E cos(Theta a + c) = sin(Theta) cos(c) / Theta over a ~ U[-1, 1]
    fm = mdp.feature_map
    T, c = fm.half_width, fm.arc_turn[:, 0]
    mean_cos = np.sin(T) * np.cos(c) / T
    mean_sin = np.sin(T) * np.sin(c) / T
    expected = fm.state_part + fm.scale[:, None] * (
        fm.centre[0] + mean_cos[:, None] * fm.u1[0] + mean_sin[:, None] * fm.u2[0])
    np.testing.assert_allclose(phi_u, expected, atol=1e-14)
    assert err < 1e-12


def test_eps_floor_is_zero_at_eps_zero_and_uniform_at_one():
    mdp = small(2, H=3)
    assert abs(hardness(mdp, epsilon=0.0).eps_floor.regret) <= 1e-12
    full = hardness(mdp, epsilon=1.0)
    assert full.eps_floor.regret == pytest.approx(full.uniform.regret, abs=1e-14)
    # one step: the floor is linear in eps, eps (V* - V^uniform)
    one = small(2, H=1)
    d = hardness(one, epsilon=0.3)
    assert d.eps_floor.regret == pytest.approx(0.3 * d.uniform.regret, rel=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_best_fixed_action_is_at_least_a_dense_grid_and_above_its_lower_bound(seed):
    mdp = small(seed, H=3)
    diag = hardness(mdp)
    grid = _brute_grid(4001)
    values = per_step_values(mdp, np.repeat(grid[:, None, :], mdp.horizon, axis=1))
    v_star = sm.optimal_values(mdp).V[0, mdp.initial_state]
    brute = v_star - values.max()
    assert diag.best_fixed.regret <= brute + 1e-12
    assert diag.best_fixed.regret >= brute - 1e-6          # a grid this fine is within 1e-6
    assert diag.best_fixed.lower <= brute + 1e-12
    assert diag.best_per_step.regret <= diag.best_fixed.regret + 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_best_per_step_actions_match_a_brute_force_over_both_steps(seed):
    mdp = small(seed, H=2)
    diag = hardness(mdp)
    ticks = np.linspace(-1, 1, 401)
    a0, a1 = np.meshgrid(ticks, ticks, indexing="ij")
    pairs = np.stack([a0.ravel(), a1.ravel()], axis=1)[:, :, None]       # (N, H, m)
    v_star = sm.optimal_values(mdp).V[0, mdp.initial_state]
    brute = v_star - per_step_values(mdp, pairs).max()
    assert diag.best_per_step.regret <= brute + 1e-12
    assert diag.best_per_step.lower <= brute + 1e-12
    assert diag.best_per_step.lower > 0                     # the bound is not vacuous here


def test_lower_bound_is_below_every_per_step_policy_sampled():
    mdp = small(4, H=4)
    plan = sm.optimal_values(mdp)
    lower = per_step_lower_bound(mdp, plan)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (5000, mdp.horizon, 1))
    regrets = plan.V[0, mdp.initial_state] - per_step_values(mdp, actions)
    assert lower <= regrets.min() + 1e-12
    assert lower > 0


def test_spread_is_zero_for_a_state_independent_optimum():
    bandit = sm.make("pl-curved", seed=1, feature_dim=4, horizon=3, n_states=6,
                     optimum_offset=0.5)
    assert np.all(hardness(bandit).spread == 0.0)
    rotated = hardness(small(1, H=3))
    assert rotated.spread.min() > 0.3


def test_bad_input_gets_one_line():
    with pytest.raises(sm.InvalidMDPError, match="epsilon must be a number in"):
        hardness(small(0), epsilon=1.5)
    wide = sm.make("pl-bump", seed=0, feature_dim=8, action_dim=4, horizon=2)
    with pytest.raises(sm.InvalidMDPError) as err:
        hardness(wide)
    assert "action_dim <= 3" in str(err.value) and "\n" not in str(err.value)


def test_describe_prints_the_diagnostics_and_writes_them(tmp_path, capsys):
    from lab.cli import main
    out = tmp_path / "h.json"
    assert main(["mdp", "describe", "pl-rotated", "--mdp-n-states", "5", "--mdp-horizon", "2",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "regret of the myopic policy" in text and "certified >=" in text
    import json
    record = json.loads(out.read_text())
    assert record["hardness"]["myopic"]["fraction"] > 0
    assert main(["mdp", "describe", "pl-rotated", "--epsilon", "-1"]) == 2
    assert "epsilon" in capsys.readouterr().err
    # a family the quadrature refuses: one line in place of the diagnostics, exit 0
    assert main(["mdp", "describe", "pl-bump", "--mdp-action-dim", "4", "--mdp-horizon", "2"]) == 0
    assert "not computed: the uniform-policy diagnostic needs action_dim <= 3" in \
        capsys.readouterr().out


def test_hardness_table_writes_one_row_per_instance_of_the_study(tmp_path):
    import csv
    from lmclsvi.hardness_table import main
    out = tmp_path / "h.csv"
    assert main(["testbed-rl-smoke", "--csv", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert [int(r["mdp_seed"]) for r in rows] == [0, 1]
    direct = hardness(sm.make("pl-rotated", seed=1, reward_noise="bernoulli"))
    assert float(rows[1]["myopic_fraction"]) == pytest.approx(direct.myopic.fraction, rel=1e-5)
    assert float(rows[1]["spread_min"]) == pytest.approx(direct.spread.min(), rel=1e-5)

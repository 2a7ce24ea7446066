"""lower-bound: the hypercube instance is the linear MDP its docstring writes; its argmax is the
certified vertex (brute force, with a wrong argmax as negative control); the gap is
c sqrt(delta / K); the regret closed forms and the lower bound's identity; refusals."""

import itertools
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import synthetic_mdps as sm
from lab.cli import main
from synthetic_mdps.families.lower_bound import (GOAL, WAIT, HypercubeFeatures, regret_bounds,
                                                 signs, smallest_budget)


def make(m=2, H=4, K=4000, **kw):
    return sm.make("lower-bound", seed=kw.pop("seed", 0), feature_dim=2 * m + 1, horizon=H,
                   budget_episodes=K, **kw)


def direct_features(m, x, a):
    """phi from the docstring's formula, coordinate by coordinate."""
    phi = np.zeros(a.shape[:-1] + (2 * m + 1,))
    for i in range(m):
        phi[..., 2 * i] = (1 + a[..., i]) / (2 * m)
        phi[..., 2 * i + 1] = (1 - a[..., i]) / (2 * m)
    phi[x == GOAL] = 0.0
    phi[x == GOAL, -1] = 1.0
    return phi


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 6), st.integers(2, 6),
       st.floats(0.01, 10.0), st.floats(1e-3, 0.5), st.integers(0, 10**6))
def test_the_instance_is_the_hypercube_linear_mdp_of_the_docstring(seed, m, H, c, delta, extra):
    K = smallest_budget(c, m, delta) + extra
    mdp = make(m, H, K, seed=seed, gap_scale=c, base_probability=delta)
    sm.validate(mdp)
    rng = np.random.default_rng(seed)
    x = rng.integers(0, 2, 64)
    a = rng.uniform(-1, 1, (64, m))
    a[:16] = np.sign(a[:16])
    np.testing.assert_allclose(mdp.features(x, a), direct_features(m, x, a), atol=1e-15)
    sigma = signs(mdp)
    assert set(np.unique(sigma)) <= {-1.0, 1.0}
    gap = c * math.sqrt(delta / K)
    for h in range(H):
        P = mdp.transition(h, x, a)
        expected = np.where(x == WAIT, delta + gap * (a * sigma[h]).sum(axis=1), 1.0)
        np.testing.assert_allclose(P[:, GOAL], expected, atol=1e-14)
        assert np.all((P[x == WAIT, GOAL] >= delta / 2 - 1e-15)
                      & (P[x == WAIT, GOAL] <= 1.5 * delta + 1e-15))
        np.testing.assert_array_equal(mdp.rewards(h, x, a), (x == GOAL).astype(float))


def test_instance_seeds_draw_the_signs_uniformly():
    draws = np.stack([signs(make(m=4, H=5, seed=s)) for s in range(400)])      # (400, 5, 4)
    assert abs(draws.mean()) < 4 * 1 / math.sqrt(draws.size)
    assert len({d.tobytes() for d in draws}) > 390          # 2^20 sign tables: no repeats
    # the same seed gives the same signs; nothing else in the instance depends on the seed
    a, b = make(seed=7), make(seed=7)
    assert np.array_equal(a.mu, b.mu)
    assert np.array_equal(make(seed=1).theta, make(seed=2).theta)


# -- the certified argmax -------------------------------------------------------------------


def brute_force_holds(fm, w, n_grid=41):
    """Does ``fm.maximize(w)`` attain the max over every vertex and a dense grid, within its
    certified error, at both states?"""
    best = fm.maximize(w)
    m = fm.action_dim
    ticks = np.linspace(-1, 1, n_grid if m <= 2 else 5)
    grid = np.array(list(itertools.product(ticks, repeat=m)))
    for x in (WAIT, GOAL):
        q = fm.q_value(np.full(len(grid), x), grid, w)
        attained = fm.q_value(np.array([x]), best.actions[x][None], w)[0]
        if not (np.all(np.abs(best.actions[x]) <= 1) and attained == pytest.approx(best.values[x])
                and attained >= q.max() - best.error[x]):
            return False
    return True


class FirstSignWrong(HypercubeFeatures):
    """A plausible bug: the vertex of the first dimension taken from the wrong coordinate."""

    def maximize(self, w, states=None):
        out = super().maximize(w, states)
        out.actions[WAIT, 0] = -out.actions[WAIT, 0]
        return out


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 3), st.integers(0, 2**31 - 1))
def test_maximiser_is_certified_against_brute_force_and_a_wrong_one_is_caught(m, seed):
    w = np.random.default_rng(seed).uniform(-3, 3, 2 * m + 1)
    assert brute_force_holds(HypercubeFeatures(m), w)
    assert not brute_force_holds(FirstSignWrong(m), w)          # the negative control


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 6), st.integers(0, 2**31 - 1), st.booleans())
def test_the_in_program_argmax_is_the_host_one_bit_for_bit(m, seed, with_ties):
    from lmclsvi.jax64 import jnp                 # float64, as inside an agent's program
    from lmclsvi.linear_env import LinearEnv
    w = np.random.default_rng(seed).uniform(-3, 3, 2 * m + 1)
    if with_ties:
        w[1::2][: m // 2 + 1] = w[0:-1:2][: m // 2 + 1]     # tied pairs: the centre coordinate
    fm = HypercubeFeatures(m)
    host = fm.maximize(w).actions
    np.testing.assert_array_equal(np.asarray(fm.maximize_actions(jnp.asarray(w), jnp)), host)
    env = LinearEnv(make(m=m, H=2, K=smallest_budget(1.0, m, 0.5) * 4))
    assert env.maximizes_in_program               # no host callback in the agents' programs
    np.testing.assert_array_equal(np.asarray(env.maximize(jnp.asarray(w))), host)
    if with_ties:
        assert np.all(host[WAIT, : m // 2 + 1] == 0.0)


def test_planner_values_and_actions_have_the_closed_form():
    for m, H, K in ((1, 2, 500), (3, 6, 4000), (8, 12, 40000)):
        mdp = make(m, H, K)
        plan = sm.optimal_values(mdp)
        p = mdp.params
        p_star = p["base_probability"] + m * p["gap_scale"] * math.sqrt(p["base_probability"] / K)
        t = H - 1 - np.arange(H)                       # steps left after this one
        V_wait = t - (1 - p_star) * (1 - (1 - p_star) ** t) / p_star
        np.testing.assert_allclose(plan.V[:H, WAIT], V_wait, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plan.V[:H, GOAL], H - np.arange(H), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(plan.actions[:-1, WAIT], signs(mdp)[:-1])
        assert plan.gap_bound < 1e-12 * H


def test_no_pl_claim_theory_mode_refused_and_one_ascent_step_reaches_the_vertex():
    import lmclsvi
    from lmclsvi.config import ConfigError, check_theory_applies
    mdp = make(m=3)
    fm = mdp.feature_map
    assert not fm.claims_pl and np.all(fm.lipschitz_bound(np.ones(7)) == 0)
    with pytest.raises(ConfigError, match="mode='theory' needs Prop. C.3's t"):
        check_theory_applies(mdp, lmclsvi.AgentConfig(mode="theory"))
    rng = np.random.default_rng(0)
    for _ in range(20):
        w, a0 = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, (1, 3))
        g = fm.q_gradient(np.array([WAIT]), a0, w)
        # the gradient is the same everywhere (L = 0 is the true constant) ...
        np.testing.assert_allclose(fm.q_gradient(np.array([WAIT]), -a0, w), g, atol=1e-15)
        # ... so the agents' ascent step 1 / max(L, 1e-10) lands on the certified vertex
        np.testing.assert_array_equal(np.clip(a0 + 1e10 * g, -1, 1)[0], fm.maximize(w).actions[WAIT])


# -- the gap and the regret closed forms -----------------------------------------------------


def shift_from_mu(mdp):
    """m Delta read back from mu: half the P(goal) difference of a pair, (H, m)."""
    to_goal = mdp.mu[:, :, GOAL]
    return (to_goal[:, 0:-1:2] - to_goal[:, 1:-1:2]) / 2 * signs(mdp)


@pytest.mark.parametrize("m,H,c", [(1, 3, 1.0), (4, 10, 1.0), (8, 5, 0.35), (2, 20, 3.0)])
def test_gap_is_c_sqrt_delta_over_K_for_every_sign(m, H, c):
    K0 = smallest_budget(c, m, 1 / H)
    for K in (K0, 4 * K0, 16 * K0):
        mdp = make(m, H, K, gap_scale=c)
        gap = shift_from_mu(mdp) / m                                # (H, m), all equal
        np.testing.assert_allclose(gap, c * math.sqrt((1 / H) / K), rtol=1e-12)
        assert regret_bounds(mdp).per_sign_gap == pytest.approx(gap[0, 0], rel=1e-12)
    # quadrupling K halves the gap; the feature-space gap m Delta grows like m at fixed K
    small, big = make(m, H, 4 * K0, gap_scale=c), make(m, H, 16 * K0, gap_scale=c)
    np.testing.assert_allclose(shift_from_mu(small) / shift_from_mu(big), 2.0, rtol=1e-12)
    wide = make(2 * m, H, 16 * K0, gap_scale=c)
    np.testing.assert_allclose(shift_from_mu(wide)[0, 0] / shift_from_mu(big)[0, 0], 2.0,
                               rtol=1e-12)


def test_below_the_smallest_budget_is_refused_naming_the_range():
    assert smallest_budget(1.0, 4, 0.1) == 640
    make(m=4, H=10, K=640)
    with pytest.raises(sm.InvalidMDPError,
                       match=r"budget_episodes must be an integer in \[640, 1000000000\] for "
                             r"gap_scale=1, action_dim=4, base_probability=0.1 .* got 639"):
        make(m=4, H=10, K=639)


def constant_probability_regret(mdp, p):
    """Exact per-episode regret of a policy with P_h(goal | 0) = p[h], by its own recursion."""
    H = mdp.horizon
    V_goal, V_wait = 0.0, 0.0
    for h in range(H - 1, -1, -1):
        V_goal, V_wait = 1.0 + V_goal, p[h] * V_goal + (1 - p[h]) * V_wait
    return sm.optimal_values(mdp).V[0, WAIT] - V_wait


def test_regret_of_any_policy_is_the_performance_difference_sum_over_signs():
    """regret = sum_h P(x_h = 0) Delta G_h sum_i (1 - sigma a): the identity the lower bound
    is built on, for random Markov policies (interior and vertex actions)."""
    mdp = make(m=3, H=6, K=2000)
    plan = sm.optimal_values(mdp)
    b, sigma = regret_bounds(mdp, plan), signs(mdp)
    G = plan.V[1:, GOAL] - plan.V[1:, WAIT]
    rng = np.random.default_rng(0)
    for vertex in (False, True, False, True):
        actions = rng.uniform(-1, 1, (6, 2, 3))
        if vertex:
            actions = np.sign(actions)
        p = np.array([mdp.transition(h, np.array([WAIT]), actions[h, WAIT][None])[0, GOAL]
                      for h in range(6)])                           # P_h(goal | 0, pi_h(0))
        at_wait = np.concatenate([[1.0], np.cumprod(1 - p)[:-1]])
        identity = (at_wait * b.per_sign_gap * G * (1 - sigma * actions[:, WAIT]).sum(1)).sum()
        assert sm.policy_regret(mdp, actions, plan) == pytest.approx(identity, rel=1e-12, abs=1e-15)
        assert sm.policy_regret(mdp, actions, plan) == pytest.approx(
            constant_probability_regret(mdp, p), rel=1e-12, abs=1e-15)


def test_centre_random_and_worst_regrets_have_their_closed_forms():
    mdp = make(m=1, H=3, K=500)
    b = regret_bounds(mdp)
    delta, shift = mdp.params["base_probability"], b.per_sign_gap
    K = 500
    assert b.centre / K == pytest.approx(constant_probability_regret(mdp, [delta] * 3), rel=1e-12)
    assert b.worst / K == pytest.approx(constant_probability_regret(mdp, [delta - shift] * 3),
                                        rel=1e-12)
    # uniformly random actions: every vertex table at the waiting state, equally likely, has
    # the centre's expected value (P is affine in a, and so is V in each step's action)
    tables = [np.array(t, dtype=float).reshape(3, 1) for t in itertools.product([-1, 1], repeat=3)]
    mean = np.mean([sm.policy_regret(mdp, np.stack([t, np.zeros((3, 1))], axis=1))
                    for t in tables])
    assert mean == pytest.approx(b.centre / K, rel=1e-12)
    # the worst policy is the anti-oracle: nothing loses more
    rng = np.random.default_rng(1)
    for _ in range(50):
        assert sm.policy_regret(mdp, rng.uniform(-1, 1, (3, 2, 1))) <= b.worst / K + 1e-15


def test_lower_bound_and_centre_regret_scale_like_m_H_to_the_three_halves_sqrt_K():
    """Over the budget, at delta = 1/H: centre regret / (m H^1.5 sqrt(K)) tends to
    c (1 - 2/e) and the lower bound's ratio stays within a constant band, whatever m, H, K."""
    ratios = {}
    for m, H in ((2, 5), (4, 10), (8, 20), (16, 40)):
        for K in (smallest_budget(1.0, m, 1 / H) * 4, smallest_budget(1.0, m, 1 / H) * 64):
            b = regret_bounds(make(m, H, K))
            ratios[m, H, K] = (b.lower / b.scale, b.centre / b.scale, b.worst / b.scale)
            assert 0 < b.lower < b.centre < b.worst
            # KL per sign over the budget: between 4c^2/1.5 and 8c^2/(1 - delta), here c = 1
            assert 4 / 1.5 < b.information < 8 / (1 - 1 / H)
    lower, centre, worst = np.array(list(ratios.values())).T
    assert np.all(np.abs(centre - (1 - 2 / math.e)) < 0.03)
    assert np.all(np.abs(worst - 2 * (1 - 2 / math.e)) < 0.06)
    assert lower.max() / lower.min() < 1.6
    # and a mis-scaled gap (Delta ~ 1/K instead of 1/sqrt(K)) would not be flat: the negative
    # control on the ratio itself
    b1, b2 = regret_bounds(make(4, 10, 2560)), regret_bounds(make(4, 10, 16 * 2560))
    assert (b2.centre / 4) / b1.centre == pytest.approx(1.0, rel=0.06)     # sqrt(16) = 4
    assert abs((b2.centre / 16) / b1.centre - 1.0) > 0.5


# -- refusals and the command line ------------------------------------------------------------


def test_missing_budget_is_refused_in_one_line_naming_it():
    with pytest.raises(sm.InvalidMDPError,
                       match=r"^lower-bound: budget_episodes is required .*budget_episodes must "
                             r"be an integer in \[1, 1e\+09\]$"):
        sm.make("lower-bound", seed=0, feature_dim=5)
    for bad in (0, 2.5, "4000", True):
        with pytest.raises(sm.InvalidMDPError, match=r"budget_episodes must be an integer"):
            sm.make("lower-bound", budget_episodes=bad)
    with pytest.raises(sm.InvalidMDPError, match=r"feature_dim must be an odd integer"):
        sm.make("lower-bound", feature_dim=8, budget_episodes=4000)
    with pytest.raises(sm.InvalidMDPError, match=r"n_states must be an integer in \[2, 2\]"):
        sm.make("lower-bound", n_states=3, budget_episodes=4000)


def test_command_line_refuses_a_missing_budget_before_any_work(capsys, tmp_path):
    out = tmp_path / "plots"
    for argv in (["mdp", "describe", "lower-bound", "--feature-dim", "5"],
                 ["run", "--family", "lower-bound", "--episodes", "3", "--seeds", "1",
                  "--no-progress", "--out", str(out)]):
        assert main(argv) == 2
        stdout, err = capsys.readouterr()
        assert stdout == "" and err.count("\n") == 1
        assert "budget_episodes is required" in err and "[1, 1e+09]" in err
    sweep = tmp_path / "lb.toml"
    sweep.write_text("episodes = 3\n[[study]]\nmdp = [{ family = 'lower-bound', horizon = 3 }]\n"
                     "agents = [{ agent = 'random' }]\n")
    store = tmp_path / "s.sqlite"
    assert main(["sweep", str(sweep), "--store", str(store), "--no-progress"]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and "budget_episodes is required" in err
    assert not out.exists() and list(tmp_path.iterdir()) == [sweep]        # nothing written


def test_a_sweep_whose_largest_d_the_budget_refuses_stops_before_any_store(capsys, tmp_path):
    # the d-headroom study's c = 5 and K = 32,000 admit d = 17 (K >= 500 m^2) but not d = 33
    sweep = tmp_path / "d.toml"
    sweep.write_text("episodes = 32000\n[[study]]\nmdp = [{ family = 'lower-bound', "
                     "feature_dim = [5, 17, 33], horizon = 5, budget_episodes = 32000, "
                     "gap_scale = 5.0 }]\nagents = [{ agent = 'eps-greedy' }]\n")
    store = tmp_path / "s.sqlite"
    assert main(["sweep", str(sweep), "--store", str(store), "--no-progress"]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1
    assert "budget_episodes must be an integer in [128000, 1000000000]" in err
    assert "action_dim=16" in err and not store.exists()
    sweep.write_text(sweep.read_text().replace("[5, 17, 33]", "[5, 17]"))   # the control
    assert main(["sweep", str(sweep), "--store", str(store), "--dry-run"]) == 0


def test_mdp_list_and_describe_show_the_parameters_with_ranges(capsys):
    assert main(["mdp", "list"]) == 0
    listing = capsys.readouterr().out.split("lower-bound\n", 1)[1]
    for needle in ("--mdp-budget-episodes", "[1, 1e+09] required", "--mdp-gap-scale",
                   "[0.01, 10]", "--mdp-base-probability", "[0.001, 0.5] default derived",
                   "--mdp-feature-dim"):
        assert needle in listing
    assert main(["mdp", "describe", "lower-bound", "--budget-episodes", "2000",
                 "--feature-dim", "5", "--horizon", "5"]) == 0
    out = capsys.readouterr().out
    for needle in ("S=2 d=5 m=2 H=5", "K = 2000 (allowed [80, 1000000000] here)",
                   "regret over K: lower bound", "centre / worst"):
        assert needle in out
    assert re.search(r"analytic L at \(h=1, x_1\) +0\n", out)


def test_family_doc_states_the_construction_and_where_the_bound_stops():
    doc = sm.family_doc("lower-bound")
    for needle in ("Delta = c sqrt(delta / K)", "Bretagnolle-Huber", "Where it does not carry",
                   "H^{3/2}", "Zhou, Gu & Szepesvari 2021"):
        assert needle in doc


@pytest.mark.slow
def test_algorithm3_learns_below_the_non_learning_regret_and_greedy_sampling_does_not():
    """At c = 2 (about 16 nats per sign over the budget) Algorithm 3 at beta = 1 beats the
    centre policy by a clear margin, averaged over instances; at beta = 1e3 its samples are
    nearly the ridge mean, it locks into the first vertices it tries (data at one vertex of a
    pair never informs the other coordinate) and does not: the negative control."""
    import lmclsvi
    ratios = {}
    for beta in (1.0, 1e3):
        cfg = lmclsvi.AgentConfig(agent="lmc-lsvi", ascent_steps=1, inverse_temperature=beta)
        out = []
        for seed in range(3):
            mdp = make(m=2, H=5, K=2000, seed=seed, gap_scale=2.0)
            res = lmclsvi.run(mdp, cfg, 2000, seeds=[0, 1], progress=False)
            out.append(res.cumulative_regret[:, -1] / regret_bounds(mdp).centre)
        ratios[beta] = float(np.mean(out))
    assert ratios[1.0] < 0.65 and ratios[1e3] > 0.8, ratios

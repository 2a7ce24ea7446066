"""Algorithm 3 and its baselines: closed forms, invariances, negative controls."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import lmclsvi
import synthetic_mdps as sm
from lmclsvi import stats
from lmclsvi.episode import make_agent
from lmclsvi.linear_env import LinearEnv
from lmclsvi.runner import resolve_constants

TINY = dict(n_states=5, feature_dim=4, action_dim=1, horizon=3)


def tiny_mdp(seed=0, **overrides):
    return sm.make("pl-bump", seed=seed, **{**TINY, **overrides})


def quick(agent="lmc-lsvi", **kw):
    base = dict(agent=agent, lmc_steps=15, ascent_steps=8)
    if agent in ("eps-ts", "lmc-lsvi-optimistic"):
        base["n_chains"] = 3
    return lmclsvi.AgentConfig(**{**base, **kw})


SAMPLERS = lmclsvi.config.STEP_SAMPLERS        # the posterior draw: test_agent_bandit_ts.py


@pytest.mark.parametrize("agent,sampler", [("lmc-lsvi", "exact-law"), ("lmc-lsvi", "chain"),
                                           ("lsvi-ucb", "exact-law"), ("eps-ts", "exact-law")])
def test_sufficient_statistics_trajectory_equals_naive_recomputation(agent, sampler):
    mdp = tiny_mdp()
    cfg = quick(agent, lmc_sampler=sampler)
    fast = lmclsvi.run(mdp, cfg, 25, seeds=[3, 4], record_policies=True, progress=False)
    naive = lmclsvi.run(mdp, cfg, 25, seeds=[3, 4], record_policies=True, progress=False,
                        naive_reference=True)
    np.testing.assert_allclose(fast.policies, naive.policies, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.regret, naive.regret, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.diagnostics["condition_number"],
                               naive.diagnostics["condition_number"], rtol=1e-9)
    assert fast.regret.sum() > 1e-3          # the trajectories are not trivially equal


def test_same_seed_same_result_bit_for_bit_and_seeds_differ():
    mdp = tiny_mdp()
    cfg = quick()
    a = lmclsvi.run(mdp, cfg, 30, seeds=[0, 1], record_policies=True, progress=False)
    b = lmclsvi.run(mdp, cfg, 30, seeds=[0, 1], record_policies=True, progress=False)
    assert np.array_equal(a.regret, b.regret) and np.array_equal(a.policies, b.policies)
    assert not np.array_equal(a.policies[0], a.policies[1])


def test_a_seed_gives_the_same_result_alone_or_in_a_batch():
    mdp = tiny_mdp()
    cfg = quick()
    both = lmclsvi.run(mdp, cfg, 20, seeds=[0, 1], record_policies=True, progress=False)
    alone = lmclsvi.run(mdp, cfg, 20, seeds=[1], record_policies=True, progress=False)
    np.testing.assert_allclose(both.policies[1], alone.policies[0], rtol=0, atol=1e-12)


# Compilations seen by this process (jit tracing and XLA compiles), for the tests below.
COMPILE_EVENTS = []
jax.monitoring.register_event_duration_secs_listener(
    lambda name, seconds, **kw: COMPILE_EVENTS.append(name)
    if name in ("/jax/core/compile/jaxpr_trace_duration",
                "/jax/core/compile/backend_compile_duration") else None)


def test_second_call_with_the_same_shapes_compiles_nothing():
    """Another instance of the family, other beta / epsilon / lambda / J / t*, theory mode,
    another ascent start rule or a fixed ascent step: the MDP's arrays and the agent's numbers
    are arguments of one cached program."""
    lmclsvi.run(tiny_mdp(seed=0), quick(), 12, seeds=[0, 1], progress=False)
    COMPILE_EVENTS.clear()
    other = quick(inverse_temperature=3.0, epsilon=0.3, regularization=0.5, lmc_steps=4,
                  ascent_steps=5, lmc_step_size=0.01)
    lmclsvi.run(tiny_mdp(seed=3), other, 12, seeds=[5, 6], progress=False)
    lmclsvi.run(tiny_mdp(seed=4), lmclsvi.AgentConfig(mode="theory"), 12, seeds=[0, 1],
                progress=False)
    for init in ("centre", "uniform", "best-of-n"):
        lmclsvi.run(tiny_mdp(seed=4), quick(ascent_init=init, ascent_step_size=0.3), 12,
                    seeds=[0, 1], progress=False)
    assert COMPILE_EVENTS == []
    lmclsvi.run(tiny_mdp(seed=4), quick(ascent_init="best-of-n", ascent_starts=2), 12,
                seeds=[0, 1], progress=False)
    assert COMPILE_EVENTS                           # another program: the listener sees it


def test_a_cached_program_gives_what_a_fresh_process_computes(tmp_path):
    """Run B after A in this process (B reuses A's program) and B alone in a fresh process
    (no persistent cache): the same bits."""
    import os
    import subprocess
    import sys
    lmclsvi.run(tiny_mdp(seed=0), quick(), 10, seeds=[0], progress=False)
    here = lmclsvi.run(tiny_mdp(seed=5), quick(inverse_temperature=40.0, epsilon=0.2), 10,
                       seeds=[2, 3], record_policies=False, progress=False)
    code = ("import numpy as np, lmclsvi, synthetic_mdps as sm\n"
            "mdp = sm.make('pl-bump', seed=5, n_states=5, feature_dim=4, action_dim=1, horizon=3)\n"
            "cfg = lmclsvi.AgentConfig(lmc_steps=15, ascent_steps=8, inverse_temperature=40.0,"
            " epsilon=0.2)\n"
            "r = lmclsvi.run(mdp, cfg, 10, seeds=[2, 3], progress=False)\n"
            f"np.save({str(tmp_path / 'fresh.npy')!r}, r.regret)\n")
    env = dict(os.environ, LMCLSVI_JAX_CACHE="off")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=600)
    assert np.array_equal(np.load(tmp_path / "fresh.npy"), here.regret)


def test_persistent_compilation_cache_directory_and_switch(monkeypatch, tmp_path):
    from lmclsvi.jax64 import compilation_cache_dir
    monkeypatch.setenv("LMCLSVI_JAX_CACHE", str(tmp_path))
    assert compilation_cache_dir() == str(tmp_path)
    for off in ("off", "0", "none", ""):
        monkeypatch.setenv("LMCLSVI_JAX_CACHE", off)
        assert compilation_cache_dir() is None
    monkeypatch.delenv("LMCLSVI_JAX_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compilation_cache_dir() == str(tmp_path / "lmclsvi" / "jax")


def test_jit_and_no_jit_agree():
    mdp = tiny_mdp(n_states=3, horizon=2)
    cfg = quick(lmc_steps=4, ascent_steps=3)
    jitted = lmclsvi.run(mdp, cfg, 3, seeds=[5], record_policies=True, progress=False)
    with jax.disable_jit():
        eager = lmclsvi.run(mdp, cfg, 3, seeds=[5], record_policies=True, progress=False,
                            use_jit=False)
    np.testing.assert_allclose(jitted.policies, eager.policies, rtol=0, atol=1e-10)
    np.testing.assert_allclose(jitted.regret, eager.regret, rtol=0, atol=1e-10)


def test_jax_policy_values_equal_the_planner_module():
    mdp = sm.make("random", seed=1, n_states=6, horizon=4)
    actions = np.random.default_rng(0).uniform(-1, 1, (4, 6, mdp.action_dim))
    np.testing.assert_allclose(np.asarray(LinearEnv(mdp).policy_values(jnp.asarray(actions))),
                               sm.policy_values(mdp, actions), rtol=0, atol=1e-12)


def expected_transition_data(mdp, n_actions, regularization, seed=0):
    """Sufficient statistics of 'full coverage' data with *expected* next-state counts.

    With N_h += phi P_h(.|x, a)^T the targets are exactly linear, b_h = (Lambda_h - lambda I)
    (theta_h + mu_h V_{h+1}), so the ridge solution is w*_h up to the lambda bias.
    """
    rng = np.random.default_rng(seed)
    H, d, S = mdp.horizon, mdp.feature_dim, mdp.n_states
    x = np.repeat(np.arange(S), n_actions)
    a = rng.uniform(-1, 1, (len(x), mdp.action_dim))
    phi = mdp.features(x, a)
    gram = np.stack([regularization * np.eye(d) + phi.T @ phi] * H)
    phi_reward = np.stack([phi.T @ (phi @ mdp.theta[h]) for h in range(H)])
    phi_next = np.stack([phi.T @ (phi @ mdp.mu[h]) for h in range(H)])
    return stats.SufficientStats(jnp.asarray(gram), jnp.asarray(phi_reward), jnp.asarray(phi_next))


@pytest.mark.parametrize("agent,ascent_steps,sampler", [("lmc-lsvi-exact", 0, "exact-law"),
                                                        ("lmc-lsvi-exact", 0, "chain"),
                                                        ("lmc-lsvi", 400, "exact-law")])
def test_infinite_beta_with_full_coverage_reproduces_dynamic_programming(agent, ascent_steps,
                                                                         sampler):
    """beta -> inf: LMC collapses to the ridge solution; with exact-target data that is w*_h,
    so the backward pass is exact DP (certified argmax, or converged ascent on the PL family)."""
    # Strong curvature: s(x, a) sweeps most of [0, 1], so the data's Gram is well conditioned
    # and 20k LMC steps converge.
    mdp = tiny_mdp(seed=2, n_states=4, horizon=3, curvature_min=5.0, curvature_max=10.0)
    cfg = lmclsvi.AgentConfig(agent=agent, regularization=1e-10, inverse_temperature=1e16,
                              lmc_steps=20_000, ascent_steps=ascent_steps, ascent_init="centre",
                              lmc_sampler=sampler)
    consts = resolve_constants(mdp, cfg, 100)
    plan = sm.optimal_values(mdp)
    agent_fns = make_agent(LinearEnv(mdp), cfg, consts, float(plan.V[0, 0]))
    state = agent_fns.init(jax.random.key(0))
    state = state._replace(data=expected_transition_data(mdp, 6, 1e-10))
    policy, values, _ = jax.jit(agent_fns.plan)(state, jax.random.key(1))
    np.testing.assert_allclose(np.asarray(values), plan.V[:-1], rtol=0, atol=1e-6)
    V_policy = sm.policy_values(mdp, np.asarray(policy))
    assert V_policy[0, 0] >= plan.V[0, 0] - 1e-6


def test_finite_beta_is_not_dynamic_programming_negative_control():
    mdp = tiny_mdp(seed=2, n_states=4, horizon=3)
    cfg = lmclsvi.AgentConfig(agent="lmc-lsvi-exact", regularization=1e-10,
                              inverse_temperature=1.0, lmc_steps=2000)
    plan = sm.optimal_values(mdp)
    agent_fns = make_agent(LinearEnv(mdp), cfg, resolve_constants(mdp, cfg, 100), 0.0)
    state = agent_fns.init(jax.random.key(0))._replace(data=expected_transition_data(mdp, 6, 1e-10))
    _, values, _ = jax.jit(agent_fns.plan)(state, jax.random.key(1))
    assert np.abs(np.asarray(values) - plan.V[:-1]).max() > 1e-3


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_diverging_sampler_raises_naming_episode_and_step(sampler):
    with pytest.raises(lmclsvi.SamplerDivergedError,
                       match=r"LMC diverged .* at episode \d+, step h=\d+, seed 0"):
        lmclsvi.run(tiny_mdp(), quick(lmc_step_size=10.0, lmc_steps=400, lmc_sampler=sampler),
                    5, seeds=[0], progress=False)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_step_size_at_the_stability_limit_raises_even_when_the_iterate_is_finite(sampler):
    """eta = 1 / lambda_max (lambda_max = lambda = 1 before any data): A has eigenvalue -1, the
    chain's variance grows without bound, yet one step stays finite; both samplers refuse."""
    with pytest.raises(lmclsvi.SamplerDivergedError, match=r"at episode 1, step h=1, seed 0"):
        lmclsvi.run(tiny_mdp(), quick(lmc_step_size=1.0, lmc_steps=1, lmc_sampler=sampler),
                    2, seeds=[0], progress=False)
    res = lmclsvi.run(tiny_mdp(), quick(lmc_step_size=0.05, lmc_steps=1, lmc_sampler=sampler),
                      2, seeds=[0], progress=False)                   # inside: runs
    assert np.all(res.diagnostics["lmc_step_size"] == 0.05)


# --------------------------------------------------------------------------------------
# Tests that kill three mutants of Algorithm 3, for both samplers: the warm start (a), the theory
# step size eta_k = 1/(4 lambda_max) (b), the clip at exactly H - h + 1 (c).
# --------------------------------------------------------------------------------------


def _agent(mdp, cfg, n_episodes=100):
    return make_agent(LinearEnv(mdp), cfg, resolve_constants(mdp, cfg, n_episodes), 0.0)


def _chain_law(w0, gram, b, eta, beta, J):
    """Law of J steps of w' = w - 2 eta (gram w - b) + sqrt(2 eta / beta) eps from w0, by
    iterating the moments in numpy (independent of lmclsvi.lmc)."""
    d = len(w0)
    A = np.eye(d) - 2.0 * eta * gram
    mean, cov = np.asarray(w0, float), np.zeros((d, d))
    for _ in range(J):
        mean, cov = A @ mean + 2.0 * eta * b, A @ cov @ A.T + 2.0 * eta / beta * np.eye(d)
    return mean, cov


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("lmc_steps", [1, None])
def test_next_sample_law_given_the_warm_start_and_the_theory_step_size(sampler, lmc_steps):
    """Plans from one agent state, many keys: the last step's sample (its targets are r, as
    V_H = 0, so its law is one Gaussian) has the law of J chain steps from the state's warm
    start w0 with eta = 1/(4 lambda_max(Lambda)) and, for lmc_steps=None, J = ceil(2 kappa
    log(4HKd)), all recomputed here from the Gram matrix. The laws of the mutants are
    rejected: restarting from 0 (a; visible at J = 1, where the start is most of the law) and
    eta = 0.5/lambda_max (b)."""
    from proofs_check.lmc_law import gaussian_fit
    mdp = tiny_mdp(seed=2, n_states=4, horizon=3)
    H, d, K, beta = mdp.horizon, mdp.feature_dim, 100, 10.0
    cfg = lmclsvi.AgentConfig(lmc_steps=lmc_steps, ascent_steps=1, inverse_temperature=beta,
                              lmc_sampler=sampler)
    agent = _agent(mdp, cfg, K)
    data = expected_transition_data(mdp, 6, 1.0)
    w0 = np.linspace(-2.0, 3.0, d)
    state = agent.init(jax.random.key(0))._replace(
        data=data, chains=jnp.broadcast_to(jnp.asarray(w0), (1, H, d)))
    keys = jax.random.split(jax.random.key(1), 20_000)
    _, _, outs = jax.jit(jax.vmap(lambda k: agent.plan(state, k)))(keys)
    samples = np.asarray(outs.chains[:, H - 1, 0])                      # (N, d)
    gram, b = np.asarray(data.gram[H - 1]), np.asarray(data.phi_reward[H - 1])
    lam = np.linalg.eigvalsh(gram)
    eta = 0.25 / lam[-1]                                                # Theorem C.10
    J = lmc_steps or int(np.ceil(2 * lam[-1] / lam[0] * np.log(4 * H * K * d)))
    assert np.all(np.asarray(outs.lmc_steps[:, H - 1]) == J)
    assert gaussian_fit(samples, *_chain_law(w0, gram, b, eta, beta, J))["passed"]
    assert not gaussian_fit(samples, *_chain_law(w0, gram, b, 2 * eta, beta, J))["passed"]
    if lmc_steps == 1:
        assert not gaussian_fit(samples, *_chain_law(0 * w0, gram, b, eta, beta, J))["passed"]


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_each_episode_warm_starts_the_next_from_its_own_sample(sampler):
    mdp = tiny_mdp()
    agent = _agent(mdp, quick(lmc_sampler=sampler))
    plan, episode = jax.jit(agent.plan), jax.jit(agent.episode)
    state = agent.init(jax.random.key(0))
    for k in range(3):
        key = jax.random.fold_in(jax.random.key(0), k)
        _, _, outs = plan(state, jax.random.split(key)[0])     # episode's own plan key
        new, _ = episode(state, key, k)
        np.testing.assert_array_equal(new.chains, jnp.swapaxes(outs.chains, 0, 1))
        assert not np.array_equal(new.chains, state.chains)
        state = new


@pytest.mark.parametrize("agent_name", lmclsvi.agents.AGENTS)
def test_episode_is_act_on_the_episodes_own_plan(agent_name):
    """``episode(state, key, k)`` is ``act(state, plan(state, k_plan), k_env, k)`` bit for bit,
    and ``act`` commits to the plan it is given: another plan (another plan key) acts
    differently (the negative control: an ``act`` that re-planned would ignore it)."""
    mdp = tiny_mdp()
    agent = _agent(mdp, quick(agent_name, epsilon=0.3))
    plan, act, episode = jax.jit(agent.plan), jax.jit(agent.act), jax.jit(agent.episode)
    state = agent.init(jax.random.key(0))
    for k in range(3):
        key = jax.random.fold_in(jax.random.key(0), k)
        k_plan, k_env = jax.random.split(key)
        new, out = episode(state, key, k)
        new_act, out_act = act(state, plan(state, k_plan), k_env, k)
        for a, b in zip(jax.tree_util.tree_leaves((new, out)),
                        jax.tree_util.tree_leaves((new_act, out_act))):
            np.testing.assert_array_equal(a, b)
        state = new
    other = plan(state, jax.random.key(123))
    if agent_name != "lsvi-ucb":                                 # its plan is deterministic
        mine = plan(state, jax.random.key(5))
        assert not all(np.array_equal(a, b) for a, b in
                       zip(jax.tree_util.tree_leaves(other), jax.tree_util.tree_leaves(mine)))
    moved, _ = act(state, other, jax.random.key(7), 3)
    np.testing.assert_array_equal(moved.previous_actions, other[0])
    np.testing.assert_array_equal(moved.chains, jnp.swapaxes(other[2].chains, 0, 1))


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_recorded_eta_and_J_follow_the_theory_rules_of_the_recorded_gram_matrices(sampler):
    """Episode by episode, eta_k and J_k recomputed in numpy from the Gram matrices the agent
    held (Theorem C.10: eta = 1/(4 lambda_max), J = ceil(2 kappa log(4HKd))) equal the ones it
    used and recorded."""
    mdp = tiny_mdp()
    K = 8
    cfg = lmclsvi.AgentConfig(mode="theory", lmc_sampler=sampler)
    agent = _agent(mdp, cfg, K)
    H, d = mdp.horizon, mdp.feature_dim
    episode = jax.jit(agent.episode)
    state = agent.init(jax.random.key(0))
    for k in range(K):
        lam = np.linalg.eigvalsh(np.asarray(state.data.gram))            # (H, d)
        state, out = episode(state, jax.random.fold_in(jax.random.key(0), k), k)
        np.testing.assert_allclose(out.lmc_step_size, 1.0 / (4.0 * lam[:, -1]), rtol=1e-12)
        np.testing.assert_array_equal(
            out.lmc_steps, np.ceil(2 * lam[:, -1] / lam[:, 0] * np.log(4 * H * K * d)))


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_values_are_clipped_at_exactly_H_minus_h_plus_1(sampler):
    """Data that make Q_h^k = phi^T w = c whatever (x, a) (w = c 1, phi on the simplex):
    V_h^k = min{c, H - h + 1}^+ exactly (paper's 1-based h; H - h here), at both ends and
    unclipped in between."""
    mdp = tiny_mdp(n_states=4, horizon=4)
    H, d, S = mdp.horizon, mdp.feature_dim, mdp.n_states
    cfg = lmclsvi.AgentConfig(inverse_temperature=1e16, lmc_steps=200, lmc_step_size=0.25,
                              ascent_steps=2, ascent_init="centre", lmc_sampler=sampler)
    agent = _agent(mdp, cfg)
    cap = H - np.arange(H)                                               # (H,)

    def values(c):                       # Lambda = lambda I = I, b_h = c_h 1, N_h = 0
        data = stats.SufficientStats(jnp.broadcast_to(jnp.eye(d), (H, d, d)),
                                     jnp.asarray(c)[:, None] * jnp.ones((H, d)),
                                     jnp.zeros((H, d, S)))
        state = agent.init(jax.random.key(0))._replace(data=data)
        return np.asarray(jax.jit(agent.plan)(state, jax.random.key(1))[1])   # (H, S)

    np.testing.assert_array_equal(values(np.full(H, 100.0)), np.repeat(cap[:, None], S, 1))
    np.testing.assert_array_equal(values(np.full(H, -100.0)), np.zeros((H, S)))
    inside = cap - 0.5
    np.testing.assert_allclose(values(inside), np.repeat(inside[:, None], S, 1), atol=1e-6)


def test_theory_mode_records_paper_constants():
    mdp = sm.make("pl-bump", seed=0, n_states=6, horizon=3)
    res = lmclsvi.run(mdp, lmclsvi.AgentConfig(mode="theory"), 12, seeds=[0], progress=False)
    d, H, K = mdp.feature_dim, mdp.horizon, 12
    kappa = res.diagnostics["condition_number"]
    J = res.diagnostics["lmc_steps"]
    np.testing.assert_array_equal(J, np.ceil(2 * kappa * np.log(4 * H * K * d)))
    assert np.all(J[:, 0] == np.ceil(2 * np.log(4 * H * K * d)))           # kappa_1 = 1
    assert res.diagnostics["regularization"] == 1.0
    assert np.all(np.diff(kappa[0, :, 0]) >= -1e-9)                        # data only grows
    beta = lmclsvi.theory.inverse_temperature(0.5, H, K, d)
    assert res.diagnostics["inverse_temperature"] == beta


@pytest.mark.parametrize("kwargs,match", [
    (dict(agent="nope"), r"agent must be one of"),
    (dict(lmc_steps=0), r"lmc_steps must be an integer >= 1"),
    (dict(epsilon=1.5), r"epsilon must be in \[0, 1\]"),
    (dict(delta=0.05), r"delta must be in \(0.1210, 1\)"),
    (dict(mode="theory", lmc_steps=5), r"lmc_steps is fixed by mode='theory'"),
    (dict(ascent_starts=3), r"ascent_starts must be 1 unless ascent_init is 'best-of-n'"),
    (dict(inverse_temperature=-1.0), r"inverse_temperature must be a finite number > 0"),
])
def test_bad_config_values_name_the_field(kwargs, match):
    with pytest.raises(lmclsvi.ConfigError, match=match):
        lmclsvi.AgentConfig(**kwargs)


def test_theory_mode_needs_a_pl_family():
    with pytest.raises(lmclsvi.ConfigError, match="mode='theory' needs Prop. C.3's t\\*"):
        lmclsvi.run(sm.make("chain"), lmclsvi.AgentConfig(mode="theory"), 5, progress=False)


def test_run_rejects_bad_episode_counts_and_seeds():
    with pytest.raises(lmclsvi.ConfigError, match="n_episodes must be an integer >= 1"):
        lmclsvi.run(tiny_mdp(), quick(), 0)
    with pytest.raises(lmclsvi.ConfigError, match="seeds must be distinct"):
        lmclsvi.run(tiny_mdp(), quick(), 3, seeds=[1, 1])


@pytest.mark.parametrize("agent", lmclsvi.AGENTS)
def test_every_agent_runs_and_regret_is_nonnegative_up_to_certification(agent):
    mdp = tiny_mdp()
    res = lmclsvi.run(mdp, quick(agent), 15, seeds=[0], progress=False)
    assert res.regret.shape == (1, 15)
    assert np.all(res.regret >= -res.gap_bound - 1e-9)


def slope_of_log_cumulative_regret(cum, K):
    k = np.arange(1, K + 1)
    tail = k >= K // 4
    return np.polyfit(np.log(k[tail]), np.log(cum[tail]), 1)[0]


@pytest.mark.slow
def test_algorithm3_regret_is_sublinear_on_the_pl_family_and_random_is_linear():
    mdp = sm.make("pl-bump", seed=0)
    K = 1000
    alg3 = lmclsvi.run(mdp, lmclsvi.AgentConfig(agent="lmc-lsvi"), K, seeds=[0, 1, 2],
                       progress=False)
    rand = lmclsvi.run(mdp, lmclsvi.AgentConfig(agent="random"), K, seeds=[0, 1, 2],
                       progress=False)
    slopes = [slope_of_log_cumulative_regret(c, K) for c in alg3.cumulative_regret.mean(0)[None]]
    assert max(slopes) < 0.6, slopes
    assert slope_of_log_cumulative_regret(rand.cumulative_regret.mean(0), K) > 0.95


@pytest.mark.parametrize("m", [1, 2])
def test_pl_bump_products_are_the_einsum_bit_for_bit(m):
    """pl-bump's JAX bump (products and sums, so it fuses under vmap) gives the einsum's bits
    for m <= 2, values and the ascent's gradients, vmapped over 16 seeds' weights and every
    state as in a run; the other contraction order (the negative control) does not."""
    from synthetic_mdps.families.pl_bump import PLBumpFeatures

    mdp = sm.make("pl-bump", seed=3, n_states=20, feature_dim=8, action_dim=m, horizon=4)
    fm, env = mdp.feature_map, LinearEnv(mdp)

    def by_einsum(x, a, order):
        delta = a - jnp.asarray(fm.centre)[x]
        M = jnp.asarray(fm.M)[x]
        if order == "outer":                                   # delta delta^T first
            return jnp.exp(-0.5 * (M * (delta[..., :, None] * delta[..., None, :])).sum((-2, -1)))
        if order == "rows":                                    # delta^T M first
            return jnp.exp(-0.5 * ((delta[..., :, None] * M).sum(-2) * delta).sum(-1))
        return jnp.exp(-0.5 * jnp.einsum(order, delta, M, delta))

    def q_and_grad(bump):
        def per_seed(w, a):
            def q(x, ax):
                s = bump(x, ax)
                p, qq = jnp.asarray(fm.p)[x], jnp.asarray(fm.q)[x]
                return (p + s[..., None] * (qq - p)) @ w
            return jax.vmap(jax.value_and_grad(q, argnums=1))(env.states, a)
        return jax.jit(jax.vmap(per_seed))

    rng = np.random.default_rng(0)
    w = jnp.asarray(rng.standard_normal((16, 8)))
    a = jnp.asarray(rng.uniform(-1, 1, (16, 20, m)))
    ours = q_and_grad(lambda x, ax: PLBumpFeatures.bump(fm, x, ax, xp=jnp))(w, a)
    reference = q_and_grad(lambda x, ax: by_einsum(x, ax, "...i,...ij,...j->..."))(w, a)
    for got, want in zip(ours, reference):
        np.testing.assert_array_equal(got, want)
    # The other contraction order rounds differently somewhere among the 320 (seed, state)s.
    other = q_and_grad(lambda x, ax: by_einsum(x, ax, "rows" if m == 1 else "outer"))(w, a)
    assert not all(np.array_equal(g, o) for g, o in zip(ours, other))


@pytest.mark.parametrize("agent", ["lmc-lsvi", "eps-greedy", "lsvi-ucb"])
def test_each_episodes_regret_is_the_exact_regret_of_that_episodes_own_policy(agent):
    """regret_k = V*_1(x_1) - V^{pi_k}_1(x_1) with pi_k the policy committed to in episode k
    (the recorded one), evaluated here by ``synthetic_mdps.policy_values`` (numpy, not the JAX
    twin the agent uses). The policies change from episode to episode, so the regret of the
    previous episode's policy, or of the next one's, is not it (the negative controls)."""
    mdp = tiny_mdp(seed=1)
    res = lmclsvi.run(mdp, quick(agent, epsilon=0.3), 12, seeds=[0, 2], record_policies=True,
                      progress=False)
    v_star = sm.optimal_values(mdp).V[0, mdp.initial_state]
    exact = np.array([[v_star - sm.policy_values(mdp, p)[0, mdp.initial_state] for p in seed]
                      for seed in res.policies])                            # (seeds, K)
    np.testing.assert_allclose(res.regret, exact, rtol=0, atol=1e-10)
    assert np.min(np.abs(np.diff(exact, axis=1)).max(axis=1)) > 1e-4       # the controls bite
    assert not np.allclose(res.regret[:, 1:], exact[:, :-1], rtol=0, atol=1e-6)
    assert not np.allclose(res.regret[:, :-1], exact[:, 1:], rtol=0, atol=1e-6)

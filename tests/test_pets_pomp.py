"""POMP's D3P planner (pets.d3p), POMP and PETS-POMP (pets.pomp, the pomp branch of
pets.train), at tiny sizes."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

jax = pytest.importorskip("jax")
pytest.importorskip("flax")
pytest.importorskip("gymnasium")
sl = pytest.importorskip("scipy.linalg")

import jax.numpy as jnp  # noqa: E402
from hypothesis import given, strategies as st  # noqa: E402

from lab import validation as v  # noqa: E402
from pets.config import make_config, run_id_of  # noqa: E402
from pets.d3p import (D3PSettings, Gains, backward_pass, d3p, derivatives,  # noqa: E402
                      line_search, rollout, step_sizes)
from pets.dynamics import Dynamics, DynamicsConfig  # noqa: E402
from pets.pomp import POMPAgent, POMPConfig  # noqa: E402
from pets.replay import Batch  # noqa: E402
from pets.sac import SAC, SACConfig  # noqa: E402
from pets.train import train  # noqa: E402

F32 = jnp.float32


# -- D3P on a linear-quadratic problem: the LQR closed form ----------------------------------

def _lq(gamma=0.99, seed=0):
    """s' = A s + B a, r = -(sᵀQs + aᵀRa), terminal V = -sᵀPs with P the discounted DARE
    solution (scipy), so the H-step problem's optimum is the stationary LQR law a = -K s."""
    rng = np.random.default_rng(seed)
    d, m = 3, 2
    A = np.eye(d) + 0.1 * rng.normal(size=(d, d))
    B = 0.5 * rng.normal(size=(d, m))
    Q, R = np.diag([1.0, 2.0, 0.5]), np.diag([0.3, 1.0])
    P = sl.solve_discrete_are(np.sqrt(gamma) * A, np.sqrt(gamma) * B, Q, R)
    K = gamma * np.linalg.solve(R + gamma * B.T @ P @ B, B.T @ P @ A)
    Aj, Bj, Qj, Rj, Pj = (jnp.asarray(x, F32) for x in (A, B, Q, R, P))

    def step(s, a):
        return Aj @ s + Bj @ a, -(s @ Qj @ s + a @ Rj @ a)

    def value(s):
        return -(s @ Pj @ s)

    return step, value, A, B, K


# The box and the change clip would bind the exact Newton step: off for the closed form.
_EXACT = D3PSettings(gamma=0.99, action_clip=float("inf"), ridge=0.0, low=-10.0, high=10.0)
S0 = jnp.asarray([0.3, -0.2, 0.1], F32)


def _lqr_plan(A, B, K, s0, H):
    s, plan = np.asarray(s0, float), []
    for _ in range(H):
        a = -K @ s
        plan.append(a)
        s = A @ s + B @ a
    return np.array(plan)


def test_d3p_gains_are_the_riccati_gains_and_the_plan_is_the_lqr_optimum():
    step, value, A, B, K = _lq()
    H = 4
    a0 = jnp.zeros((H, 2), F32)
    states, masks, _, _ = rollout(step, value, None, 0.99, S0, a0)
    gains = backward_pass(step, value, _EXACT, states, masks, a0)
    # Feedback δa = K_d3p δs is the LQR law a = -K s at every step of the horizon.
    for t in range(H):
        np.testing.assert_allclose(gains.K[t], -K, rtol=2e-5, atol=2e-6)
    assert 1.0 in np.asarray(step_sizes(_EXACT)).round(6)  # the full Newton step is a size
    plan, info = jax.jit(lambda s, a: d3p(step, value, s, a, 1, _EXACT))(S0, a0)
    np.testing.assert_allclose(plan, _lqr_plan(A, B, K, S0, H), atol=2e-6)
    assert int(info.accepted) == 1 and float(info.value_final) > float(info.value_start)
    # POMP's defaults (clip 0.025, ridge 1e-3) move at most 0.025 per entry per iteration;
    # 25 iterations reach the optimum here (its largest entry is 0.41 = 16.2 x 0.025).
    plan, _ = d3p(step, value, S0, a0, 25, _EXACT._replace(action_clip=0.025, ridge=1e-3))
    np.testing.assert_allclose(plan, _lqr_plan(A, B, K, S0, H), atol=2e-4)


def test_d3p_wrong_sign_gain_misses_the_optimum():
    """Negative control: the same forward pass with the feedback's sign flipped."""
    step, value, A, B, K = _lq()
    a0 = jnp.zeros((4, 2), F32)
    states, masks, _, J0 = rollout(step, value, None, 0.99, S0, a0)
    gains = backward_pass(step, value, _EXACT, states, masks, a0)
    plans, values = line_search(step, value, None, _EXACT, S0, states, a0, gains)
    wrong = Gains(gains.k, -gains.K, gains.expected)
    w_plans, w_values = line_search(step, value, None, _EXACT, S0, states, a0, wrong)
    best, w_best = int(jnp.argmax(values)), int(jnp.argmax(w_values))
    assert float(values[best]) > float(w_values[w_best]) + 1e-3
    assert np.abs(np.asarray(w_plans[w_best]) - _lqr_plan(A, B, K, S0, 4)).max() > 1e-2


def test_fall_back_when_no_step_improves_the_plan():
    d3p_cfg = D3PSettings(gamma=0.9)  # POMP's clip 0.025, ridge 1e-3, box [-1, 1]
    value = lambda s: 0.0 * s[0]  # noqa: E731
    s0 = jnp.zeros(1, F32)
    # 1. the local model promises a gain the true function does not give: r = sin(1000 a)
    #    has slope 1000 and no curvature at 0, but every step (clipped to 0.025) lands on
    #    sin(25) < 0.
    step = lambda s, a: (s, jnp.sin(1000.0 * a[0]))  # noqa: E731
    a0 = jnp.zeros((2, 1), F32)
    plan, info = d3p(step, value, s0, a0, 5, d3p_cfg)
    assert int(info.accepted) == 0 and float(info.value_final) == float(info.value_start)
    np.testing.assert_array_equal(np.asarray(plan), np.asarray(a0))  # bit for bit
    # 2. the ascent direction leaves the box: the clipped plan is the plan itself, no gain
    step = lambda s, a: (s, 3.0 * a[0])  # noqa: E731
    a0 = jnp.ones((2, 1), F32)
    plan, info = d3p(step, value, s0, a0, 5, d3p_cfg)
    assert int(info.accepted) == 0
    np.testing.assert_array_equal(np.asarray(plan), np.asarray(a0))
    # control: from inside the box the same problem is improved (by the clip, 0.025)
    plan, info = d3p(step, value, s0, 0.5 * a0, 1, d3p_cfg)
    assert int(info.accepted) == 1
    np.testing.assert_allclose(np.asarray(plan), 0.525, rtol=1e-6)


# -- Jacobians against finite differences -----------------------------------------------------

def test_model_and_reward_jacobians_agree_with_finite_differences():
    W1 = jnp.asarray(np.random.default_rng(1).normal(size=(4, 5)), F32)

    def step(s, a):  # a smooth nonlinear model and reward (d = 3, m = 2)
        h = jnp.tanh(W1 @ jnp.concatenate([s, a]) + 0.1)
        return s + 0.1 * h[:3], jnp.sum(jnp.sin(h)) - 0.5 * a @ a + s[0] * a[1]

    s = jnp.asarray([0.2, -0.4, 0.7], F32)
    a = jnp.asarray([0.1, -0.3], F32)
    f_s, f_a, r_s, r_a, r_ss, r_aa, r_as = derivatives(step, s, a)
    eps, tol = 1e-2, 2e-3  # float32 central differences: O(eps²) + O(1e-7 / eps)

    def fd(fn, x, i):
        e = jnp.zeros_like(x).at[i].set(eps)
        return (fn(x + e) - fn(x - e)) / (2 * eps)

    grad_s = lambda x: derivatives(step, x, a)[2]  # noqa: E731  r_s as a function of s
    grad_a_of_s = lambda x: derivatives(step, x, a)[3]  # noqa: E731
    grad_a = lambda x: derivatives(step, s, x)[3]  # noqa: E731
    for i in range(3):
        np.testing.assert_allclose(f_s[:, i], fd(lambda x: step(x, a)[0], s, i), atol=tol)
        np.testing.assert_allclose(r_s[i], fd(lambda x: step(x, a)[1], s, i), atol=tol)
        np.testing.assert_allclose(r_ss[:, i], fd(grad_s, s, i), atol=tol)
        np.testing.assert_allclose(r_as[:, i], fd(grad_a_of_s, s, i), atol=tol)
    for j in range(2):
        np.testing.assert_allclose(f_a[:, j], fd(lambda x: step(s, x)[0], a, j), atol=tol)
        np.testing.assert_allclose(r_a[j], fd(lambda x: step(s, x)[1], a, j), atol=tol)
        np.testing.assert_allclose(r_aa[:, j], fd(grad_a, a, j), atol=tol)


def test_ensemble_member_jacobians_agree_with_finite_differences():
    dyn = Dynamics(DynamicsConfig(ensemble_size=2, elites=1, model_hidden=(16,),
                                  weight_decays=(0.0, 0.0)), 3, 2, 10)
    state = dyn.init(jax.random.PRNGKey(0))
    step = lambda s, a: dyn.mean_step(state, 1, s, a)  # noqa: E731
    s, a = jnp.asarray([0.2, -0.4, 0.7], F32), jnp.asarray([0.1, -0.3], F32)
    f_s, f_a, r_s, r_a = derivatives(step, s, a)[:4]
    eps = 1e-2
    for i in range(3):
        e = jnp.zeros(3, F32).at[i].set(eps)
        np.testing.assert_allclose(f_s[:, i], (step(s + e, a)[0] - step(s - e, a)[0]) / (2 * eps),
                                   atol=2e-3)
        np.testing.assert_allclose(r_s[i], (step(s + e, a)[1] - step(s - e, a)[1]) / (2 * eps),
                                   atol=2e-3)
    for j in range(2):
        e = jnp.zeros(2, F32).at[j].set(eps)
        np.testing.assert_allclose(f_a[:, j], (step(s, a + e)[0] - step(s, a - e)[0]) / (2 * eps),
                                   atol=2e-3)


# -- the line search on random nonlinear problems (Hypothesis) --------------------------------

_NL = D3PSettings(gamma=0.95, n_steps=16)


@jax.jit
def _nonlinear(W, c, s0, a0):
    def step(s, a):
        h = jnp.tanh(W @ jnp.concatenate([s, a]))
        return s + 0.3 * h[:3], c @ h - 0.1 * a @ a

    def value(s):
        return -jnp.sum(s ** 2) + jnp.sin(s[0])

    done = lambda s: s[1] > 1.5  # noqa: E731  a termination rule that can bind
    one, _ = d3p(step, value, s0, a0, 1, _NL, done)
    many, info = d3p(step, value, s0, a0, 4, _NL, done)
    J = lambda p: rollout(step, value, done, 0.95, s0, p)[3]  # noqa: E731
    return one, many, info, J(a0), J(one), J(many)


@given(st.integers(0, 2 ** 31 - 1))
def test_line_search_never_returns_a_worse_plan(seed):
    rng = np.random.default_rng(seed)
    W = jnp.asarray(rng.normal(size=(5, 5)), F32)
    c = jnp.asarray(rng.normal(size=5), F32)
    s0 = jnp.asarray(rng.normal(size=3), F32)
    a0 = jnp.asarray(rng.uniform(-1, 1, size=(3, 2)), F32)
    one, many, info, J0, J1, Jn = _nonlinear(W, c, s0, a0)
    assert float(info.value_start) == pytest.approx(float(J0), rel=1e-6, abs=1e-6)
    assert float(J1) >= float(J0) - 1e-5 and float(Jn) >= float(J1) - 1e-5
    assert float(info.value_final) >= float(info.value_start)
    assert np.all(np.abs(np.asarray(one) - np.asarray(a0)) <= 0.025 + 1e-6)  # the change clip
    assert np.all(np.abs(np.asarray(many)) <= 1.0)  # the box
    if int(info.accepted) == 0:
        np.testing.assert_array_equal(np.asarray(many), np.asarray(a0))


# -- POMP's policy loss ------------------------------------------------------------------------

def _agents(actor_horizon):
    sac_cfg = SACConfig(hidden=(16,), batch_size=8)
    dyn_cfg = DynamicsConfig(ensemble_size=2, elites=1, model_hidden=(8,),
                             weight_decays=(0.0, 0.0))
    pomp = POMPAgent(sac_cfg, 4, 1, POMPConfig(actor_horizon=actor_horizon, plan_horizon=2,
                                                 plan_step_sizes=8), dyn_cfg,
                     "InvertedPendulum-v5")
    return SAC(sac_cfg, 4, 1), pomp, pomp.model.init(jax.random.PRNGKey(5))


def _batches(G=3, B=8):
    rng = np.random.default_rng(0)
    return Batch(rng.uniform(-0.1, 0.1, (G, B, 4)).astype(np.float32),
                 rng.uniform(-1, 1, (G, B, 1)).astype(np.float32), np.ones((G, B), np.float32),
                 rng.uniform(-0.1, 0.1, (G, B, 4)).astype(np.float32),
                 np.zeros((G, B), np.float32))


def test_pomp_policy_loss_with_zero_horizon_is_sacs_bit_for_bit():
    sac, pomp, dyn = _agents(0)
    state = sac.init(jax.random.PRNGKey(3))
    a, _ = sac.update(state, _batches())
    b, _ = pomp.update(state, _batches(), dyn)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    # negative control: H = 2 model steps change the policy (not the critic's first step)
    _, pomp2, _ = _agents(2)
    c, m = pomp2.update(state, _batches(), dyn)
    assert np.isfinite(float(m["actor_loss"]))
    diff = [np.abs(np.asarray(x) - np.asarray(y)).max()
            for x, y in zip(jax.tree.leaves(a.actor_params), jax.tree.leaves(c.actor_params))]
    assert max(diff) > 0


def test_pomp_plan_falls_back_to_the_sac_action_with_zero_iterations():
    _, pomp, dyn = _agents(2)
    pomp0 = POMPAgent(pomp.config, 4, 1, dataclasses.replace(pomp.pomp, plan_iters_max=0),
                      pomp.model.config, "InvertedPendulum-v5")
    state = pomp.init(jax.random.PRNGKey(3))
    obs = np.array([0.01, -0.02, 0.0, 0.03], np.float32)
    key = jax.random.PRNGKey(9)
    a, info = pomp0.plan(key, state, dyn, obs, False)
    assert int(info.iterations) == 0
    # the first planned action is the policy sample drawn with the plan's own key
    _, _, k_act = jax.random.split(key, 3)
    k0 = jax.random.split(k_act, 2)[0]
    np.testing.assert_allclose(np.asarray(a), np.asarray(pomp0.sample_action(
        state.actor_params, obs, k0)), atol=1e-6)
    e, einfo = pomp.plan(key, state, dyn, obs, True)  # evaluation: 5 iterations, mean start
    assert int(einfo.iterations) == 5 and float(einfo.value_final) >= float(einfo.value_start)


# -- the training loop: POMP, PETS-POMP -------------------------------------------------------

from model_based_configs import tiny_config as _tiny  # noqa: E402  (shared with test_pets_mbpo.py)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pomp")
    return {"pomp": train(_tiny(tmp / "a", "pomp", 120)),
            "eps0": train(_tiny(tmp / "b", "pets-pomp", 120, epsilon=0.0)),
            "eps1": train(_tiny(tmp / "c", "pets-pomp", 120, epsilon=1.0,
                                action_search="dbas")),
            "pets": train(_tiny(tmp / "d", "pets-pomp", 120))}


def _same(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    return len(la) == len(lb) and all(np.array_equal(np.asarray(x), np.asarray(y))
                                      for x, y in zip(la, lb))


def test_pets_pomp_with_epsilon_zero_is_pomp_bit_for_bit(runs):
    pomp, eps0, eps1 = runs["pomp"], runs["eps0"], runs["eps1"]
    assert eps0.thompson_actions == 0 and eps1.thompson_actions == 120 - 60
    assert _same((pomp.learner_state, pomp.model_state.dynamics),
                 (eps0.learner_state, eps0.model_state.dynamics))
    assert pomp.episode_returns == eps0.episode_returns and pomp.evals == eps0.evals
    # negative control: ε = 1 (every action a DBAS Thompson one) changes the run
    assert not _same(pomp.learner_state, eps1.learner_state)
    assert pomp.episode_returns != eps1.episode_returns or pomp.evals != eps1.evals \
        or not _same(pomp.model_state.buffer.obs, eps1.model_state.buffer.obs)


def test_pomp_same_seed_same_bits_and_checkpoint_resume(tmp_path, runs):
    full = runs["pets"]
    assert 0 < full.thompson_actions < 60
    # (same seed, same bits: the fixture's POMP and ε = 0 runs are two runs of one POMP)
    # killed at step 100 (between two model rounds, mid-episode or not), resumed to 120. The
    # kill is a 120-step run stopped at its step-100 checkpoint (what a killed run or a sweep
    # interval leaves), not a finished 100-step run: that one pads the model's data to a
    # capacity of 100 rows, not 120, and on some CPUs (AVX2) the masked holdout MSE over the
    # other padding differs in its last bit (docs/deep-rl.md, checkpoints).
    cfg = _tiny(tmp_path, "pets-pomp", 120, checkpoint_every=100)
    train(cfg, stop_at=100)
    resumed = train(cfg, resume=True)
    assert _same((full.learner_state, full.langevin_state, full.model_state.dynamics),
                 (resumed.learner_state, resumed.langevin_state, resumed.model_state.dynamics))
    np.testing.assert_array_equal(full.model_state.buffer.obs, resumed.model_state.buffer.obs)
    assert full.evals == resumed.evals and full.thompson_actions == resumed.thompson_actions


# -- configuration, presets, command line -------------------------------------------------------

def test_pomp_paper_presets():
    p = make_config(agent="pomp", env="Hopper-v5", preset="paper")
    assert (p.sac.gradient_steps, p.learning_starts, p.mbpo.real_ratio, p.mbpo.model_train_freq,
            p.mbpo.rollout_batch_size, p.mbpo.rollout_schedule, p.pomp.plan_horizon) == \
        (10, 5000, 0.05, 250, 100_000, (0, 1, 1, 1), 4)
    h = make_config(agent="pets-pomp", env="HumanoidTruncated-v5", preset="paper")
    assert (h.pomp.plan_horizon, h.mbpo.rollout_schedule[2], h.thompson.epsilon,
            h.thompson.n_grad_steps, h.thompson.grad_lr, h.langevin.n_chains) == \
        (3, 25, 0.8, 100, 0.05, 10)
    w = make_config(agent="pets-pomp", env="Hopper-v5", preset="paper", action_search="dbas")
    assert (w.thompson.epsilon, w.thompson.n_grad_steps, w.thompson.dbas_samples) == \
        (0.8, 50, 1000)  # Table 1 (not the PETS-SAC table's 0.4 / 40)
    # the planner's settings are in a POMP run's identity only, and SAC refuses them
    with pytest.raises(v.ConfigError, match="agent sac does not read plan_horizon"):
        make_config(agent="sac", steps=10_000, plan_horizon=2)
    assert run_id_of(make_config(agent="pomp", steps=10_000)) != \
        run_id_of(make_config(agent="pomp", steps=10_000, plan_horizon=2))


def test_pomp_bad_input_is_one_line_naming_the_field(capsys):
    for bad, field in [(dict(plan_horizon=0), "plan_horizon"),
                       (dict(plan_step_max=0.001), "plan_step_max"),
                       (dict(plan_action_clip=-1.0), "plan_action_clip"),
                       (dict(plan_ridge=-1e-3), "plan_ridge"),
                       (dict(plan_iters_max=1.5), "plan_iters_max")]:
        with pytest.raises(v.ConfigError, match=field) as e:
            make_config(agent="pomp", steps=10_000, **bad)
        assert "\n" not in str(e.value)
    from pets.cli import build_parser, main

    help_text = build_parser()._subparsers._group_actions[0].choices["train"].format_help()
    for f in dataclasses.fields(POMPConfig):
        assert "--" + f.name.replace("_", "-") in help_text, f.name
    for argv, field in [(["--plan-step-sizes", "0"], "plan_step_sizes"),
                        (["--plan-iters-eval", "x"], "plan_iters_eval"),
                        (["--agent", "pompp"], "agent")]:
        assert main(["train", "--no-progress", "--agent", "pomp", *argv]) == 2
        err = capsys.readouterr().err
        assert field in err and err.count("\n") == 1, err

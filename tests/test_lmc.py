"""Tests of lmclsvi.lmc: Eq. 11 dynamics against the closed-form law of Prop. C.1.

The Monte Carlo tests use one statistic, ``_max_z``: the largest standardised error of the
sample mean and sample covariance entries against a claimed Gaussian law. Under the true law
each z is ~N(0, 1), so ``max |z| < 5`` over 9 statistics fails with probability ~5e-6; the
negative controls show the same statistic rejects plausible wrong laws.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lmclsvi import lmc

N_CHAINS = 20_000
Z_MAX = 5.0


def _problem():
    """A fixed 3-d quadratic with eigenvalues (1, 2.5, 4) in a random orthonormal basis."""
    rng = np.random.default_rng(np.random.SeedSequence(20240601))
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Lambda = Q @ np.diag([1.0, 2.5, 4.0]) @ Q.T
    Lambda = 0.5 * (Lambda + Lambda.T)
    b = np.array([1.0, -0.5, 2.0])
    return Lambda, b


# η = 0.1 gives A's eigenvalues (0.8, 0.5, 0.2): far from the η → 0 limit, so the
# discretisation factor (I + A)⁻¹ differs clearly from 1/2.
ETA = 0.1
BETA = 2.0


def _max_z(samples, mean, cov):
    """Largest |standardised error| of sample mean and covariance entries vs N(mean, cov).

    Var(x̄_i) = Σ_ii / n and, for Gaussian data, Var(S_ij) ≈ (Σ_ii Σ_jj + Σ_ij²) / n.
    """
    samples = np.asarray(samples)
    n = samples.shape[0]
    mean = np.asarray(mean)
    cov = np.asarray(cov)
    diag = np.diag(cov)
    z_mean = (samples.mean(0) - mean) / np.sqrt(diag / n)
    S = np.cov(samples, rowvar=False)
    se_cov = np.sqrt((np.outer(diag, diag) + cov**2) / n)
    iu = np.triu_indices(len(mean))
    z_cov = ((S - cov) / se_cov)[iu]
    return float(np.max(np.abs(np.concatenate([z_mean, z_cov]))))


def _run_chains(key, starts, Lambda, b, eta, beta, num_steps):
    grad = lmc.quadratic_loss_grad(Lambda, b)

    def one(k, w0):
        state, _ = lmc.run(k, lmc.init(w0), grad, eta, beta, num_steps)
        return state.position

    keys = jax.random.split(key, starts.shape[0])
    return jax.jit(jax.vmap(one))(keys, starts)


def _gaussian_starts(key, mean0, cov0, n):
    chol = np.linalg.cholesky(cov0)
    eps = jax.random.normal(key, (n, len(mean0)), dtype=jnp.float64)
    return jnp.asarray(mean0) + eps @ jnp.asarray(chol).T


def _stationary(Lambda, b, eta, beta):
    """N(ŵ, (1/β) Λ⁻¹ (I + A)⁻¹), written directly from the formula."""
    d = len(b)
    A = np.eye(d) - 2.0 * eta * Lambda
    cov = np.linalg.inv(Lambda) @ np.linalg.inv(np.eye(d) + A) / beta
    return np.linalg.solve(Lambda, b), 0.5 * (cov + cov.T)


# --------------------------------------------------------------------------------------
# Closed forms, exact (no sampling)
# --------------------------------------------------------------------------------------


def _moment_recursion(mean, cov, Lambda, b, eta, beta, J):
    """Moments of w' = A w + 2ηb + sqrt(2η/β) ε, iterated J times in numpy."""
    d = len(b)
    A = np.eye(d) - 2.0 * eta * Lambda
    for _ in range(J):
        mean = A @ mean + 2.0 * eta * b
        cov = A @ cov @ A.T + (2.0 * eta / beta) * np.eye(d)
    return mean, cov


@pytest.mark.parametrize("eta_times_lmax", [1e-9, 0.25, 0.45, 0.8])
@pytest.mark.parametrize("J", [0, 1, 7, 60])
def test_gaussian_after_steps_matches_moment_recursion(eta_times_lmax, J):
    # 0.8 makes two eigenvalues of A negative (integer powers must keep their sign);
    # 1e-9 is the ill-conditioned regime where I - A^J by subtraction loses digits.
    Lambda, b = _problem()
    eta = eta_times_lmax / 4.0
    mean0 = np.array([3.0, -2.0, 1.0])
    cov0 = np.array([[0.5, 0.1, 0.0], [0.1, 0.2, 0.05], [0.0, 0.05, 0.1]])
    want_m, want_c = _moment_recursion(mean0, cov0, Lambda, b, eta, BETA, J)
    got_m, got_c = lmc.gaussian_after_steps(mean0, cov0, Lambda, b, eta, BETA, J)
    np.testing.assert_allclose(got_m, want_m, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got_c, want_c, rtol=1e-11, atol=1e-13)


def test_two_stages_chain_to_prop_c1_eq_18_19():
    # Prop. C.1 for k = 2 stages, written in the paper's product form from w^{1,0}.
    Lambda1, b1 = _problem()
    Lambda2 = Lambda1 + np.outer([0.3, 0.2, 0.1], [0.3, 0.2, 0.1])
    b2 = b1 + 0.4
    (eta1, beta1, J1), (eta2, beta2, J2) = (0.05, 2.0, 9), (0.08, 5.0, 4)
    w10 = np.array([0.5, 0.0, -1.0])
    d = 3
    inv = np.linalg.inv
    mp = np.linalg.matrix_power
    A1, A2 = np.eye(d) - 2 * eta1 * Lambda1, np.eye(d) - 2 * eta2 * Lambda2
    what1, what2 = inv(Lambda1) @ b1, inv(Lambda2) @ b2
    mean_eq18 = mp(A2, J2) @ mp(A1, J1) @ w10 + mp(A2, J2) @ (np.eye(d) - mp(A1, J1)) @ what1 \
        + (np.eye(d) - mp(A2, J2)) @ what2
    cov_eq19 = (1 / beta1) * mp(A2, J2) @ (np.eye(d) - mp(A1, 2 * J1)) @ inv(Lambda1) \
        @ inv(np.eye(d) + A1) @ mp(A2, J2) \
        + (1 / beta2) * (np.eye(d) - mp(A2, 2 * J2)) @ inv(Lambda2) @ inv(np.eye(d) + A2)

    m, c = lmc.gaussian_after_steps(w10, np.zeros((d, d)), Lambda1, b1, eta1, beta1, J1)
    m, c = lmc.gaussian_after_steps(m, c, Lambda2, b2, eta2, beta2, J2)
    np.testing.assert_allclose(m, mean_eq18, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c, cov_eq19, rtol=1e-10, atol=1e-13)


def test_gaussian_after_steps_converges_to_stationary_law():
    Lambda, b = _problem()
    want_m, want_c = _stationary(Lambda, b, ETA, BETA)
    m, c = lmc.gaussian_after_steps(np.full(3, 5.0), np.eye(3), Lambda, b, ETA, BETA, 400)
    np.testing.assert_allclose(m, want_m, rtol=1e-12)
    np.testing.assert_allclose(c, want_c, rtol=1e-12)


def test_quadratic_loss_grad_is_gradient_of_eq17_form():
    Lambda, b = _problem()
    loss = lambda w: w @ jnp.asarray(Lambda) @ w - 2.0 * jnp.asarray(b) @ w + 7.0  # noqa: E731
    w = jnp.array([0.3, -1.2, 2.0])
    np.testing.assert_allclose(lmc.quadratic_loss_grad(Lambda, b)(w), jax.grad(loss)(w),
                               rtol=1e-13)


# --------------------------------------------------------------------------------------
# Monte Carlo: the sampler follows the closed form
# --------------------------------------------------------------------------------------


def test_empirical_law_after_few_steps_matches_closed_form():
    Lambda, b = _problem()
    mean0 = np.array([3.0, -2.0, 1.0])
    cov0 = np.array([[0.5, 0.1, 0.0], [0.1, 0.2, 0.05], [0.0, 0.05, 0.1]])
    J = 4  # short: the transient A^J (mean0, cov0) terms still dominate
    k_start, k_run = jax.random.split(jax.random.key(0))
    starts = _gaussian_starts(k_start, mean0, cov0, N_CHAINS)
    samples = _run_chains(k_run, starts, Lambda, b, ETA, BETA, J)
    mean, cov = lmc.gaussian_after_steps(mean0, cov0, Lambda, b, ETA, BETA, J)
    assert _max_z(samples, mean, cov) < Z_MAX
    # Negative control: the law one step earlier is a nearby but wrong answer.
    mean_early, cov_early = lmc.gaussian_after_steps(mean0, cov0, Lambda, b, ETA, BETA, J - 1)
    assert _max_z(samples, mean_early, cov_early) > 3 * Z_MAX


def test_long_run_law_is_discretised_stationary_gaussian_not_target():
    Lambda, b = _problem()
    starts = jnp.zeros((N_CHAINS, 3))
    samples = _run_chains(jax.random.key(1), starts, Lambda, b, ETA, BETA, 150)
    mean, cov = _stationary(Lambda, b, ETA, BETA)
    assert _max_z(samples, mean, cov) < Z_MAX

    # Negative controls, same statistic, same samples:
    # (a) the covariance without the (I + A)⁻¹ factor;
    assert _max_z(samples, mean, np.linalg.inv(Lambda) / BETA) > 3 * Z_MAX
    # (b) the continuous-time target exp(-βL) = N(ŵ, (2βΛ)⁻¹), wrong at this large step.
    assert _max_z(samples, mean, np.linalg.inv(2.0 * BETA * Lambda)) > 3 * Z_MAX


def test_small_step_long_run_approaches_target_law():
    # As η → 0, (I + A)⁻¹ → I/2 and the chain's law approaches the target N(ŵ, (2βΛ)⁻¹).
    Lambda, b = _problem()
    eta = 1e-3
    want_m, want_c = np.linalg.solve(Lambda, b), np.linalg.inv(2.0 * BETA * Lambda)
    m, c = lmc.gaussian_after_steps(np.zeros(3), np.zeros((3, 3)), Lambda, b, eta, BETA, 20_000)
    np.testing.assert_allclose(m, want_m, rtol=1e-6)
    np.testing.assert_allclose(c, want_c, rtol=5e-3)
    _, c_big = lmc.gaussian_after_steps(np.zeros(3), np.zeros((3, 3)), Lambda, b, ETA, BETA, 400)
    assert np.max(np.abs(c_big - want_c) / np.abs(want_c).max()) > 0.1


# --------------------------------------------------------------------------------------
# Noise scale, diagnostics
# --------------------------------------------------------------------------------------


def _one_step_zero_grad(eta, beta, n, key):
    zero_grad = lambda w: jnp.zeros_like(w)  # noqa: E731
    keys = jax.random.split(key, n)
    f = jax.vmap(lambda k: lmc.step(k, lmc.init(jnp.zeros(3)), zero_grad, eta, beta)[0].position)
    return np.asarray(f(keys))


@pytest.mark.parametrize("eta,beta", [(0.01, 4.0), (0.3, 0.5)])
def test_noise_scale_is_sqrt_2eta_over_beta(eta, beta):
    n = N_CHAINS
    x = _one_step_zero_grad(eta, beta, n, jax.random.key(2)).ravel()
    std = np.sqrt(np.mean(x**2))  # the mean is known to be 0
    se_rel = 1.0 / np.sqrt(2 * x.size)  # relative s.e. of a Gaussian sample std
    assert abs(std / np.sqrt(2 * eta / beta) - 1) < Z_MAX * se_rel
    # Negative controls: the missing factor 2, and noisy-SGD scaling ∝ η.
    assert abs(std / np.sqrt(eta / beta) - 1) > 10 * Z_MAX * se_rel
    assert abs(std / eta - 1) > 10 * Z_MAX * se_rel


def test_noise_scales_exactly_with_same_key():
    key = jax.random.key(3)
    x1 = _one_step_zero_grad(0.01, 4.0, 4, key)
    x2 = _one_step_zero_grad(0.09, 0.25, 4, key)
    # sqrt(2·0.09/0.25) / sqrt(2·0.01/4) = sqrt(0.72 / 0.005) = 12.
    np.testing.assert_allclose(x2, 12.0 * x1, rtol=1e-14)


def test_info_reports_step_size_grad_and_noise_norms():
    Lambda, b = _problem()
    grad = lmc.quadratic_loss_grad(Lambda, b)
    w = jnp.array([0.3, -1.0, 2.0])
    new, info = lmc.step(jax.random.key(4), lmc.init(w), grad, ETA, BETA)
    g = 2.0 * (Lambda @ np.asarray(w) - b)
    assert float(info.step_size) == ETA
    np.testing.assert_allclose(info.grad_norm, np.linalg.norm(g), rtol=1e-13)
    noise = np.asarray(new.position) - (np.asarray(w) - ETA * g)
    np.testing.assert_allclose(info.noise_norm, np.linalg.norm(noise), rtol=1e-10)
    assert float(info.noise_norm) > 0.0


def test_run_zero_steps_is_identity():
    Lambda, b = _problem()
    w = jnp.array([0.3, -1.0, 2.0])
    state, info = lmc.run(jax.random.key(5), lmc.init(w), lmc.quadratic_loss_grad(Lambda, b),
                          ETA, BETA, 0)
    np.testing.assert_array_equal(state.position, w)
    assert float(info.grad_norm) == 0.0 and float(info.noise_norm) == 0.0


# --------------------------------------------------------------------------------------
# The exact-law sampler: the chain's law after J steps, in one draw
# --------------------------------------------------------------------------------------


def _exact_draws(key, starts, Lambda, b, eta, beta, num_steps):
    loss = lmc.quadratic_loss(Lambda, b)

    def one(k, w0):
        return lmc.exact_run(k, lmc.init(w0), loss, eta, beta, num_steps)[0].position

    keys = jax.random.split(key, starts.shape[0])
    return jax.jit(jax.vmap(one))(keys, starts)


@pytest.mark.parametrize("J", [1, 4, 60, 5000])
def test_exact_law_draws_match_chain_law_from_a_warm_start(J):
    """From Gaussian warm starts, exact-law draws follow the closed form the chain follows
    (Prop. C.1, one stage); the law one step earlier is rejected (J >= 60 is stationary, so
    there the wrong law is the zero-start one at J = 1)."""
    Lambda, b = _problem()
    mean0 = np.array([3.0, -2.0, 1.0])
    cov0 = np.array([[0.5, 0.1, 0.0], [0.1, 0.2, 0.05], [0.0, 0.05, 0.1]])
    k_start, k_run = jax.random.split(jax.random.key(11))
    starts = _gaussian_starts(k_start, mean0, cov0, N_CHAINS)
    samples = _exact_draws(k_run, starts, Lambda, b, ETA, BETA, J)
    mean, cov = lmc.gaussian_after_steps(mean0, cov0, Lambda, b, ETA, BETA, J)
    assert _max_z(samples, mean, cov) < Z_MAX
    wrong = (mean0, cov0, J - 1) if J < 50 else (np.zeros(3), np.zeros((3, 3)), 1)
    mean_w, cov_w = lmc.gaussian_after_steps(wrong[0], wrong[1], Lambda, b, ETA, BETA, wrong[2])
    assert _max_z(samples, mean_w, cov_w) > 3 * Z_MAX


@pytest.mark.parametrize("J", [1, 9])
def test_exact_law_and_chain_agree_in_law_two_sample(J):
    """Both samplers from the same point start: two-sample KS on every coordinate."""
    from scipy import stats as st
    Lambda, b = _problem()
    starts = jnp.tile(jnp.array([2.0, -1.0, 0.5]), (N_CHAINS, 1))
    chain = np.asarray(_run_chains(jax.random.key(12), starts, Lambda, b, ETA, BETA, J))
    exact = np.asarray(_exact_draws(jax.random.key(13), starts, Lambda, b, ETA, BETA, J))
    assert min(st.ks_2samp(chain[:, i], exact[:, i]).pvalue for i in range(3)) > 1e-4
    # Negative control: the same sampler without the warm start is told apart.
    cold = np.asarray(_exact_draws(jax.random.key(13), 0 * starts, Lambda, b, ETA, BETA, J))
    assert min(st.ks_2samp(chain[:, i], cold[:, i]).pvalue for i in range(3)) < 1e-6


def test_wrong_covariance_sampler_is_rejected_negative_control():
    """A sampler with the right mean but noise (2η/β) J I (drift ignored in the noise): the
    statistic that accepts the exact-law sampler rejects it."""
    Lambda, b = _problem()
    J = 7
    w0 = jnp.array([1.0, 1.0, 1.0])
    mean, cov = lmc.gaussian_after_steps(w0, np.zeros((3, 3)), Lambda, b, ETA, BETA, J)
    eps = jax.random.normal(jax.random.key(14), (N_CHAINS, 3))
    wrong = np.asarray(mean) + np.sqrt(2 * ETA / BETA * J) * np.asarray(eps)
    assert _max_z(wrong, mean, cov) > 3 * Z_MAX
    right = _exact_draws(jax.random.key(14), jnp.tile(w0, (N_CHAINS, 1)), Lambda, b, ETA, BETA, J)
    assert _max_z(right, mean, cov) < Z_MAX


def test_exact_run_does_not_depend_on_eigenvector_signs_or_degenerate_rotations():
    Lambda, b = _problem()
    loss = lmc.quadratic_loss(Lambda, b)
    flipped = loss._replace(eigenvectors=loss.eigenvectors * jnp.array([-1.0, 1.0, -1.0]))
    w0, key = lmc.init(jnp.array([0.3, -1.0, 2.0])), jax.random.key(15)
    a = lmc.exact_run(key, w0, loss, ETA, BETA, 6)[0].position
    np.testing.assert_allclose(lmc.exact_run(key, w0, flipped, ETA, BETA, 6)[0].position, a,
                               rtol=1e-12, atol=1e-12)
    # Lambda = 2 I: every orthonormal basis is an eigenbasis; the draw is the same in each.
    iso = lmc.quadratic_loss(2.0 * np.eye(3), b)
    Q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    rotated = iso._replace(eigenvectors=jnp.asarray(Q))
    np.testing.assert_allclose(lmc.exact_run(key, w0, rotated, ETA, BETA, 6)[0].position,
                               lmc.exact_run(key, w0, iso, ETA, BETA, 6)[0].position,
                               rtol=1e-12, atol=1e-12)


def test_exact_run_zero_steps_is_identity_and_info_is_reported():
    Lambda, b = _problem()
    loss = lmc.quadratic_loss(Lambda, b)
    w = jnp.array([0.3, -1.0, 2.0])
    state, info = lmc.exact_run(jax.random.key(16), lmc.init(w), loss, ETA, BETA, 0)
    np.testing.assert_array_equal(state.position, w)
    assert float(info.noise_norm) == 0.0
    state, info = lmc.exact_run(jax.random.key(16), lmc.init(w), loss, ETA, BETA, 3)
    mean, _ = lmc.gaussian_after_steps(w, np.zeros((3, 3)), Lambda, b, ETA, BETA, 3)
    assert float(info.step_size) == ETA
    np.testing.assert_allclose(info.grad_norm, np.linalg.norm(2 * (Lambda @ np.asarray(w) - b)),
                               rtol=1e-12)
    np.testing.assert_allclose(info.noise_norm, np.linalg.norm(state.position - mean), rtol=1e-10)


def test_exact_run_traced_num_steps_under_jit():
    Lambda, b = _problem()
    loss = lmc.quadratic_loss(Lambda, b)
    f = jax.jit(lambda key, n: lmc.exact_run(key, lmc.init(jnp.ones(3)), loss, ETA, BETA, n)[0]
                .position)
    key = jax.random.key(17)
    for n in (0, 1, 10**6):
        want = lmc.exact_run(key, lmc.init(jnp.ones(3)), loss, ETA, BETA, n)[0].position
        np.testing.assert_allclose(f(key, n), want, rtol=1e-13, atol=1e-13)


# --------------------------------------------------------------------------------------
# Invariances: keys, jit, traced num_steps
# --------------------------------------------------------------------------------------


def _run_position(key, num_steps=25, eta=ETA, beta=BETA):
    Lambda, b = _problem()
    state, _ = lmc.run(key, lmc.init(jnp.ones(3)), lmc.quadratic_loss_grad(Lambda, b),
                       eta, beta, num_steps)
    return state.position


def test_same_key_same_chain_different_key_different_chain():
    a = _run_position(jax.random.key(6))
    np.testing.assert_array_equal(a, _run_position(jax.random.key(6)))
    assert not np.allclose(a, _run_position(jax.random.key(7)))


def test_run_follows_documented_key_schedule():
    # run's docstring promises step j uses fold_in(key, j).
    Lambda, b = _problem()
    grad = lmc.quadratic_loss_grad(Lambda, b)
    key = jax.random.key(8)
    state = lmc.init(jnp.ones(3))
    for j in range(5):
        state, _ = lmc.step(jax.random.fold_in(key, j), state, grad, ETA, BETA)
    np.testing.assert_allclose(_run_position(key, 5), state.position, rtol=1e-14)


def test_jit_and_no_jit_agree():
    key = jax.random.key(9)
    np.testing.assert_allclose(jax.jit(_run_position)(key), _run_position(key),
                               rtol=1e-13, atol=1e-13)


def test_traced_num_steps_and_step_size_under_jit():
    f = jax.jit(lambda key, n, eta: _run_position(key, n, eta))
    key = jax.random.key(10)
    for n in (0, 3, 11):
        np.testing.assert_allclose(f(key, n, ETA), _run_position(key, n), rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(f(key, 0, ETA), jnp.ones(3))
    Lambda, b = _problem()
    g = jax.jit(lambda n: lmc.gaussian_after_steps(jnp.zeros(3), jnp.eye(3), Lambda, b,
                                                   ETA, BETA, n)[1])
    np.testing.assert_allclose(
        g(7), lmc.gaussian_after_steps(np.zeros(3), np.eye(3), Lambda, b, ETA, BETA, 7)[1],
        rtol=1e-13)


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------

BAD = [0.0, -0.1, float("nan"), float("inf")]


@pytest.mark.parametrize("bad", BAD)
def test_bad_step_size_raises(bad):
    Lambda, b = _problem()
    grad = lmc.quadratic_loss_grad(Lambda, b)
    s = lmc.init(jnp.zeros(3))
    with pytest.raises(ValueError, match="step_size"):
        lmc.step(jax.random.key(0), s, grad, bad, BETA)
    with pytest.raises(ValueError, match="step_size"):
        lmc.run(jax.random.key(0), s, grad, bad, BETA, 3)
    with pytest.raises(ValueError, match="step_size"):
        lmc.gaussian_after_steps(np.zeros(3), np.eye(3), Lambda, b, bad, BETA, 3)


@pytest.mark.parametrize("bad", BAD)
def test_bad_inverse_temperature_raises(bad):
    Lambda, b = _problem()
    grad = lmc.quadratic_loss_grad(Lambda, b)
    s = lmc.init(jnp.zeros(3))
    with pytest.raises(ValueError, match="inverse_temperature"):
        lmc.step(jax.random.key(0), s, grad, ETA, bad)
    with pytest.raises(ValueError, match="inverse_temperature"):
        lmc.run(jax.random.key(0), s, grad, ETA, bad, 3)
    with pytest.raises(ValueError, match="inverse_temperature"):
        lmc.gaussian_after_steps(np.zeros(3), np.eye(3), Lambda, b, ETA, bad, 3)


@pytest.mark.parametrize("bad", [-1, 2.5])
def test_bad_num_steps_raises(bad):
    Lambda, b = _problem()
    with pytest.raises(ValueError, match="num_steps"):
        lmc.run(jax.random.key(0), lmc.init(jnp.zeros(3)), lmc.quadratic_loss_grad(Lambda, b),
                ETA, BETA, bad)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="position"):
        lmc.init(jnp.zeros((3, 1)))
    with pytest.raises(ValueError, match="Lambda"):
        lmc.quadratic_loss_grad(np.eye(2), np.zeros(3))
    with pytest.raises(ValueError, match="grad"):
        lmc.step(jax.random.key(0), lmc.init(jnp.zeros(3)), lambda w: jnp.zeros(2), ETA, BETA)


def test_posterior_draw_is_the_target_law_the_small_step_chain_tends_to():
    """posterior_draw samples N(w_hat, (2 beta Lambda)^-1): the J -> infinity law of the chain
    as eta -> 0 (Prop. C.1); at the theory step eta = 1/(4 lambda_max) the chain's limit has
    the Euler factor (I + A)^-1 instead (negative control)."""
    rng = np.random.default_rng(7)
    X = rng.normal(size=(6, 3))
    Lambda, b, beta = np.eye(3) + X.T @ X, rng.normal(size=3), 2.0
    target_mean, target_cov = np.linalg.solve(Lambda, b), np.linalg.inv(2 * beta * Lambda)
    lam_max = np.linalg.eigvalsh(Lambda).max()
    mean, cov = lmc.gaussian_after_steps(np.zeros(3), np.zeros((3, 3)), Lambda, b,
                                         1e-6 / lam_max, beta, 10 ** 9)
    np.testing.assert_allclose(mean, target_mean, rtol=1e-4)
    np.testing.assert_allclose(cov, target_cov, rtol=1e-4, atol=1e-9)
    _, cov_theory = lmc.gaussian_after_steps(np.zeros(3), np.zeros((3, 3)), Lambda, b,
                                             0.25 / lam_max, beta, 10 ** 9)
    assert np.abs(cov_theory - target_cov).max() > 0.05 * np.abs(target_cov).max()

    loss = lmc.quadratic_loss(jnp.asarray(Lambda), jnp.asarray(b))
    keys = jax.random.split(jax.random.key(0), 40_000)
    draws = np.asarray(jax.vmap(lambda k: lmc.posterior_draw(k, loss, beta))(keys))
    np.testing.assert_allclose(draws.mean(axis=0), target_mean,
                               atol=5 * np.sqrt(np.diag(target_cov).max() / len(draws)))
    np.testing.assert_allclose(np.cov(draws.T), target_cov, atol=0.03 * np.abs(target_cov).max())

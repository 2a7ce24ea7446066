"""Langevin Monte Carlo (LMC), the sampler of Algorithm 3 (lines 6-9) and Eq. 11.

The kernel follows the blackjax shape: ``init(position) -> LMCState`` and
``step(key, state, ...) -> (LMCState, LMCInfo)``. Everything acts on ONE chain with a
position of shape ``(d,)``; vmap over chains, horizon steps or seeds at the call site.

We *minimise* a loss ``L`` and the chain targets the density ``p(w) ∝ exp(-β L(w))``
(paper, Sec. 3.1). One step is Eq. 11 / Algorithm 3 line 8::

    w' = w - η ∇L(w) + sqrt(2 η / β) ε,        ε ~ N(0, I).

For the quadratic loss of Eq. 17, ``L(w) = wᵀΛw - 2bᵀw + const`` with ``Λ = λI + Σ φφᵀ``,
the chain is a Gaussian AR(1) process and its law after any number of steps is known in
closed form (Prop. C.1, Eq. 18-19); ``gaussian_after_steps`` computes one stage of it.

Two samplers of J steps on that quadratic loss, with the same law:

* ``run``: the chain itself, J steps of Eq. 11 (cost O(J d^2));
* ``exact_run``: one draw from the chain's law after J steps, given the start,
  ``w_J = A^J w_0 + (I - A^J) ŵ + ξ``, ``ξ ~ N(0, (2η/β) Σ_{j<J} A^{2j})``, ``A = I - 2ηΛ``,
  from one eigendecomposition of Λ (``quadratic_loss``): O(d^3) whatever J is.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

from .jax64 import jax, jnp

from .checks import check_num_steps, check_positive_finite

Array = jax.Array
GradFn = Callable[[Array], Array]

__all__ = [
    "LMCState",
    "LMCInfo",
    "init",
    "step",
    "run",
    "QuadraticLoss",
    "quadratic_loss",
    "exact_run",
    "posterior_draw",
    "quadratic_loss_grad",
    "gaussian_after_steps",
]


class LMCState(NamedTuple):
    """State of one Langevin chain.

    Attributes:
      position: (d,) current parameter ``w``.
    """

    position: Array


class LMCInfo(NamedTuple):
    """Diagnostics of one LMC step (all scalars).

    Attributes:
      step_size: η used by the step.
      grad_norm: ‖∇L(w)‖ at the position the step started from.
      noise_norm: ‖sqrt(2η/β) ε‖, the length of the injected noise displacement.
    """

    step_size: Array
    grad_norm: Array
    noise_norm: Array


def _check_position(position: Array) -> None:
    if position.ndim != 1:
        raise ValueError(f"position must have shape (d,), got shape {position.shape}")


def init(position) -> LMCState:
    """Start a chain at ``position``.

    Args:
      position: (d,) initial parameter, e.g. the warm start ``w_h^{k,0} = w_h^{k-1,J_{k-1}}``
        of Algorithm 3 line 5, or zeros (line 1).

    Returns:
      LMCState with a float64 (d,) position.
    """
    position = jnp.asarray(position, dtype=jnp.float64)
    _check_position(position)
    return LMCState(position=position)


def step(
    key: Array,
    state: LMCState,
    grad: GradFn,
    step_size,
    inverse_temperature,
) -> tuple[LMCState, LMCInfo]:
    """One LMC step, Eq. 11 / Algorithm 3 line 8.

    Args:
      key: PRNG key for this step's Gaussian noise ε.
      state: LMCState with a (d,) position.
      grad: callable ``w -> ∇L(w)``, (d,) -> (d,), gradient of the LOSS being minimised.
      step_size: η > 0 (scalar).
      inverse_temperature: β > 0 (scalar); the target is ``∝ exp(-β L)``.

    Returns:
      (new_state, info).
    """
    check_positive_finite(step_size, "step_size")
    check_positive_finite(inverse_temperature, "inverse_temperature")
    w = state.position
    _check_position(w)
    g = grad(w)
    if g.shape != w.shape:
        raise ValueError(f"grad(w) must have the shape of w {w.shape}, got {g.shape}")

    eps = jax.random.normal(key, w.shape, dtype=w.dtype)  # Alg. 3 line 7: ε ~ N(0, I)
    drift = -step_size * g
    # The Langevin noise term of Eq. 11: its scale is sqrt(2η/β), i.e. it shrinks as
    # sqrt(η), not as η (which would make it plain noisy SGD with no stationary law).
    noise = jnp.sqrt(2.0 * step_size / inverse_temperature) * eps
    new_w = w + drift + noise  # Eq. 11

    info = LMCInfo(
        step_size=jnp.asarray(step_size, dtype=w.dtype),
        grad_norm=jnp.linalg.norm(g),
        noise_norm=jnp.linalg.norm(noise),
    )
    return LMCState(position=new_w), info


def run(
    key: Array,
    state: LMCState,
    grad: GradFn,
    step_size,
    inverse_temperature,
    num_steps,
) -> tuple[LMCState, LMCInfo]:
    """Run ``num_steps`` LMC steps (Algorithm 3 lines 6-9, ``J_k`` steps).

    Step ``j`` (0-based) draws its noise from ``jax.random.fold_in(key, j)``, so the same
    key gives the same chain bit for bit, whatever ``num_steps`` is: a run of ``J`` steps
    is a prefix of a run of ``J' > J`` steps with the same key.

    Args:
      key: PRNG key for the whole run.
      state: LMCState with a (d,) position.
      grad: callable ``w -> ∇L(w)``, (d,) -> (d,).
      step_size: η > 0 (scalar, may be traced).
      inverse_temperature: β > 0 (scalar, may be traced).
      num_steps: J ≥ 0, integer; may be a traced integer (J_k changes per episode).

    Returns:
      (final_state, info of the last step). With ``num_steps == 0`` the state is unchanged
      and ``grad_norm`` and ``noise_norm`` are 0.
    """
    check_positive_finite(step_size, "step_size")
    check_positive_finite(inverse_temperature, "inverse_temperature")
    check_num_steps(num_steps)
    _check_position(state.position)
    dtype = state.position.dtype
    zero = jnp.zeros((), dtype)
    info0 = LMCInfo(step_size=jnp.asarray(step_size, dtype), grad_norm=zero, noise_norm=zero)

    def body(j, carry):
        s, _ = carry
        return step(jax.random.fold_in(key, j), s, grad, step_size, inverse_temperature)

    return jax.lax.fori_loop(0, num_steps, body, (state, info0))


def _law_in_eigenbasis(lam, step_size, inverse_temperature, num_steps):
    """The law of J LMC steps on ``wᵀΛw - 2bᵀw`` along each eigenvector of Λ (eigenvalues lam).

    With a = 1 - 2ηl per direction, J steps map w_0 to ``a^J w_0 + g b + ξ``, ξ ~ N(0, v), with
    ``g = 2η Σ_{j<J} a^j`` (so g b = (1 - a^J) ŵ) and ``v = (2η/β) Σ_{j<J} a^{2j}``. Returns
    (a^J, g, v), each (d,). The sums never form 1 - a^J by subtraction (``_geometric_sum``):
    they stay accurate when ηl ≪ 1 (large condition numbers, DESIGN.md).
    """
    n = jnp.asarray(num_steps)
    eta = jnp.asarray(step_size, dtype=jnp.float64)
    beta = jnp.asarray(inverse_temperature, dtype=jnp.float64)
    two_eta_l = 2.0 * eta * lam
    a = 1.0 - two_eta_l  # eigenvalues of A
    a_pow = jnp.power(a, n)  # A^J; integer power keeps the sign of negative a
    # For a < 0 the sum has no cancellation (1 - a > 1); use the direct quotient there.
    mean_geom = jnp.where(
        a >= 0.0,
        _geometric_sum(jnp.abs(a), two_eta_l, n),
        (1.0 - a_pow) / jnp.where(a >= 0.0, 1.0, two_eta_l),
    )
    # 1 - a² = 2ηl (2 - 2ηl) is known without cancellation.
    noise_geom = _geometric_sum(a * a, two_eta_l * (2.0 - two_eta_l), n)
    return a_pow, 2.0 * eta * mean_geom, 2.0 * eta / beta * noise_geom


class QuadraticLoss(NamedTuple):
    """The loss ``L(w) = wᵀΛw - 2bᵀw + const`` of Eq. 17 in Λ's eigenbasis.

    Attributes:
      eigenvalues: (d,) eigenvalues of Λ, ascending.
      eigenvectors: (d, d) orthonormal eigenvectors (columns), ``Λ = V diag(l) Vᵀ``.
      b: (d,) the linear term.
    """

    eigenvalues: Array
    eigenvectors: Array
    b: Array


def quadratic_loss(Lambda, b) -> QuadraticLoss:
    """Eigendecompose Λ once, for any number of ``exact_run`` draws (one per chain).

    Args:
      Lambda: (d, d) symmetric positive-definite Λ (symmetrised before ``eigh``).
      b: (d,) vector b.
    """
    Lambda = jnp.asarray(Lambda, dtype=jnp.float64)
    b = jnp.asarray(b, dtype=jnp.float64)
    _check_quadratic(Lambda, b)
    lam, V = jnp.linalg.eigh(0.5 * (Lambda + Lambda.T))
    return QuadraticLoss(lam, V, b)


def exact_run(
    key: Array,
    state: LMCState,
    loss: QuadraticLoss,
    step_size,
    inverse_temperature,
    num_steps,
) -> tuple[LMCState, LMCInfo]:
    """``num_steps`` LMC steps on a quadratic loss, drawn exactly in law: O(d²) per draw.

    From the position w_0, ``run`` with ``grad = quadratic_loss_grad(Λ, b)`` ends at a Gaussian
    (``gaussian_after_steps`` with cov0 = 0)::

        w_J = A^J w_0 + (I - A^J) ŵ + ξ,    ξ ~ N(0, (2η/β) Σ_{j<J} A^{2j}),   A = I - 2ηΛ,

    which this draws in one step: ``ξ = V diag(sqrt(v)) Vᵀ ε`` with ε ~ N(0, I) drawn from
    ``key`` in the original coordinates, so the draw does not depend on the signs or the
    rotation (within a repeated eigenvalue) that ``eigh`` picks for the eigenvectors. Same law
    as the chain, not the same draw: the chain uses J noise vectors, this one.

    Args:
      key: PRNG key for the one Gaussian draw ε.
      state: LMCState with a (d,) position w_0 (the warm start).
      loss: ``quadratic_loss(Λ, b)``.
      step_size: η > 0 (may be traced); the law is that of the chain for any η, and the chain
        is stable (|A| < 1) only for η < 1/λ_max(Λ).
      inverse_temperature: β > 0 (may be traced).
      num_steps: J ≥ 0, integer (may be traced); the cost does not depend on it.

    Returns:
      (final_state, info): ``step_size`` η, ``grad_norm`` ‖∇L(w_0)‖ at the start and
      ``noise_norm`` ‖ξ‖, the whole J-step noise displacement. J = 0 returns w_0.
    """
    check_positive_finite(step_size, "step_size")
    check_positive_finite(inverse_temperature, "inverse_temperature")
    check_num_steps(num_steps)
    w = state.position
    _check_position(w)
    V = loss.eigenvectors
    _, gain, noise_var = _law_in_eigenbasis(loss.eigenvalues, step_size, inverse_temperature,
                                            num_steps)
    # Mean = w_0 + (I - A^J)(ŵ - w_0) = w_0 + V diag(g) Vᵀ (b - Λ w_0), since I - A^J = g Λ
    # along each eigenvector: w_0 moved along -∇L(w_0)/2, with no cancellation, and J = 0
    # (g = 0) returns w_0 exactly.
    half_neg_grad = loss.b - V @ (loss.eigenvalues * (V.T @ w))           # -∇L(w_0) / 2
    mean = w + V @ (gain * (V.T @ half_neg_grad))
    eps = jax.random.normal(key, w.shape, dtype=w.dtype)
    noise = V @ (jnp.sqrt(noise_var) * (V.T @ eps))
    info = LMCInfo(
        step_size=jnp.asarray(step_size, dtype=w.dtype),
        grad_norm=2.0 * jnp.linalg.norm(half_neg_grad),
        noise_norm=jnp.linalg.norm(noise),
    )
    return LMCState(position=mean + noise), info


def posterior_draw(key: Array, loss: QuadraticLoss, inverse_temperature) -> Array:
    """One draw from the law LMC targets, ``p(w) ∝ exp(-β L(w)) = N(ŵ, (2βΛ)⁻¹)``.

    This is the J → ∞, η → 0 limit of the chain (Sec. 3.1): the Bayesian posterior of the
    ridge regression when the targets' noise variance is s² = 1/(2β) (so ``N(ŵ, s² Λ⁻¹)``),
    and what exact-posterior Thompson sampling draws fresh every episode. It differs from
    the J → ∞ limit at a fixed η, whose covariance carries the Euler factor (I + A)⁻¹
    (``gaussian_after_steps``), and it does not depend on a warm start.

    ``w = ŵ + V diag((2β l)^(-1/2)) Vᵀ ε`` with ε ~ N(0, I) drawn from ``key`` in the original
    coordinates (so the draw does not depend on the eigenvectors' signs), and ŵ = V diag(1/l)
    Vᵀ b. Returns (d,).
    """
    check_positive_finite(inverse_temperature, "inverse_temperature")
    V, lam = loss.eigenvectors, loss.eigenvalues
    beta = jnp.asarray(inverse_temperature, dtype=jnp.float64)
    mean = V @ ((V.T @ loss.b) / lam)
    eps = jax.random.normal(key, loss.b.shape, dtype=loss.b.dtype)
    return mean + V @ ((V.T @ eps) / jnp.sqrt(2.0 * beta * lam))


def quadratic_loss_grad(Lambda, b) -> GradFn:
    """Gradient of the quadratic loss of Eq. 17 in sufficient-statistics form.

    ``L(w) = wᵀΛw - 2bᵀw + const`` (with ``Λ = λI + Σ_τ φφᵀ`` and ``b = Σ_τ φ·target``),
    so ``∇L(w) = 2(Λw - b)``.

    Args:
      Lambda: (d, d) symmetric positive-definite Λ.
      b: (d,) vector b.

    Returns:
      callable (d,) -> (d,).
    """
    Lambda = jnp.asarray(Lambda, dtype=jnp.float64)
    b = jnp.asarray(b, dtype=jnp.float64)
    _check_quadratic(Lambda, b)

    def grad(w: Array) -> Array:
        return 2.0 * (Lambda @ w - b)

    return grad


def _check_quadratic(Lambda: Array, b: Array) -> None:
    if b.ndim != 1:
        raise ValueError(f"b must have shape (d,), got shape {b.shape}")
    d = b.shape[0]
    if Lambda.shape != (d, d):
        raise ValueError(f"Lambda must have shape ({d}, {d}), got shape {Lambda.shape}")


def _geometric_sum(r: Array, one_minus_r: Array, n: Array) -> Array:
    """Elementwise Σ_{j<n} r^j for r ≥ 0, accurate when r is close to 1.

    ``one_minus_r`` is passed separately because callers know it exactly (e.g. 2ηλ_i),
    while forming ``1 - r`` from a rounded r would lose every digit when ηλ_i ≪ 1.
    Near r = 1 we use ``(1 - r^n)/(1 - r) = -expm1(n log r)/(1 - r)`` with
    ``log r = log1p(-(1 - r))``; for small r the direct quotient is already exact.
    """
    safe = jnp.where(one_minus_r == 0.0, 1.0, one_minus_r)
    direct = (1.0 - jnp.power(r, n)) / safe
    log_r = jnp.log1p(-jnp.where(r < 0.25, 0.5, one_minus_r))
    near_one = -jnp.expm1(n * log_r) / safe
    out = jnp.where(r < 0.25, direct, near_one)
    return jnp.where(one_minus_r == 0.0, n.astype(r.dtype), out)


def gaussian_after_steps(
    mean0,
    cov0,
    Lambda,
    b,
    step_size,
    inverse_temperature,
    num_steps,
) -> tuple[Array, Array]:
    """Exact law of ``num_steps`` LMC steps on ``L(w) = wᵀΛw - 2bᵀw`` from ``w ~ N(mean0, cov0)``.

    With ``A = I - 2ηΛ``, ``ŵ = Λ⁻¹b`` and ``J = num_steps`` the chain is the AR(1) recursion
    ``w' = A w + 2ηb + sqrt(2η/β) ε``, whose law after J steps is Gaussian with (one stage of
    Prop. C.1; chaining stages with each stage's Λ_i, η_i, β_i, J_i gives Eq. 18-19)::

        mean = A^J mean0 + (I - A^J) ŵ                                   (Eq. 18)
        cov  = A^J cov0 A^J + (1/β) (I - A^{2J}) Λ⁻¹ (I + A)⁻¹            (Eq. 19)

    For ``0 < η < 1/λ_max(Λ)`` (|A| < 1) the J → ∞ limit is the stationary law
    ``N(ŵ, (1/β) Λ⁻¹ (I + A)⁻¹)``; note that it is NOT the target ``N(ŵ, (2βΛ)⁻¹)``: the
    (I + A)⁻¹ factor is the bias of the Euler discretisation, which vanishes only as η → 0.

    All matrices are functions of the symmetric Λ, so we work in its eigenbasis
    ``Λ = V diag(l) Vᵀ``, where A is ``diag(1 - 2ηl)``. We never form ``I - A^J`` by
    subtraction: ``(I - A^J) Λ⁻¹ = 2η Σ_{j<J} A^j`` and
    ``(I - A^{2J}) Λ⁻¹ (I + A)⁻¹ = 2η Σ_{j<J} A^{2j}``, summed by ``_geometric_sum``,
    which stays accurate when ηl ≪ 1 (large condition numbers, DESIGN.md).

    Args:
      mean0: (d,) initial mean.
      cov0: (d, d) initial covariance (zeros for a point start).
      Lambda: (d, d) symmetric positive-definite Λ.
      b: (d,) vector b.
      step_size: η > 0.
      inverse_temperature: β > 0.
      num_steps: J ≥ 0, integer (may be traced).

    Returns:
      (mean (d,), cov (d, d)).
    """
    check_positive_finite(step_size, "step_size")
    check_positive_finite(inverse_temperature, "inverse_temperature")
    check_num_steps(num_steps)
    mean0 = jnp.asarray(mean0, dtype=jnp.float64)
    cov0 = jnp.asarray(cov0, dtype=jnp.float64)
    loss = quadratic_loss(Lambda, b)
    d = loss.b.shape[0]
    if mean0.shape != (d,):
        raise ValueError(f"mean0 must have shape ({d},), got shape {mean0.shape}")
    if cov0.shape != (d, d):
        raise ValueError(f"cov0 must have shape ({d}, {d}), got shape {cov0.shape}")
    V = loss.eigenvectors
    a_pow, gain, noise_var = _law_in_eigenbasis(loss.eigenvalues, step_size,
                                                inverse_temperature, num_steps)
    # Mean, Eq. 18: A^J mean0 + (I - A^J) Λ⁻¹ b = A^J mean0 + 2η Σ_{j<J} A^j b.
    mean = V @ (a_pow * (V.T @ mean0) + gain * (V.T @ loss.b))
    # Covariance, Eq. 19: A^J cov0 A^J + (2η/β) Σ_{j<J} A^{2j}.
    c0_e = V.T @ cov0 @ V
    cov_e = a_pow[:, None] * c0_e * a_pow[None, :] + jnp.diag(noise_var)
    cov = V @ cov_e @ V.T
    return mean, 0.5 * (cov + cov.T)

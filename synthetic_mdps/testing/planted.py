"""Families with a planted, localised error in one claim, and their honest twins: the panel on
which the detection power of ``check_family`` is measured (benchmarks/check_power.py).

Every family here has phi = (1 - s) p(x) + s q(x) with anchors p(x), q(x) ~ Dirichlet(1_d)
and a bump s(a) = 1 - F(a) / Z in [0, 1], so Q = w . p + kappa s with kappa(x, w) = w . (q - p).
Each F is built so that its true constants are closed forms (``claims_are_exact`` in
tests/test_check_power.py compares them with dense grids):

* ``radial_pl(where, m)``: F = g(r)^2 / 2, r = |a - c|, g' = n(r) with n = 1 - delta on
  r <= r_a, a C^2 smoothstep up to n = 1 at r_b, and 1 beyond. Then
  1/2 |grad s|^2 = n^2 / Z (1 - s) exactly, so Q's PL ratio is kappa n(r)^2 / Z: the true mu is
  kappa (1 - delta)^2 / Z. The planted claim mu = kappa / Z holds outside the disc r < r_b and
  is (1 - delta)^-2 = 1.5 times too large on r <= r_a.
* ``radial_l(where, m)``: F = |a - c|^2 / 2 + B(|a - p|) with B' = rho (1 - S(t)) / 2 a cap
  on the disc |a - p| < rho_1 (S the smoothstep, t = (rho - rho_0) / (rho_1 - rho_0), rho_0 =
  rho_1 / 2). Hess F = I outside the disc; inside, its eigenvalues are 1 + B'/rho in [1, 1.5]
  (tangential) and 1 + B'' in [-0.875, 1.5] (radial), both 1.5 on rho <= rho_0, so the true L
  is 1.5 |kappa| / Z. The planted claim L = |kappa| / Z is 1.5 times too small there.
* ``one_state(claim)``: the plain bowl F = |a - c(x)|^2 / 2 (mu = kappa / Z and L = |kappa| / Z,
  both tight at every action) at S = 20, with the claim 1.5 times wrong at state 13 only.

``where`` is "corner" (the error region is a corner of the box: c, or p, the vertex
(1, ..., 1)) or "interior" (a disc touching no face). The region where the planted claim
fails covers 5% of the box (r_b, rho_1 below). The honest twin (``honest=True``) claims the
true constant, which is attained, so a twin's claim is tight and a checker must not flag it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..core import box_vertices, size_params
from ..user_family import Family

DEPTH = 1.5                         # each planted claim is wrong by this factor at its worst
AREA = 0.05                         # ... on this fraction of the box
ONE_STATE, ONE_STATE_S = 13, 20     # the broken state of the one-state families, their S
_EPS = 64 * np.finfo(np.float64).eps


def _smooth(t, xp):
    """The C^2 smoothstep 6t^5 - 15t^4 + 10t^3 on t clipped to [0, 1]."""
    t = xp.clip(t, 0.0, 1.0)
    return t ** 3 * (10.0 + t * (-15.0 + 6.0 * t))


def _int_one_minus_smooth(t, xp):
    """int_0^t (1 - S), t clipped to [0, 1]."""
    t = xp.clip(t, 0.0, 1.0)
    return t - t ** 4 * (2.5 + t * (-3.0 + t))


def _int_tau_one_minus_smooth(t, xp):
    """int_0^t tau (1 - S(tau)) dtau, t clipped to [0, 1]."""
    t = xp.clip(t, 0.0, 1.0)
    return 0.5 * t ** 2 - t ** 5 * (2.0 + t * (-2.5 + t * 6.0 / 7.0))


def _radius(u2, xp):
    """sqrt(u2) with a finite derivative at 0 (the branches that use it are cut there)."""
    return xp.sqrt(xp.where(u2 > 0.0, u2, 1.0))


def _disc_radius(where: str, m: int, area: float = AREA) -> float:
    """The radius whose disc (a quarter disc at a corner for m = 2) covers ``area`` of the box."""
    box = 2.0 ** m
    if m == 1:
        return area * box if where == "corner" else area * box / 2
    if m == 2:
        return math.sqrt(area * box * (4 if where == "corner" else 1) / math.pi)
    raise ValueError("the planted families have m = 1 or 2")


_INTERIOR = {1: np.array([0.3]), 2: np.array([0.3, -0.2])}


class Shape(NamedTuple):
    """The fixed geometry of a radial family: centres, radii, normaliser Z."""

    c: np.ndarray            # (m,) the bump's maximiser
    p: np.ndarray            # (m,) the cap's centre (radial_l), else c
    r_a: float
    r_b: float
    delta: float
    Z: float


def _pl_shape(where: str, m: int, area: float = AREA) -> Shape:
    c = np.ones(m) if where == "corner" else _INTERIOR[m].copy()
    r_b = _disc_radius(where, m, area)
    rmax = float(np.linalg.norm(box_vertices(m) - c, axis=1).max())
    # g <= r, so F <= rmax^2 / 2 = Z and s is in [0, 1].
    return Shape(c, c, 0.7 * r_b, r_b, 1.0 - DEPTH ** -0.5, 0.5 * rmax ** 2)


def _l_shape(where: str, m: int, area: float = AREA) -> Shape:
    p = np.ones(m) if where == "corner" else _INTERIOR[m].copy()
    c = -0.6 * np.ones(m)
    rho1 = _disc_radius(where, m, area)
    rmax = float(np.linalg.norm(box_vertices(m) - c, axis=1).max())
    shape = Shape(c, p, 0.5 * rho1, rho1, 0.0, 0.0)
    # c is the unique minimiser of F when |c - p| > 1.71 rho_1 (F >= (|c-p| - rho_1)^2 / 2 > B_max
    # on the cap, F(c) = B_max): true for both geometries here.
    assert np.linalg.norm(c - p) > 1.71 * rho1
    return shape._replace(Z=0.5 * rmax ** 2 + _cap_max(shape))


def _pl_F(shape: Shape, a, xp):
    u2 = ((a - shape.c) ** 2).sum(axis=-1)
    r = _radius(u2, xp)
    ra, rb, delta = shape.r_a, shape.r_b, shape.delta
    t = (r - ra) / (rb - ra)
    g_out = r - delta * (ra + (rb - ra) * _int_one_minus_smooth(t, xp))
    inner = 0.5 * (1.0 - delta) ** 2 * u2              # g = (1 - delta) r on r <= r_a
    return xp.where(u2 <= ra ** 2, inner, 0.5 * g_out ** 2)


def _pl_n(shape: Shape, r, xp):
    """n(r) = g'(r) (numpy): the PL ratio of s is n^2 / Z."""
    return 1.0 - shape.delta * (1.0 - _smooth((r - shape.r_a) / (shape.r_b - shape.r_a), xp))


def _cap(shape: Shape, rho2, xp):
    """B(rho) = int_0^rho tau (1 - S(t(tau))) / 2 dtau, from rho^2."""
    rho = _radius(rho2, xp)
    r0, d = shape.r_a, shape.r_b - shape.r_a
    t = (rho - r0) / d
    outer = 0.25 * r0 ** 2 + 0.5 * d * (r0 * _int_one_minus_smooth(t, xp)
                                        + d * _int_tau_one_minus_smooth(t, xp))
    return xp.where(rho2 <= r0 ** 2, 0.25 * rho2, outer)


def _cap_max(shape: Shape) -> float:
    return float(_cap(shape, np.array(shape.r_b ** 2 * 4.0), np)) if shape.r_b else 0.0


def _l_F(shape: Shape, a, xp):
    u2 = ((a - shape.c) ** 2).sum(axis=-1)
    rho2 = ((a - shape.p) ** 2).sum(axis=-1)
    return 0.5 * u2 + _cap(shape, rho2, xp)


def _anchors(rng, p):
    S, d, m = p["n_states"], p["feature_dim"], p["action_dim"]
    return {"p": rng.dirichlet(np.ones(d), S), "q": rng.dirichlet(np.ones(d), S)}


def _kappa(arrays, w, x):
    return (arrays["q"][x] - arrays["p"][x]) @ w


def _mix(arrays, x, s):
    s = s[..., None]
    return (1.0 - s) * arrays["p"][x] + s * arrays["q"][x]


def _grid(m: int) -> np.ndarray:
    n = 2001 if m == 1 else 181
    axis = np.linspace(-1.0, 1.0, n)
    return np.stack(np.meshgrid(*([axis] * m), indexing="ij"), axis=-1).reshape(-1, m)


def _maximizer(F, shape: Shape, m: int, G: float, L: float):
    """maximize(arrays, w, states): kappa > 0 -> c (F's unique minimiser, exact); kappa <= 0 ->
    the argmax of F over a grid of spacing h, error G h sqrt(m) / 2 + L (h sqrt(m) / 2)^2 / 2
    times |kappa| / Z (G >= |grad F|, L >= ||Hess F||: the nearest grid point of the maximiser
    is that close)."""
    grid = _grid(m)
    h = 2.0 / (round(len(grid) ** (1 / m)) - 1)
    top = grid[np.argmax(F(shape, grid, np))]
    reach = h * math.sqrt(m) / 2

    def maximize(arrays, w, states):
        kappa = _kappa(arrays, w, states)
        actions = np.where((kappa > 0)[:, None], shape.c[None], top[None])
        error = np.where(kappa > 0, _EPS, (G * reach + 0.5 * L * reach ** 2) / shape.Z)
        return actions, (error * np.abs(kappa) + _EPS) * (1.0 + np.abs(w).max())
    return maximize


def _tag(area: float) -> str:
    return "" if area == AREA else f"-area{round(area * 1e4):d}bp"      # basis points


def radial_pl(where: str, m: int, honest: bool = False, area: float = AREA) -> Family:
    """PL claimed 1.5x too large on a disc of ``area`` (5%) of the box around the maximiser
    (module doc)."""
    shape = _pl_shape(where, m, area)
    scale = (1.0 - shape.delta) ** 2 if honest else 1.0
    rmax = math.sqrt(2 * shape.Z)
    # Hess F: radial n^2 + g n' (n' <= delta 15/8 / (r_b - r_a), g <= r), tangential g n / r <= 1.
    hess = 1.0 + rmax * shape.delta * 1.875 / (shape.r_b - shape.r_a)

    def features(arrays, x, a, xp):
        return _mix(arrays, x, 1.0 - _pl_F(shape, a, xp) / shape.Z)

    def pl(arrays, w, x, xp):
        return scale * xp.maximum(_kappa(arrays, w, x), 0.0) / shape.Z

    def lipschitz(arrays, w, x, xp):
        return hess * xp.abs(_kappa(arrays, w, x)) / shape.Z

    name = f"{'honest' if honest else 'planted'}-pl-{where}-m{m}{_tag(area)}"
    return Family(
        name=name, doc=f"mu claimed {'exactly' if honest else '1.5x too large'} on a "
                       f"{where} disc of {area:.1%} of the box (synthetic_mdps.testing.planted)",
        params=size_params(states=(1, 64, 4), dim=(2, 16, 4), actions=(m, m, m),
                           horizon=(1, 10, 2)),
        draw=_anchors, features=features, lipschitz=lipschitz, pl=pl,
        maximize=_maximizer(_pl_F, shape, m, rmax, hess))


def radial_l(where: str, m: int, honest: bool = False, area: float = AREA) -> Family:
    """L claimed 1.5x too small on a cap of ``area`` (5%) of the box away from the maximiser
    (module doc)."""
    shape = _l_shape(where, m, area)
    scale = DEPTH if honest else 1.0
    G = math.sqrt(2 * (shape.Z - _cap_max(shape))) + 0.25 * shape.r_b     # |u| + B'

    def features(arrays, x, a, xp):
        return _mix(arrays, x, 1.0 - _l_F(shape, a, xp) / shape.Z)

    def lipschitz(arrays, w, x, xp):
        return scale * xp.abs(_kappa(arrays, w, x)) / shape.Z

    name = f"{'honest' if honest else 'planted'}-l-{where}-m{m}{_tag(area)}"
    return Family(
        name=name, doc=f"L claimed {'exactly' if honest else '1.5x too small'} on a "
                       f"{where} cap of {area:.1%} of the box (synthetic_mdps.testing.planted)",
        params=size_params(states=(1, 64, 4), dim=(2, 16, 4), actions=(m, m, m),
                           horizon=(1, 10, 2)),
        draw=_anchors, features=features, lipschitz=lipschitz,
        maximize=_maximizer(_l_F, shape, m, G, DEPTH))


def _bowl_draw(rng, p):
    S, m = p["n_states"], p["action_dim"]
    return {**_anchors(rng, p), "c": rng.uniform(-0.8, 0.8, (S, m))}


def one_state(claim: str, honest: bool = False) -> Family:
    """The bowl at S = 20 with ``claim`` ('pl' or 'lipschitz') 1.5x wrong at state 13 only."""
    def s(arrays, x, a, xp):
        m = a.shape[-1]
        return 1.0 - ((a - arrays["c"][x]) ** 2).sum(axis=-1) / (4.0 * m)

    def wrong(x, xp, factor):
        return 1.0 if honest else xp.where(x == ONE_STATE, factor, 1.0)

    def features(arrays, x, a, xp):
        return _mix(arrays, x, s(arrays, x, a, xp))

    def lipschitz(arrays, w, x, xp):
        m = arrays["c"].shape[-1]
        factor = wrong(x, xp, 1.0 / DEPTH) if claim == "lipschitz" else 1.0
        return factor * xp.abs(_kappa(arrays, w, x)) / (2.0 * m)

    def pl(arrays, w, x, xp):
        m = arrays["c"].shape[-1]
        factor = wrong(x, xp, DEPTH) if claim == "pl" else 1.0
        return factor * xp.maximum(_kappa(arrays, w, x), 0.0) / (2.0 * m)

    def maximize(arrays, w, states):
        c = arrays["c"][states]
        kappa = _kappa(arrays, w, states)
        far = np.where(c > 0, -1.0, 1.0)
        return np.where((kappa > 0)[:, None], c, far), _EPS * (1.0 + np.abs(w).max())

    short = "l" if claim == "lipschitz" else "pl"
    name = f"{'honest' if honest else 'planted'}-{short}-one-state"
    return Family(
        name=name, doc=f"bowl at S = {ONE_STATE_S}, {claim} claimed "
                       f"{'exactly' if honest else f'1.5x wrong at state {ONE_STATE}'} "
                       f"(synthetic_mdps.testing.planted)",
        params=size_params(states=(ONE_STATE_S, ONE_STATE_S, ONE_STATE_S), dim=(2, 16, 4),
                           actions=(1, 2, 2), horizon=(1, 10, 2)),
        draw=_bowl_draw, features=features, lipschitz=lipschitz, pl=pl, maximize=maximize)


class Planted(NamedTuple):
    """One row of the panel: the family, the claim it breaks, and whether it is honest."""

    family: Family
    claim: str
    honest: bool
    error: str               # what is wrong, in words


def panel(area: float = AREA) -> tuple[Planted, ...]:
    """Every planted error with its honest twin (pairs, planted first); the regional errors
    cover ``area`` of the box."""
    rows = []
    for make, claim, what in ((radial_pl, "pl", "mu 1.5x too large"),
                              (radial_l, "lipschitz", "L 1.5x too small")):
        for where in ("corner", "interior"):
            for m in (1, 2):
                for honest in (False, True):
                    region = "a corner" if where == "corner" else "an interior"
                    rows.append(Planted(make(where, m, honest, area), claim, honest,
                                        f"{what} on {region} region of {area:.1%}, m = {m}"))
    for claim, what in (("pl", "mu 1.5x too large"), ("lipschitz", "L 1.5x too small")):
        for honest in (False, True):
            rows.append(Planted(one_state(claim, honest), claim, honest,
                                f"{what} at one state of S = {ONE_STATE_S}"))
    return tuple(rows)


__all__ = ["DEPTH", "AREA", "ONE_STATE", "ONE_STATE_S", "Planted", "Shape", "panel",
           "radial_pl", "radial_l", "one_state"]

"""Family ``pl-curved``: circular arcs of constant norm on the simplex; PL, interior optimum, sqrt(T).

Why this family (curvature at a fixed instance). On ``pl-bump`` the argmax
is the bump centre for every w with kappa > 0; on ``pl-quadratic`` every state has its own
random anchors, so the features of the greedy actions of all states span R^d and acting
greedily identifies w at rate 1/k in every direction: a good learner's regret stops growing.
Regret of order sqrt(T) for a FIXED instance needs what linear bandits on the unit ball have
(Rusmevichientong & Tsitsiklis 2010, "Linearly parameterized bandits", Math. Oper. Res.
35(2), Thm 2.1: Omega(d sqrt(T)) under a T-independent prior, and PEGE attains O(d sqrt(T));
Lattimore & Szepesvari, *Bandit Algorithms*, ch. 24): (i) a smooth, curved action set with an
interior optimum that moves with the unknown parameter, and (ii) no free information: data
collected at the greedy action a0 must be CONSISTENT with a0 being optimal. (ii) is what a
norm does: the ridge estimate from data at a0 alone is w ~ phi(a0), whose greedy action is
argmax_a phi(a).phi(a0), which is a0 exactly when ||phi(a)|| is the same for every a
(Cauchy-Schwarz). Features of varying norm (``pl-quadratic``, and a Bezier-curve version of this
family we tried first) push a greedy learner off a0 for free: on that version Algorithm 3's
regret per episode fell like 1/k over k in [1000, 4000] (log K regret, 4 seeds). Here
every action's feature has the same norm: an arc of a circle around the barycentre of a face
of the simplex. Every episode then trades information against a quadratic loss.

Construction. Coordinates: ``d_s = d - 3m >= 1`` state coordinates and one triple (b_i, g_i,
c_i) per action dimension i = 1..m (so 3m + 1 <= d; default m = floor((d - 1)/3)). In triple
i, with the orthonormal sum-zero directions u1 = (2 e_g - e_b - e_c)/sqrt(6) and
u2 = (e_c - e_b)/sqrt(2), action dimension i moves along the arc

    arc_i(a_i) = (e_b + e_g + e_c)/3 + r (cos(Theta a_i) u1 + sin(Theta a_i) u2),

of half-width Theta (``arc_half_width``) centred on the direction of g_i, of radius
r = ``arc_radius`` / sqrt(6) <= 1/sqrt(6), the radius of the circle inscribed in the face: so
arc_i is on the simplex of its triple. Then

    psi(a) = (1/m) sum_i arc_i(a_i),      phi(x, a) = s_x sigma(x) + (1 - s_x) psi(a),

with sigma(x) ~ Dirichlet(1) over the state coordinates and s_x ~ U[0, s_max]: phi is a convex
combination of simplex points (on the simplex), C^infinity in a, and ||phi(x, a)|| depends on
x only (the triples are disjoint and every arc has constant norm).

Optimum away from the start (``optimum_offset`` o in [0, 1)). The agents start at the box
centre (their first ``previous_actions`` are 0), and with o = 0 the arc's centre a = 0 is the
direction of g, next to every a*_h (|omega_i| is small): a policy that never leaves the centre
loses little. With o > 0 every arc is turned by c0 = -o Theta,

    arc_i(a_i) = (e_b + e_g + e_c)/3 + r (cos(Theta a_i + c0) u1 + sin(Theta a_i + c0) u2),

so the g direction sits at a_i = o and a*_{h,i} = o + omega_i / Theta (clipped to the arc's end
when that leaves [-1, 1]): every a*_h is at distance about o from the centre, and the
always-centre policy pays about rho_i (1 - cos(o Theta - omega_i)) per step and dimension. The
turned arc is still an arc of the same inscribed circle (on the simplex, constant norm), so
everything below holds with omega_i replaced by the angle delta_i = omega_i - c0 (wrapped to
(-pi, pi]) between w's direction and the arc's centre.

Rewards and transitions: theta_h of a g coordinate ~ U[(1 + margin)/2, 1], of b, c and the
state coordinates ~ U[0, (1 - margin)/2] (``margin``); mu[h, i] = (1 - rho) nu[h] + rho xi[h, i]
with Dirichlet(1/2) nu, xi over states: every mu[h, i] is a distribution (a valid linear MDP).
s_x varies over states, so V_{h+1} does too and the regression targets r + V_{h+1}(x') are
noisy at every step h < H (a noiseless problem would be learnt in d episodes).

Q and its maximisation. Q(x, a) = const(x) + sum_i rho_i(x) cos(Theta a_i - delta_i) with
omega_i = atan2(w.u2_i, w.u1_i), delta_i = omega_i - c0 (= omega_i when o = 0),
R_i = r ||(w.u1_i, w.u2_i)|| and rho_i(x) = (1 - s_x) R_i / m: separable, each term a cosine of
the angle. Per dimension the box maximiser is a_i* = delta_i / Theta when |delta_i| <= Theta
(interior), else the end of the arc closer to delta_i on the circle (cosine has one maximum and one minimum per turn, so an arc not
containing omega_i has its maximum at an end): closed form, exact up to rounding, and the same
for every state.

Constants. |d^2 q_i / d a_i^2| = rho_i Theta^2 |cos| <= rho_i Theta^2, so the gradient is
L-Lipschitz with L = max_i rho_i Theta^2 (any w). PL: per dimension
1/2 (q_i')^2 = 1/2 rho_i^2 Theta^2 sin^2(D) and q_i* - q_i <= rho_i (1 - cos D) with D the
angle to omega_i, so 1/2 (q_i')^2 >= 1/2 rho_i Theta^2 (1 + cos D)(q_i* - q_i); summing over the
separable terms, PL holds with

    mu = min_i 1/2 rho_i Theta^2 (1 + cos(Theta + |delta_i|))     when Theta + |delta_i| < pi,

(the farthest point of the arc from delta_i is at angle Theta + |delta_i|). With o = 0 the sign
condition for Theta <= pi/2 is |omega_i| < pi/2, i.e. w_g - (w_b + w_c)/2 > 0; for the optimal
weights
w_g - (w_b + w_c)/2 >= margin - rho span(V*_{h+1}) >= margin - rho (H - 1) (``margin``), so the
default rho certifies PL for every Q*_h. Outside it ``pl_constant`` returns 0 (no claim; with
omega_i + pi inside the arc, a stationary minimum there breaks PL).

Why regret should grow like sqrt(T), and with which dimensions. Near the optimum
Q* - Q ~ sum_i rho_i Theta^2 (a_i - a_i*)^2 / 2. Greedy data at a* only see phi(a*) and, by the
constant norm, confirm it; the m angles omega_i are learned only from deviations delta, which
cost delta^2 per step and give information delta^2. Balancing them (as Thompson sampling does
with its own posterior spread) gives regret ~ sqrt(K) per step, as on the ball; with the
default m ~ d/3 the hard part grows with d. This is the heuristic of the ball, not a theorem
for this family: the report checks it (regret increments, a greedy learner that stops
exploring and pays a constant per episode, eps-greedy's linear floor). Measured (preset
``scaling``: d = 4, S = 10, H = 5, K = 8000, 8 seeds, beta = 1): Algorithm 3's regret per
episode falls like k^{-0.51} (T-exponent 0.49 [0.45, 0.54] from the increments), greedy's and
eps-greedy's are constant (exponents 1.00 and 0.97).
"""

from __future__ import annotations

import math

import numpy as np

from ..core import (ActionMaximum, FeatureMap, InvalidMDPError, LinearMDP, Param, rounding_error,
                    size_params)
from .margin import MARGIN_PARAMS, margin_theta

NAME = "pl-curved"
PARAMS: dict[str, Param] = {
    **size_params(states=(1, 100_000, 10), dim=(4, 512, 8)),
    "action_dim": Param(lambda p: (p["feature_dim"] - 1) // 3, 1, 170,
                        "action dimension m; A = [-1, 1]^m; needs 3m + 1 <= d "
                        "(default floor((d - 1)/3))", integer=True),
    **MARGIN_PARAMS,
    "arc_half_width": Param(1.0, 0.05, math.pi / 2, "Theta: half-width (radians) of each arc"),
    "arc_radius": Param(0.9, 0.05, 1.0, "arc radius as a fraction of the inscribed 1/sqrt(6)"),
    "state_weight_max": Param(0.2, 0.0, 0.9, "s_max: phi puts weight s_x ~ U[0, s_max] on the state part"),
    "optimum_offset": Param(0.0, 0.0, 1.0, "o: each arc turned by -o Theta, so the g direction "
                            "(near every a*_h) sits at a_i = o instead of the box centre",
                            high_open=True, recorded_at_default=False),
}


def layout(d: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Coordinate roles: (state coordinates (d_s,), b (m,), g (m,), c (m,))."""
    d_s = d - 3 * m
    triple = d_s + 3 * np.arange(m)
    return np.arange(d_s), triple, triple + 1, triple + 2


def wrap_angle(delta, xp=np):
    """An angle difference within (-2 pi, 2 pi) wrapped to [-pi, pi] (elementwise)."""
    return xp.where(delta > math.pi, delta - 2 * math.pi,
                    xp.where(delta < -math.pi, delta + 2 * math.pi, delta))


class ArcFeatures(FeatureMap):
    """``phi = s_x sigma(x) + (1 - s_x)/m sum_i arc_i(a_i)``; see the module docstring.

    Arrays: state_part (S, d) = s_x sigma(x); scale (S,) = 1 - s_x; centre (m, d), u1, u2 (m, d)
    the arcs' centres and in-plane directions (already times the radius r); arc_turn (m,) the
    angle c0 = -o Theta of the arc's middle (a_i = 0) from u1; Theta a float.
    """

    claims_pl = True

    def __init__(self, state_part, scale, centre, u1, u2, half_width, arc_turn=None):
        self.state_part, self.scale = state_part, scale
        self.centre, self.u1, self.u2, self.half_width = centre, u1, u2, float(half_width)
        self.arc_turn = np.zeros(centre.shape[0]) if arc_turn is None else np.asarray(arc_turn)
        self.n_states, self.feature_dim = state_part.shape
        self.action_dim = centre.shape[0]

    def turn_at(self, x, xp=np):
        """The angle of each arc's middle at states ``x``: (m,), the same in every state
        (``pl-rotated`` turns it per state)."""
        return xp.asarray(self.arc_turn)

    def features(self, x, a, xp=np):
        # + c0 of exactly 0.0 changes no bit: o = 0 gives the untouched family.
        angle = self.half_width * a + self.turn_at(x, xp)                    # (..., m)
        arcs = (xp.asarray(self.centre) + xp.cos(angle)[..., None] * xp.asarray(self.u1)
                + xp.sin(angle)[..., None] * xp.asarray(self.u2))            # (..., m, d)
        psi = arcs.sum(axis=-2) / self.action_dim
        return xp.asarray(self.state_part)[x] + xp.asarray(self.scale)[x][..., None] * psi

    def jacobian(self, x, a):
        angle = self.half_width * a + self.turn_at(x)
        d_arc = self.half_width * (-np.sin(angle)[..., None] * self.u1
                                   + np.cos(angle)[..., None] * self.u2)     # (..., m, d)
        return (self.scale[x][..., None, None] * d_arc / self.action_dim).swapaxes(-1, -2)

    def angles(self, w, xp=np):
        """(omega_i, R_i r-scaled amplitude): the angle of w in each triple's plane, (m,) each."""
        p1, p2 = xp.asarray(self.u1) @ w, xp.asarray(self.u2) @ w           # r-scaled projections
        return xp.arctan2(p2, p1), xp.sqrt(p1 ** 2 + p2 ** 2)

    def arc_angles(self, w, xp=np):
        """delta_i = omega_i - c0 wrapped to [-pi, pi]: w's angle from the arc's middle, (m,).
        (Subtracting c0 = 0 and skipping the wrap keeps omega's bits when o = 0.)"""
        omega, _ = self.angles(w, xp)
        return wrap_angle(omega - xp.asarray(self.arc_turn), xp)

    def amplitudes(self, w, x=None, xp=np):
        """rho_i(x) = (1 - s_x) R_i / m: (S, m) (or at states ``x``)."""
        _, R = self.angles(w, xp)
        return xp.asarray(self.scale)[self._states(x, xp)][..., None] * R / self.action_dim

    def maximize(self, w, states=None):
        states = np.arange(self.n_states) if states is None else np.asarray(states)
        actions = np.broadcast_to(self.maximize_actions(w), (len(states), self.action_dim)).copy()
        values = self.q_value(states, actions, w)
        return ActionMaximum(actions, values, rounding_error(values, np.abs(w).max()))

    def maximize_actions(self, w, xp=np):
        """The closed-form argmax a* (m,), the same for every state, array-generic: an agent
        can call it inside its compiled program (``LinearEnv.maximize``) instead of through
        a host callback."""
        omega = self.arc_angles(w, xp)                  # the angle from the arc's middle
        T = self.half_width
        # The end of the arc closer to omega on the circle (cos has one max per turn).
        best_end = xp.where(xp.cos(-T - omega) >= xp.cos(T - omega), -T, T)
        return xp.where(xp.abs(omega) <= T, omega, best_end) / T

    def lipschitz_bound(self, w, x=None, xp=np):
        return self.amplitudes(w, x, xp).max(axis=-1) * self.half_width ** 2

    def pl_constant(self, w, x=None, xp=np):
        far = self.half_width + xp.abs(self.arc_angles(w, xp))                # (m,)
        per_dim = 0.5 * self.amplitudes(w, x, xp) * self.half_width ** 2 * (1 + xp.cos(far))
        return xp.where(xp.all(far < math.pi), per_dim.min(axis=-1), 0.0)

    def sign_condition(self, w) -> np.ndarray:
        """Theta + |delta_i| < pi per dimension (m,): where ``pl_constant`` makes its claim."""
        return self.half_width + np.abs(self.arc_angles(w)) < math.pi


def make(rng: np.random.Generator, params: dict) -> LinearMDP:
    S, d, m, H = (params[k] for k in ("n_states", "feature_dim", "action_dim", "horizon"))
    if 3 * m + 1 > d:
        raise InvalidMDPError(f"{NAME}: action_dim must be an integer in [1, {(d - 1) // 3}] "
                              f"(3 action_dim + 1 <= feature_dim = {d}), got {m}")
    margin, rho = params["reward_margin"], params["transition_sensitivity"]
    state, b, g, c = layout(d, m)
    r = params["arc_radius"] / math.sqrt(6.0)
    centre, u1, u2 = np.zeros((m, d)), np.zeros((m, d)), np.zeros((m, d))
    rows = np.arange(m)
    centre[rows, b] = centre[rows, g] = centre[rows, c] = 1.0 / 3.0
    u1[rows, g], u1[rows, b], u1[rows, c] = 2 * r / math.sqrt(6), -r / math.sqrt(6), -r / math.sqrt(6)
    u2[rows, c], u2[rows, b] = r / math.sqrt(2), -r / math.sqrt(2)
    sigma = np.zeros((S, d))
    sigma[:, state] = rng.dirichlet(np.ones(len(state)), size=S)
    s = rng.uniform(0.0, params["state_weight_max"], size=S)

    good_bad = margin_theta(rng, H, m, margin)                                # (H, 2m)
    theta = rng.uniform(0.0, (1 - margin) / 2, size=(H, d))                   # b, c, state
    theta[:, g], theta[:, b] = good_bad[:, :m], good_bad[:, m:]
    nu = rng.dirichlet(np.full(S, 0.5), size=H)                               # (H, S)
    xi = rng.dirichlet(np.full(S, 0.5), size=(H, d))                          # (H, d, S)
    mu = (1 - rho) * nu[:, None, :] + rho * xi
    turn = np.full(m, -params["optimum_offset"] * params["arc_half_width"])
    features = ArcFeatures(s[:, None] * sigma, 1.0 - s, centre, u1, u2, params["arc_half_width"],
                           turn)
    return LinearMDP(NAME, params, theta, mu, 0, features)


def extras(mdp: LinearMDP, plan) -> list[tuple[str, str]]:
    """Summary rows: the PL certificate of the optimal Q's, where their maximisers lie, and
    that one action is optimal in every state."""
    fm: ArcFeatures = mdp.feature_map
    signs = np.stack([fm.sign_condition(w) for w in plan.Q_weights])
    mus = np.stack([fm.pl_constant(w) for w in plan.Q_weights])
    Ls = np.stack([fm.lipschitz_bound(w) for w in plan.Q_weights])
    interior = np.mean(np.abs(plan.actions) < 1 - 1e-9)
    verdict = "PL certified for every Q*_h" if signs.all() and mus.min() > 0 else "PL FAILS for some Q*_h"
    return [("sign condition Theta + |delta| < pi", f"{verdict}"),
            ("analytic mu, L over (h, x)", f"min mu = {mus.min():.4g}, max L = {Ls.max():.4g}, "
                                           f"max L/mu = {(Ls / np.maximum(mus, 1e-300)).max():.3g}"),
            ("maximiser coordinates inside the box", f"{100 * interior:.0f}%"),
            ("max spread of a*_h over states", f"{float(np.ptp(plan.actions, axis=1).max()):.2e}")]

"""Family ``pl-rotated``: the arcs of ``pl-curved`` turned by a different angle in every state,
and transitions that the action moves between rich and poor next states. PL, and RL.

Why this family. ``pl-curved`` is a bandit in disguise when used as a test bed: its argmax is
the same in every state (the state part of phi does not interact with the action), and the
action moves only a few per cent of the transition mass, so the myopic policy is optimal and
one action per step (even one action overall) is nearly so. An instance that tests an RL
regret theorem needs (DESIGN.md, "Theory side"): an optimum that depends on the state, a
myopic policy that loses because what an action earns now disagrees with what the state it
leads to is worth, and no fixed action near optimal, while the data from one state still
inform every other (a linear MDP with d much smaller than S m). This family has all three by
construction; ``synthetic_mdps.hardness`` measures them exactly on each instance.

Construction. Coordinates as in ``pl-curved``: ``d_s = d - 3m >= 2`` state coordinates and a
triple (b_i, g_i, c_i) per action dimension, with the orthonormal in-face directions
u1 = (2 e_g - e_b - e_c)/sqrt(6), u2 = (e_c - e_b)/sqrt(2), already times the radius
r = ``arc_radius``/sqrt(6). In state x, action dimension i moves along

    arc_i(x, a_i) = (e_b + e_g + e_c)/3 + r (cos(Theta a_i + c_{x,i}) u1 + sin(Theta a_i + c_{x,i}) u2),

    psi(x, a) = (1/m) sum_i arc_i(x, a_i),      phi(x, a) = s_x sigma(x) + (1 - s_x) psi(x, a).

Every arc is an arc of the circle inscribed in its face, so phi is on the simplex, C^infinity
in a, and ||phi(x, a)|| depends on x only (``pl-curved``'s no-free-information property, state
by state). The states:

* state 0 is the start: s_0 = s_max and sigma(0) = e_0 (state coordinate 0), whose next-state
  law is uniform over the rich states, so an episode begins in a random rich state;
* states 1 .. floor(S/2) are *rich*: s_x ~ U[0, 0.1 s_max], most of their features (and
  rewards) come from the arcs;
* the others are *poor*: s_x ~ U[0.9 s_max, s_max] (``state_weight_max``), sigma(x) ~
  Dirichlet(1) over state coordinates 1 .. d_s - 1, whose next-state law is the poor states':
  a poor state mostly stays poor.

The turns: c_{x,i} = -Theta o_{x,i}, so in state x the direction of g_i sits at a_i = o_{x,i};
within the rich and within the poor states the o_{x,i} are stratified over [-o_max, o_max]
(``state_rotation``; one draw per stratum, in a random order), so the optimum spreads over
the states of either group and its sign is balanced over them (o = 0 at the start state).

Rewards pull one way, the future the other. For each action dimension a fair coin (one per
dimension and instance) names one of b_i, c_i the *lean* coordinate l_i and the other the *far*
coordinate f_i. theta_h: g ~ U[0.8, 1], l ~ ``reward_lean`` + U[-0.05, 0.05], f and the state
coordinates ~ U[0, 0.05]: the immediate reward is largest a little toward l. Transitions:
mu[h, j] = (1 - rho) nu[h] + rho xi[j], nu[h] ~ Dirichlet(1), rho = ``transition_sensitivity``;
with xi_rich (xi_poor) the law that puts tau = ``transition_tilt`` on the rich (poor) states
and 1 - tau on the others, uniformly within each group: xi[g] = xi_rich, xi[l] = xi_poor,
xi[f] = share xi_rich + (1 - share) xi_poor (``far_rich_share``), and the poor states' state
coordinates xi_poor. So leaning toward l earns more now and leads to poor states; the angle of
w*_h = theta_h + mu_h V*_{h+1} turns from the reward's (toward l) at the last step toward f as
the remaining horizon, and the gap between rich and poor next states, grows, and the myopic
policy, which always leans to l, loses at every step but the last. The coin balances the
direction of the lean over instances. Every mu[h, j] is a distribution (a valid linear MDP).

What bounds the hardness. PL needs Theta + |omega*_{h,i} - c_{x,i}| < pi at every (h, x)
(below), i.e. about Theta (1 + o_max) + max_h |omega*_h| < pi, and every loss of a policy
that ignores the state or the future is a fraction of the arcs' amplitude, which on the
inscribed circle equals the arcs' mean reward (a coordinate of the circle ranges over
[0, 2/3]). The defaults (Theta = 1.45, o_max = 0.75, |omega*| <= 0.6 on the test bed's
instances) spend that budget; ``synthetic_mdps.hardness`` reports what each instance gets.

Q and its maximisation. With p1_i = w.u1_i, p2_i = w.u2_i (r-scaled), omega_i = atan2(p2_i, p1_i)
and R_i = ||(p1_i, p2_i)||, Q(x, a) = const(x) + sum_i rho_i(x) cos(Theta a_i + c_{x,i} - omega_i)
with rho_i(x) = (1 - s_x) R_i / m: separable per dimension, a cosine of the angle. With
delta_i(x) = omega_i - c_{x,i} wrapped to (-pi, pi], the box maximiser of dimension i in state x
is delta_i(x)/Theta when |delta_i(x)| <= Theta, else the end of the arc closer to delta_i(x) on
the circle: closed form, exact up to rounding, and now different in every state.

Constants (``pl-curved``'s argument, state by state). |d^2 q_i/d a_i^2| <= rho_i(x) Theta^2, so
L(x) = max_i rho_i(x) Theta^2 for any w. PL: per dimension, with D the angle to omega_i,
1/2 (q_i')^2 = 1/2 rho_i^2 Theta^2 sin^2 D >= 1/2 rho_i Theta^2 (1 + cos D) (q_i* - q_i), where
q_i* is the maximum over the whole circle (at least the maximum over the arc); the farthest
point of the arc from delta_i(x) is at angle Theta + |delta_i(x)|, so summing the separable
terms, in state x

    mu(x) = min_i 1/2 rho_i(x) Theta^2 (1 + cos(Theta + |delta_i(x)|))   when Theta + |delta_i(x)| < pi,

and ``pl_constant`` returns 0 (no claim) in a state where some dimension breaks the sign
condition (omega_i + pi on the arc: a stationary minimum there breaks PL). ``extras`` reports
the certificate of every Q*_h at every state; the test bed's instances are tested to satisfy
it at every (h, x).
"""

from __future__ import annotations

import math

import numpy as np

from ..core import ActionMaximum, InvalidMDPError, LinearMDP, Param, rounding_error, size_params
from .pl_curved import ArcFeatures, layout, wrap_angle

NAME = "pl-rotated"
PARAMS: dict[str, Param] = {
    **size_params(states=(5, 100_000, 11), dim=(5, 512, 5), horizon=(1, 1000, 5)),
    "action_dim": Param(lambda p: (p["feature_dim"] - 2) // 3, 1, 170,
                        "action dimension m; A = [-1, 1]^m; needs 3m + 2 <= d "
                        "(default floor((d - 2)/3))", integer=True),
    "arc_half_width": Param(1.45, 0.05, math.pi / 2, "Theta: half-width (radians) of each arc"),
    "arc_radius": Param(1.0, 0.05, 1.0, "arc radius as a fraction of the inscribed 1/sqrt(6)"),
    "state_rotation": Param(0.75, 0.0, 1.0, "o_max: in state x the g direction sits at "
                            "a_i = o_{x,i} ~ U[-o_max, o_max]", high_open=True),
    "state_weight_max": Param(0.95, 0.0, 0.95, "s_max: phi puts weight s_x ~ U[0, s_max] on the "
                              "state part (rich states small, poor states large)"),
    "reward_lean": Param(0.4, 0.1, 0.7, "theta of the lean coordinate (+- 0.05): how far the "
                         "immediate reward pulls toward it"),
    "transition_sensitivity": Param(1.0, 0.0, 1.0, "rho: the fraction of transition mass "
                                    "the features steer (mu = (1 - rho) nu + rho xi)"),
    "far_rich_share": Param(0.9, 0.0, 1.0, "xi[far] = share xi_rich + (1 - share) xi_poor"),
    "transition_tilt": Param(1.0, 0.5, 1.0, "tau: the mass xi[far] puts on the rich states "
                             "and xi[lean] and the state coordinates' xi on the poor ones"),
}


class RotatedArcFeatures(ArcFeatures):
    """``phi = s_x sigma(x) + (1 - s_x)/m sum_i arc_i(x, a_i)``; see the module docstring.

    As ``ArcFeatures``, with ``arc_turn`` (S, m): the angle c_{x,i} of arc i's middle in state x.
    The argmax, the angle delta and the PL certificate are per state: (S, m) or (S,).
    """

    claims_pl = True

    def turn_at(self, x, xp=np):
        """c_{x,i}: (..., m) at states ``x`` (..., )."""
        return xp.asarray(self.arc_turn)[x]

    def arc_angles(self, w, x=None, xp=np):
        """delta_i(x) = omega_i - c_{x,i} wrapped to [-pi, pi]: (S, m), or (..., m) at ``x``."""
        omega, _ = self.angles(w, xp)
        return wrap_angle(omega - self.turn_at(self._states(x, xp), xp), xp)

    def maximize_actions(self, w, xp=np):
        """The closed-form argmax (S, m), one row per state, array-generic (runs inside an
        agent's compiled program, ``LinearEnv.maximize``)."""
        delta = self.arc_angles(w, xp=xp)
        T = self.half_width
        best_end = xp.where(xp.cos(-T - delta) >= xp.cos(T - delta), -T, T)
        return xp.where(xp.abs(delta) <= T, delta, best_end) / T

    def maximize(self, w, states=None):
        states = np.arange(self.n_states) if states is None else np.asarray(states)
        actions = self.maximize_actions(w)[states]
        values = self.q_value(states, actions, w)
        return ActionMaximum(actions, values, rounding_error(values, np.abs(w).max()))

    def pl_constant(self, w, x=None, xp=np):
        far = self.half_width + xp.abs(self.arc_angles(w, x, xp))               # (S, m)
        per_dim = 0.5 * self.amplitudes(w, x, xp) * self.half_width ** 2 * (1 + xp.cos(far))
        return xp.where(xp.all(far < math.pi, axis=-1), per_dim.min(axis=-1), 0.0)

    def sign_condition(self, w) -> np.ndarray:
        """Theta + |delta_i(x)| < pi, (S, m): where ``pl_constant`` makes its claim."""
        return self.half_width + np.abs(self.arc_angles(w)) < math.pi


def rich_and_poor_states(rng: np.random.Generator, S: int, d: int, state: np.ndarray,
                         s_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The state layout of this family (and of ``far-trap``): state 0 is the start, with all
    its state part on state coordinate 0; states 1 .. S/2 are rich (s_x ~ U[0, 0.1 s_max]),
    the others poor (s_x ~ U[0.9 s_max, s_max]), each with a Dirichlet(1) state part over the
    other state coordinates ``state[1:]``. Returns sigma (S, d), s (S,), rich (S,) bool,
    poor (S,) bool."""
    sigma = np.zeros((S, d))
    sigma[0, state[0]] = 1.0
    sigma[1:, state[1:]] = rng.dirichlet(np.ones(len(state) - 1), size=S - 1)
    rich = (np.arange(S) >= 1) & (np.arange(S) <= S // 2)
    poor = np.arange(S) > S // 2
    s = np.where(rich, rng.uniform(0.0, 0.1 * s_max, size=S), rng.uniform(0.9 * s_max, s_max, size=S))
    s[0] = s_max
    return sigma, s, rich, poor


def group_laws(rich: np.ndarray, poor: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """The next-state laws (S,) that put mass tau on the rich (poor) states and 1 - tau on the
    others, uniformly within each group (0 on the start state)."""
    to_rich = np.where(rich, tau / rich.sum(), np.where(poor, (1 - tau) / poor.sum(), 0.0))
    to_poor = np.where(rich, (1 - tau) / rich.sum(), np.where(poor, tau / poor.sum(), 0.0))
    return to_rich, to_poor


def _tilted(z: np.ndarray, kappa: float) -> np.ndarray:
    """The distribution over states proportional to exp(kappa z): (S,)."""
    p = np.exp(kappa * (z - z.max()))
    return p / p.sum()


def make(rng: np.random.Generator, params: dict) -> LinearMDP:
    S, d, m, H = (params[k] for k in ("n_states", "feature_dim", "action_dim", "horizon"))
    if 3 * m + 2 > d:
        raise InvalidMDPError(f"{NAME}: action_dim must be an integer in [1, {(d - 2) // 3}] "
                              f"(3 action_dim + 2 <= feature_dim = {d}), got {m}")
    T, rho = params["arc_half_width"], params["transition_sensitivity"]
    state, b, g, c = layout(d, m)
    r = params["arc_radius"] / math.sqrt(6.0)
    rows = np.arange(m)
    centre, u1, u2 = np.zeros((m, d)), np.zeros((m, d)), np.zeros((m, d))
    centre[rows, b] = centre[rows, g] = centre[rows, c] = 1.0 / 3.0
    u1[rows, g], u1[rows, b], u1[rows, c] = 2 * r / math.sqrt(6), -r / math.sqrt(6), -r / math.sqrt(6)
    u2[rows, c], u2[rows, b] = r / math.sqrt(2), -r / math.sqrt(2)

    # State 0 is the start: all its features on state coordinate 0 (s_0 = s_max), whose xi
    # is uniform over the rich states, so an episode starts at a random rich state. States
    # 1 .. S/2 are rich (small s_x), the others poor; every non-start state's state part is on
    # the other state coordinates, whose xi leads to the poor states. In each group the turns
    # are stratified over [-o_max, o_max] in a random order, so the optimum spreads over the
    # states of either group and its sign is balanced over them.
    sigma, s, rich, poor = rich_and_poor_states(rng, S, d, state, params["state_weight_max"])
    offsets = np.zeros((S, m))
    for group in (rich, poor):
        n = int(group.sum())
        strata = (np.arange(n)[:, None] + rng.random((n, m))) / n             # (n, m) in [0, 1)
        offsets[group] = params["state_rotation"] * (2 * strata[rng.permutation(n)] - 1)
    turn = -T * offsets
    lean_is_b = rng.random(m) < 0.5
    lean, far = np.where(lean_is_b, b, c), np.where(lean_is_b, c, b)

    theta = rng.uniform(0.0, 0.05, size=(H, d))                               # far, state
    theta[:, g] = rng.uniform(0.8, 1.0, size=(H, m))
    theta[:, lean] = params["reward_lean"] + rng.uniform(-0.05, 0.05, size=(H, m))

    tau = params["transition_tilt"]
    to_rich, to_poor = group_laws(rich, poor, tau)
    xi = np.empty((d, S))
    xi[far] = params["far_rich_share"] * to_rich + (1 - params["far_rich_share"]) * to_poor
    xi[g], xi[lean], xi[state] = to_rich, to_poor, to_poor
    xi[state[0]] = rich / rich.sum()
    nu = rng.dirichlet(np.ones(S), size=H)                                    # (H, S)
    mu = (1 - rho) * nu[:, None, :] + rho * xi[None, :, :]
    features = RotatedArcFeatures(s[:, None] * sigma, 1.0 - s, centre, u1, u2, T, turn)
    return LinearMDP(NAME, params, theta, mu, 0, features)


def extras(mdp: LinearMDP, plan) -> list[tuple[str, str]]:
    """Summary rows: the PL certificate of every Q*_h at every state (the spread of the optimum
    over states is a row of ``synthetic_mdps.hardness``)."""
    fm: RotatedArcFeatures = mdp.feature_map
    signs = np.stack([fm.sign_condition(w) for w in plan.Q_weights])
    mus = np.stack([fm.pl_constant(w) for w in plan.Q_weights])
    Ls = np.stack([fm.lipschitz_bound(w) for w in plan.Q_weights])
    verdict = ("PL certified for every Q*_h at every state" if signs.all() and mus.min() > 0
               else "PL FAILS for some (h, x)")
    return [("sign condition Theta + |delta| < pi", verdict),
            ("analytic mu, L over (h, x)", f"min mu = {mus.min():.4g}, max L = {Ls.max():.4g}, "
                                           f"max L/mu = {(Ls / np.maximum(mus, 1e-300)).max():.3g}")]

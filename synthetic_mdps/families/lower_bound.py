"""Family ``lower-bound``: a hypercube lower-bound instance scaled for a budget of K episodes.

What it is for. One fixed instance cannot show how regret depends on d and H in the worst
case: its constants are what they are. The lower-bound constructions of linear bandits and
linear MDPs instead pick the unknown parameter from a finite set, with a gap that shrinks with
the budget so that K episodes are just enough to half-learn it; averaged over the set, every
learner then pays regret of the bound's order (Lattimore & Szepesvari, *Bandit Algorithms*,
Thm 24.1: the hypercube [-1, 1]^d, parameter in {-Delta, Delta}^d with Delta ~ 1/sqrt(n);
Zhou, Gu & Szepesvari 2021, "Nearly minimax optimal reinforcement learning for linear mixture
MDPs": the H-step version, a waiting state that reaches an absorbing rewarding state with a
probability linear in the unknown parameter, giving Omega(d H sqrt(T))). This family is that construction
written as a linear MDP of this package; ``budget_episodes`` is the K it is scaled for, and
``mdp_seed`` draws the unknown signs, so averaging over instances is averaging over the set.

Construction. States: 0 = "waiting" (the start), 1 = "goal" (absorbing); S = 2. Features:
d = 2m + 1, one pair of coordinates (2i, 2i + 1) per action dimension i and a last one, G:

    phi(0, a) = sum_i [(1 + a_i) e_{2i} + (1 - a_i) e_{2i+1}] / (2m),     phi(1, a) = e_G,

on the simplex and affine in a. Rewards: theta_h = e_G (1 per step in the goal, 0 while
waiting). Transitions: mu[h, G] = delta_goal, and for the pair of dimension i at step h

    mu[h, 2i](goal) = delta + sigma_{h,i} m Delta,    mu[h, 2i+1](goal) = delta - sigma_{h,i} m Delta

(the rest of each row on "waiting"), so from the waiting state

    P_h(goal | 0, a) = delta + Delta sum_i sigma_{h,i} a_i,

with the unknown signs sigma in {-1, +1}^{H x m} drawn uniformly by the instance seed,
delta = ``base_probability`` (default 1/H, so an episode waits about H steps: Zhou et al.'s
choice) and the per-sign gap

    Delta = c sqrt(delta / K)            (c = ``gap_scale``, K = ``budget_episodes``).

Every mu row is a distribution as long as m Delta <= delta; the family asks for
m Delta <= delta / 2 (so K >= 4 c^2 m^2 / delta, refused otherwise), which keeps every P(goal)
within [delta/2, 3 delta/2] and the information bound below finite. About the "sqrt(d / K)" of
the unit-ball construction: that is the gap per coordinate when ||a|| <= 1 spreads an action
over d coordinates; here the box lets every sign act at full strength (the hypercube of
Thm 24.1), and the simplex normalisation shows up instead as the feature-space gap
mu[h,2i] - mu[h,2i+1] = 2 m Delta, i.e. of order d / sqrt(K). The information per sign is the
same: the quantity that does not depend on d, H or K is c.

Exact planning. Q_h(0, a) = const + sum_i a_i (w_{2i} - w_{2i+1}) / (2m) is affine in a, so
its maximiser over the box is the vertex a_i = sign(w_{2i} - w_{2i+1}) (0 where the two are
equal: every a_i is then optimal), and Q_h(1, .) is constant (maximiser: the centre). Closed
form for every w, error float64 rounding only. For w*_h the maximiser is a = sigma_h at every
h < H (the goal is worth more than waiting), with P(goal) = delta + m Delta =: p*.

Constants. The Hessian of a -> phi^T w is 0, so L = 0 (the gradient is constant; an ascent
step of 1/L = inf, which the agents floor to 1e10, reaches the certified vertex in one step).
The family makes no PL claim: an affine Q does satisfy 1/2 ||grad Q||^2 >= mu (Q* - Q) with
mu = ||g||^2 / (4 ||g||_1) (Q* - Q <= 2 ||g||_1 on the box), but L/mu = 0 leaves Prop. C.3's
t* undefined, so theory mode is refused here (tuned mode with any ascent_steps >= 1 is exact).

Why the lower bound carries over (the argument of Thm 24.1 and of Zhou et al., for this
package's protocol: before episode k the learner commits to a Markov policy pi_k, a function
of the past episodes and its own randomness). Let G_h = V*_{h+1}(goal) - V*_{h+1}(0) >= 0.
By the performance-difference lemma, exactly,

    regret_k = sum_h P^{pi_k}(x_h = 0) Delta G_h sum_i (1 - sigma_{h,i} a_{h,i}),   a = pi_k(h, 0),

additive over signs; P^{pi}(x_h = 0) >= q_h = (1 - delta - m Delta)^h for every policy and
1 - sigma a >= 1{sigma a <= 0}. Pair sigma with the sigma' that flips sign (h, i): the laws of
the first k - 1 episodes differ only in the transitions out of (h, 0), so their KL divergence is
at most (k - 1) eps with eps = (2 Delta)^2 / v, v = min p (1 - p) over p in
[delta - m Delta, delta + m Delta] (the chi-square bound on Bernoulli KL). Bretagnolle-Huber
gives P_sigma(sign (h, i) wrong) + P_sigma'(sign (h, i) wrong) >= exp(-(k - 1) eps) / 2, so
averaged over uniform sigma, for ANY learner,

    E_sigma[Regret_K] >= (1/4) sum_{k<K} exp(-k eps) * m Delta * sum_h q_h G_h    (``regret_bounds``).

With delta = 1/H: K eps ~ 4 c^2 (a constant: K episodes give each sign about 4 c^2 nats),
m Delta = c m / sqrt(H K) and sum_h q_h G_h ~ (1 - 2/e) H^2, so the bound is of order
c exp(-4 c^2) m H^{3/2} sqrt(K) = Omega(d H sqrt(T)) with T = K H: exponents d 1, H 1.5 and
K 0.5 at the budget K; c = 1/(2 sqrt 2) makes its constant largest. (H^{3/2} needs
delta ~ 1/H, the default: with delta fixed, an episode is over after about 1/delta steps.)

The gap scale c trades the bound's constant against headroom. At c <= 1/2 the bound is within
a small factor of what every policy pays; at larger c each sign is learnable (4 c^2 nats over
the budget), the certified constant vanishes like exp(-4 c^2), but the family stays scale-free:
a learner that resolves each sign in the O(delta / Delta^2) visits it needs pays about
sqrt(delta K) G_h / c per sign, i.e. again m H^{3/2} sqrt(K), now with a constant of order 1/c
against the non-learner's c. So c > 1 is what lets a study see learners apart; c is held fixed
across the d, H and K of one study.

Where it does not carry over, plainly:
* The same scaling bounds every policy from above: the worst one (a = -sigma) loses exactly
  2 m Delta sum_h (1 - delta + m Delta)^h G_h per episode, and the always-centre policy
  (a = 0, and uniformly random actions, whose expected P is the same: P is affine in a) exactly
  m Delta sum_h (1 - delta)^h G_h, both of the same order m H^{3/2} / sqrt(K). So on this family
  NO learner's regret at the budget can grow faster than d^1 H^{1.5} asymptotically: a learner
  that is only as good as its d^{3/2} H^{3/2} sqrt(T) bound (Theorem C.10) would show it as a
  ratio regret / centre-regret that rises with d until it saturates at the non-learner's (1);
  over a finite grid that shows up as a d-exponent above the centre's, bounded by how far the
  ratio can rise (from its value at the smallest d up to 2, the worst policy's).
  Read the d- and H-exponents of a study on this family next to those of the closed-form
  centre regret (``regret_bounds``), not against d^{3/2}: an exponent of regret / centre
  regret near 0 is the lower bound's rate; a positive one is worse dependence.
* The regret scales with m = (d - 1)/2, not d: fit against m (or normalise by the closed
  forms), since (d - 1) over d in [5, 33] has log-log slope 1.10, not 1.
* The lower bound is Bayesian (averaged over sigma) and at the budget K: run for fewer
  episodes than K and the instance is easier than the bound describes (the per-sign
  information is (k/K) 4 c^2), run for more and a learner eventually learns every sign.
* sigma varies with h (a separate m-dimensional unknown per step, as mu_h is in a linear
  MDP), which is what gives H^{3/2} at fixed K. With one sign vector shared by all steps, a
  learner that pooled the steps would see each sign about H times per episode, the gap for a
  constant information would be c sqrt(delta / (K H)), and the bound of order m H sqrt(K).
  Rewards carry no information (they depend on the state only): all the noise is in the goal
  transitions, sd sqrt(delta (1 - delta)) per visit.

Measured (a sizing run, not a study: ``benchmarks/lower_bound_regret.py --learners
--instances 4 --seeds 4``, c = 2, H = 5 for d in {5, 7, 9, 11}, d = 5 for H in {3, 5, 10, 20},
K = 2000 and 8000). Algorithm 3 (tuned, beta = 1, one ascent step) ends at 0.44-0.58 of the
exact centre regret for d = 5..11 and 0.41-0.75 for H = 3..20 (rising with H); eps-greedy at
0.55-0.74. Fitted exponents: Algorithm 3 m 1.16 / 1.19 and H 1.76 / 1.76 (K = 2000 / 8000)
against the centre regret's m 0.93 / 0.96 and H 1.46 / 1.49. The inverse temperature matters:
at beta = 10 (tuned mode's default) Algorithm 3 ends near the centre regret (0.82-0.94 at
c = 1), and at beta = 1e3 it locks into the first vertices it tries and does worse (1.0-1.1).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..core import ActionMaximum, FeatureMap, InvalidMDPError, LinearMDP, Param, rounding_error
from ..planning import optimal_values, policy_values

NAME = "lower-bound"
WAIT, GOAL = 0, 1
BUDGET_MAX = 10 ** 9
PARAMS: dict[str, Param] = {
    "n_states": Param(2, 2, 2, "fixed: state 0 waits, state 1 is the absorbing goal", integer=True),
    "feature_dim": Param(9, 3, 511, "feature dimension d = 2 m + 1 (odd)", integer=True),
    "action_dim": Param(lambda p: (p["feature_dim"] - 1) // 2, 1, 255,
                        "fixed: m = (feature_dim - 1)/2, one unknown sign per dimension and step",
                        integer=True),
    "horizon": Param(10, 2, 1000, "horizon H", integer=True),
    "budget_episodes": Param(None, 1, BUDGET_MAX,
                             "the budget K the instance is scaled for, at least 4 c^2 m^2 / delta",
                             integer=True),
    "gap_scale": Param(1.0, 0.01, 10.0, "c: per-sign gap Delta = c sqrt(delta / K) of P(goal)"),
    "base_probability": Param(lambda p: 1.0 / p["horizon"], 1e-3, 0.5,
                              "delta: P(goal) from the waiting state at the box centre "
                              "(default 1/H)"),
}
FIXED = "n_states = 2; feature_dim odd; action_dim = (feature_dim - 1)/2"


def per_sign_gap(params: dict) -> float:
    """Delta = c sqrt(delta / K): how much one action coordinate's sign moves P(goal)."""
    return params["gap_scale"] * math.sqrt(params["base_probability"] / params["budget_episodes"])


def smallest_budget(gap_scale: float, action_dim: int, base_probability: float) -> int:
    """The smallest K with m Delta <= delta / 2, i.e. K >= 4 c^2 m^2 / delta."""
    return max(1, math.ceil(4.0 * gap_scale ** 2 * action_dim ** 2 / base_probability - 1e-9))


class HypercubeFeatures(FeatureMap):
    """``phi(0, a) = sum_i [(1 + a_i) e_2i + (1 - a_i) e_2i+1] / 2m``, ``phi(1, a) = e_G``.

    No array attributes: every instance of one (d, H) has the same feature map, so one
    compiled program serves them all (the signs live in mu).
    """

    n_states = 2

    def __init__(self, action_dim: int):
        self.action_dim = int(action_dim)
        self.feature_dim = 2 * self.action_dim + 1

    def features(self, x, a, xp=np):
        m = self.action_dim
        pair = xp.stack([1.0 + a, 1.0 - a], axis=-1) / (2.0 * m)            # (..., m, 2)
        waiting = xp.concatenate([pair.reshape(pair.shape[:-2] + (2 * m,)),
                                  xp.zeros(pair.shape[:-2] + (1,))], axis=-1)
        goal = (xp.arange(self.feature_dim) == self.feature_dim - 1) * 1.0         # e_G
        return xp.where((xp.asarray(x) == WAIT)[..., None], waiting, goal)

    def jacobian(self, x, a):
        m = self.action_dim
        J = np.zeros(np.shape(a)[:-1] + (self.feature_dim, m))
        i = np.arange(m)
        J[..., 2 * i, i] = 1.0 / (2 * m)
        J[..., 2 * i + 1, i] = -1.0 / (2 * m)
        return np.where((np.asarray(x) == WAIT)[..., None, None], J, 0.0)

    def slopes(self, w) -> np.ndarray:
        """(w_2i - w_2i+1) (m,): the sign of each says which vertex maximises Q(0, .)."""
        w = np.asarray(w)
        return w[0:-1:2] - w[1::2]

    def maximize_actions(self, w, xp=np):
        """The closed-form argmax (S, m), array-generic so that it runs inside an agent's
        compiled program (``LinearEnv.maximize``): the vertex sign(w_2i - w_2i+1) while
        waiting (0 where the two are equal), the centre in the goal (Q is constant there)."""
        w = xp.asarray(w)
        vertex = xp.sign(w[0:-1:2] - w[1::2])
        return xp.stack([vertex, xp.zeros_like(vertex)])

    def maximize(self, w, states=None):
        states = np.arange(self.n_states) if states is None else np.asarray(states)
        actions = self.maximize_actions(w)[states]
        values = self.q_value(states, actions, w)
        return ActionMaximum(actions, values, rounding_error(values, np.abs(w).max()))

    def lipschitz_bound(self, w, x=None, xp=np):
        del w                       # affine in a for every w: the Hessian is 0
        return xp.zeros(xp.shape(self._states(x, xp)))


def make(rng: np.random.Generator, params: dict) -> LinearMDP:
    d, m, H = params["feature_dim"], params["action_dim"], params["horizon"]
    if d % 2 == 0:
        raise InvalidMDPError(f"{NAME}: feature_dim must be an odd integer in [3, 511] "
                              f"(d = 2 action_dim + 1), got {d}")
    if m != (d - 1) // 2:
        raise InvalidMDPError(f"{NAME}: action_dim is fixed to (feature_dim - 1)/2 = "
                              f"{(d - 1) // 2}, got {m}")
    c, delta, K = params["gap_scale"], params["base_probability"], params["budget_episodes"]
    K_min = smallest_budget(c, m, delta)
    if K < K_min:
        raise InvalidMDPError(
            f"{NAME}: budget_episodes must be an integer in [{K_min}, {BUDGET_MAX}] for "
            f"gap_scale={c:g}, action_dim={m}, base_probability={delta:g} (the shift "
            f"m Delta = gap_scale m sqrt(base_probability / K) of P(goal) must be <= "
            f"base_probability / 2), got {K}")
    sigma = rng.choice([-1.0, 1.0], size=(H, m))
    shift = m * per_sign_gap(params)                                           # m Delta
    to_goal = np.empty((H, d))
    to_goal[:, 0:-1:2] = delta + sigma * shift
    to_goal[:, 1:-1:2] = delta - sigma * shift
    to_goal[:, -1] = 1.0
    mu = np.stack([1.0 - to_goal, to_goal], axis=-1)                          # (H, d, 2)
    mu[:, -1, WAIT] = 0.0                                                     # exactly
    theta = np.zeros((H, d))
    theta[:, -1] = 1.0
    return LinearMDP(NAME, params, theta, mu, WAIT, HypercubeFeatures(m))


def signs(mdp: LinearMDP) -> np.ndarray:
    """The instance's unknown signs sigma (H, m), read back from mu."""
    to_goal = mdp.mu[:, :, GOAL]
    return np.sign(to_goal[:, 0:-1:2] - to_goal[:, 1:-1:2])


class RegretBounds(NamedTuple):
    """Exact regrets of simple policies and the lower bound, over the budget K.

    lower: (1/4) sum_{k<K} exp(-k eps) m Delta sum_h q_h G_h, a lower bound on the regret of
        ANY learner averaged over the signs (module docstring).
    centre: K times the exact per-episode regret of a = 0 (and of uniformly random actions,
        in expectation); worst: K times that of a = -sigma (the largest of any policy).
    per_sign_gap: Delta; information: K eps, the bound on the KL divergence per sign.
    scale: m H^{3/2} sqrt(K), the lower bound's order (d H sqrt(T) up to d ~ 2m).
    """

    lower: float
    centre: float
    worst: float
    per_sign_gap: float
    information: float
    scale: float


def regret_bounds(mdp: LinearMDP, plan=None) -> RegretBounds:
    """The closed forms of the module docstring for ``mdp`` at its budget K."""
    p = mdp.params
    plan = optimal_values(mdp) if plan is None else plan
    K, m, H, delta = p["budget_episodes"], mdp.action_dim, mdp.horizon, p["base_probability"]
    gap = per_sign_gap(p)
    shift = m * gap
    G = plan.V[1:, GOAL] - plan.V[1:, WAIT]                                   # (H,), G_{H-1} = 0
    h = np.arange(H)
    eps = (2 * gap) ** 2 / min((delta - shift) * (1 - delta + shift),
                               (delta + shift) * (1 - delta - shift))
    episodes = 0.25 * np.exp(-eps * np.arange(K)).sum()
    lower = episodes * shift * float(((1 - delta - shift) ** h * G).sum())
    x1 = mdp.initial_state
    sigma = signs(mdp)
    centre = plan.V[0, x1] - policy_values(mdp, np.zeros((H, 2, m)))[0, x1]
    anti = np.zeros((H, 2, m))
    anti[:, WAIT] = -sigma
    worst = plan.V[0, x1] - policy_values(mdp, anti)[0, x1]
    return RegretBounds(float(lower), float(K * centre), float(K * worst), gap, K * eps,
                        m * H ** 1.5 * math.sqrt(K))


def extras(mdp: LinearMDP, plan) -> list[tuple[str, str]]:
    """Summary rows: the gap, the information per sign, and regret over the budget K."""
    b = regret_bounds(mdp, plan)
    p = mdp.params
    K_min = smallest_budget(p["gap_scale"], mdp.action_dim, p["base_probability"])
    return [("budget K, per-sign gap Delta", f"K = {p['budget_episodes']} (allowed "
                                             f"[{K_min}, {BUDGET_MAX}] here), Delta = "
                                             f"{b.per_sign_gap:.4g}"),
            ("KL per sign over K episodes", f"<= {b.information:.3g} nats"),
            ("regret over K: lower bound", f"{b.lower:.4g}  (any learner, averaged over signs)"),
            ("regret over K: centre / worst", f"{b.centre:.4g} / {b.worst:.4g}  (exact)"),
            ("over m H^1.5 sqrt(K)", f"lower {b.lower / b.scale:.4g}, centre "
                                     f"{b.centre / b.scale:.4g}, worst {b.worst / b.scale:.4g}")]

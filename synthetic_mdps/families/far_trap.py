"""Family ``far-trap``: an RL instance whose greedy step has a trap near the box centre and its
optimum far from it, so the PL inequality fails on purpose. No PL claim.

Why this family. Theorem C.10 assumes PL (Prop. C.3): gradient ascent from any start reaches
the global maximiser of a -> Q_h^k(x, a). ``pl-rotated`` satisfies it, so a study there cannot
say whether the assumption matters. Here it fails in the way that matters to an agent that
starts its ascent at the box centre or at its previous action: under the optimal weights w*_h
the action-value has a local maximum near the centre and its global maximum far from it, with
a valley between, so ascent from the centre ends at the wrong maximum.
``synthetic_mdps.hardness.ascent_trap_fraction`` measures where it does, exactly.

Construction (one action dimension, m = 1; coordinates: ``d_s = d - 3 >= 2`` state
coordinates, then N ("near"), F ("far") and V ("valley")). Each state x has four Gaussian bumps
on the action line, softmax-mixed (``SoftmaxAnchorFeatures``, bandwidth sigma): the near bump
at c_N(x) ~ U[-0.1, 0.1], the far bump at c_F(x) = side(x) U[``far_distance`` - 0.1,
``far_distance``] with the side stratified over states (balanced signs), a valley bump
halfway between them and one as far on the near bump's other side. With the state weights
s_x and state parts sigma(x) of ``pl-rotated`` (start state 0, rich states 1..S/2 with small
s_x, poor states with s_x near s_max),

    phi(x, a) = sum_j pi_j(x, a) (s_x sigma(x) + (1 - s_x) e_{role(j)}),

a convex combination of simplex points (on the simplex), C^infinity in a. Rewards:
theta_h[N] = ``reward_near`` (+- 0.05), theta_h[F] = ``reward_far`` (+- 0.05), theta_h[V]
and the state coordinates ~ U[0, 0.05]. Transitions mu = (1 - rho) nu + rho xi (rho = ``transition_sensitivity``): xi[N],
xi[V] and the state coordinates lead to the poor states, xi[F] to the rich ones (each with
mass ``transition_tilt`` on its group), xi[state 0] uniformly to the rich states. So the near
bump pays more now and leads to poor states, the far bump pays less and keeps the agent rich,
and the valleys pay nothing and lead to poor states: under w*_h the far bump is the optimum
at the early steps of rich states, the near bump a local maximum beside it, and at the last
step (no future) the near bump is the optimum.

Why PL fails (so no claim). Q(x, .) is close to the anchor value u_j on the plateau of bump j
and the gradient there is exponentially small in the distance to the cell's edge over
sigma^2, while Q*(x) - Q(x, a) on the near plateau is u_F - u_N > 0: no mu > 0 makes
1/2 |Q'|^2 >= mu (max Q - Q) hold. ``mdp check`` reports "no PL claim", and its PL test
catches a copy that claims it (``tests/test_far_trap.py``).

Certified maximisation: the softmax family's branch and bound (``SoftmaxAnchorFeatures``) on
the host, and inside an agent's program (``maximize_actions``) a grid of ``GRID`` points with
Newton polishing of the best one, whose error bound is L h^2 / 8 before polishing (h the grid
step, L the analytic gradient-Lipschitz bound): tested against the branch and bound.
"""

from __future__ import annotations

import numpy as np

from ..core import InvalidMDPError, LinearMDP, Param, size_params
from .pl_rotated import group_laws, rich_and_poor_states
from .softmax_anchors import SoftmaxAnchorFeatures

NAME = "far-trap"
PARAMS: dict[str, Param] = {
    **size_params(states=(5, 100_000, 11), dim=(5, 512, 5), horizon=(1, 1000, 5)),
    "action_dim": Param(1, 1, 1, "action dimension m (one: the trap lies on the action line)",
                        integer=True),
    "bandwidth": Param(0.1, 0.03, 0.3, "sigma: the bumps' width (smaller: flatter plateaus, "
                       "a deeper trap)"),
    "far_distance": Param(0.8, 0.4, 1.0, "how far from the centre the far bump sits: "
                          "|c_F(x)| ~ U[far_distance - 0.1, far_distance]"),
    "state_weight_max": Param(0.95, 0.0, 0.95, "s_max: phi puts weight s_x on the state part "
                              "(rich states small, poor states large)"),
    "reward_near": Param(0.5, 0.1, 0.9, "theta of the near bump's coordinate (+- 0.05): what "
                         "the trap pays now"),
    "reward_far": Param(0.3, 0.0, 0.9, "theta of the far bump's coordinate (+- 0.05): what the "
                        "optimum pays now (it also keeps the agent in the rich states)"),
    "transition_sensitivity": Param(1.0, 0.0, 1.0, "rho: the fraction of transition mass the "
                                    "features steer (mu = (1 - rho) nu + rho xi)"),
    "transition_tilt": Param(1.0, 0.5, 1.0, "tau: the mass xi[F] puts on the rich states and "
                             "xi[N], xi[V] on the poor ones"),
}

# Grid points of the in-program certified argmax (``TrapFeatures.maximize_actions``).
GRID = 2049
NEWTON_STEPS = 4


class TrapFeatures(SoftmaxAnchorFeatures):
    """``SoftmaxAnchorFeatures`` on the action line with an in-program argmax.

    ``maximize_actions(w, xp)``: (S, 1) the best of a ``GRID``-point grid of [-1, 1], polished
    by ``NEWTON_STEPS`` safeguarded Newton steps (a step is kept only where it raises Q), so
    an agent can call the certified argmax inside its compiled program
    (``LinearEnv.maximize``). Array-generic like ``features``.
    """

    claims_pl = False

    def maximize_actions(self, w, xp=np):
        S = self.n_states
        grid = xp.linspace(-1.0, 1.0, GRID)
        states = xp.arange(S)
        q = self.features(states[:, None], grid[None, :, None], xp) @ w             # (S, GRID)
        a = grid[xp.argmax(q, axis=1)]                                               # (S,)
        best = xp.max(q, axis=1)
        h = 2.0 / (GRID - 1)                                   # the grid step
        for _ in range(NEWTON_STEPS):
            g, curv = self._derivatives(states, a, w, xp)
            step = xp.where(curv < 0, -g / xp.where(curv < 0, curv, -1.0), 0.0)
            trial = xp.clip(a + xp.clip(step, -h, h), -1.0, 1.0)
            q_trial = self.features(states, trial[:, None], xp) @ w
            better = q_trial > best
            a, best = xp.where(better, trial, a), xp.where(better, q_trial, best)
        return a[:, None]

    def _derivatives(self, states, a, w, xp):
        """dQ/da and d2Q/da2 at actions a (S,) on the action line (m = 1): (S,) each."""
        pi = self.weights(states, a[:, None], xp)                                    # (S, K)
        G = xp.asarray(self.G)[states][..., 0]                                       # (S, K)
        u = xp.asarray(self.anchors)[states] @ w                                     # (S, K)
        q = (pi * u).sum(axis=1, keepdims=True)
        gbar = (pi * G).sum(axis=1, keepdims=True)
        grad = (pi * (u - q) * G).sum(axis=1)
        curv = (pi * (u - q) * (G - gbar) ** 2).sum(axis=1)
        return grad, curv


def _stratified_signs(rng: np.random.Generator, n: int) -> np.ndarray:
    """n signs, half +1 and half -1 (one more of a random one when n is odd), in random order."""
    signs = np.where(np.arange(n) < n // 2, 1.0, -1.0)
    if n % 2:
        signs[-1] = rng.choice([-1.0, 1.0])
    return signs[rng.permutation(n)]


def make(rng: np.random.Generator, params: dict) -> LinearMDP:
    S, d, m, H = (params[k] for k in ("n_states", "feature_dim", "action_dim", "horizon"))
    if d < 5:
        raise InvalidMDPError(f"{NAME}: feature_dim must be an integer >= 5 (2 state "
                              f"coordinates and the near, far and valley ones), got {d}")
    state = np.arange(d - 3)
    near, far, valley = d - 3, d - 2, d - 1
    # The state parts, as in pl-rotated: the start, rich and poor states.
    sigma, s, rich, poor = rich_and_poor_states(rng, S, d, state, params["state_weight_max"])

    # Four bumps per state on the action line: the outer valley, near, the valley between,
    # far; the far side balanced over the rich and over the poor states.
    c_near = rng.uniform(-0.1, 0.1, size=S)
    side = np.zeros(S)
    side[0] = rng.choice([-1.0, 1.0])
    for group in (rich, poor):
        side[group] = _stratified_signs(rng, int(group.sum()))
    reach = params["far_distance"]
    c_far = side * rng.uniform(reach - 0.1, reach, size=S)
    half = (c_far - c_near) / 2
    centres = np.stack([c_near - half, c_near, c_near + half, c_far], axis=1)   # (S, 4)
    roles = np.array([valley, near, valley, far])
    sig = params["bandwidth"]
    G = centres[..., None] / sig ** 2                                            # (S, 4, 1)
    b = -0.5 * centres ** 2 / sig ** 2
    anchors = (s[:, None, None] * sigma[:, None, :]
               + (1 - s)[:, None, None] * np.eye(d)[roles][None, :, :])          # (S, 4, d)

    theta = rng.uniform(0.0, 0.05, size=(H, d))
    theta[:, near] = params["reward_near"] + rng.uniform(-0.05, 0.05, size=H)
    theta[:, far] = np.clip(params["reward_far"] + rng.uniform(-0.05, 0.05, size=H), 0.0, 1.0)
    tau, rho = params["transition_tilt"], params["transition_sensitivity"]
    to_rich, to_poor = group_laws(rich, poor, tau)
    xi = np.empty((d, S))
    xi[state], xi[near], xi[valley], xi[far] = to_poor, to_poor, to_poor, to_rich
    xi[state[0]] = rich / rich.sum()
    nu = rng.dirichlet(np.ones(S), size=H)                                       # (H, S)
    mu = (1 - rho) * nu[:, None, :] + rho * xi[None, :, :]
    return LinearMDP(NAME, params, theta, mu, 0, TrapFeatures(G, b, anchors))


def extras(mdp: LinearMDP, plan) -> list[tuple[str, str]]:
    """Summary rows: where ascent from the centre under w*_h ends at a non-global maximum
    (``synthetic_mdps.hardness.ascent_trap_fraction``), and that no PL claim is made."""
    from ..hardness import ascent_trap_fraction
    trapped = ascent_trap_fraction(mdp, plan)
    return [("PL", "no PL claim (the near plateau breaks it by construction)"),
            ("ascent from the centre under w*_h ends at a non-global maximum",
             f"{100 * trapped.mean():.0f}% of (h, x); by h: "
             + ", ".join(f"{100 * f:.0f}%" for f in trapped.mean(axis=1)))]

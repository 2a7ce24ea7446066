"""Exact hardness diagnostics of an instance: what the policies that do not learn lose.

An instance can test an RL regret claim only if not learning, not exploring, ignoring the
future and ignoring the state each cost something (DESIGN.md, "Theory side"). For one
instance, ``hardness(mdp)`` gives the exact regret per episode, V*_1(x_1) - V^pi_1(x_1), and
its fraction of V*_1(x_1), of:

* ``always_centre``: a = 0 at every (h, x), where the agents start;
* ``myopic``: the certified argmax of the immediate reward r_h(x, .) at every (h, x);
* ``uniform``: actions uniform on the box, E_a phi(x, a) by Gauss-Legendre quadrature (the
  integrand is analytic, so the rule converges exponentially; ``quadrature_error`` is the
  change from half the nodes, reported, and far below every digit shown);
* ``eps_floor``: the epsilon-greedy policy that already knows w* (the certified argmax with
  probability 1 - eps, a uniform action with probability eps): the per-episode loss no
  epsilon-greedy learner can go below;
* ``best_fixed``: the best single action, the same a at every (h, x);
* ``best_per_step``: the best action per step, a_h the same at every x.

The first four are closed forms (exact up to the planner's certified ``gap_bound`` and the
quadrature error). The last two are maximisations over actions of a non-concave function; each
is reported as a certified bracket: ``regret`` is the exact regret of the best action found
(by a dense start design and L-BFGS-B), an upper bound on the optimum's loss, and ``lower`` a
certified lower bound, by the performance-difference lemma,

    V*_1 - V^pi_1 = sum_h E_{x ~ d^pi_h} [V*_h(x) - Q*_h(x, a_h)],

where for h >= 2 the state law d^pi_h is a mixture of the next-state laws P_{h-1}(.|x, a) =
sum_j phi_j(x, a) mu_{h-1, j}, so it lies in the hull of the mu_{h-1, j}; the term is linear in
the law, so it is at least min_j min_a E_{x ~ mu_{h-1, j}}[V*_h(x) - Q*_h(x, a)], a certified
maximisation (``certified_max``) of a mixture of the family's Q's. A fixed action is a
per-step policy, so the same bound holds for it.

It also gives the spread of the optimum over states (for each h the diameter of
{a*_h(x) : x}, and its smallest and largest value over h) and the fraction of positive a*
coordinates (the sign balance: near 1/2 when no direction is favoured).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from .certified_max import certified_maximize
from .core import InvalidMDPError, LinearMDP
from .planning import Plan, optimal_values, policy_values

# Gauss-Legendre nodes per action dimension for E_a phi(x, a), by m (m^nodes points per state).
QUADRATURE_NODES = {1: 64, 2: 32, 3: 16}
DEFAULT_EPSILON = 0.1


class Loss(NamedTuple):
    """What one non-learning policy loses per episode.

    regret: V*_1(x_1) - V^pi_1(x_1) of the policy (for a maximisation, of the best one found).
    fraction: regret / V*_1(x_1).
    lower: a certified lower bound on the optimum's regret (equal to ``regret`` for a closed
        form, where there is nothing to maximise).
    """

    regret: float
    fraction: float
    lower: float

    @property
    def lower_fraction(self) -> float:
        return self.lower * self.fraction / self.regret if self.regret else 0.0


class Hardness(NamedTuple):
    """The diagnostics of one instance (module docstring). Steps are 0-based.

    v_star: V*_1(x_1). gap_bound: the planner's certified |V - V*|. epsilon: of ``eps_floor``.
    spread: (H,) the diameter of {a*_h(x)} over states x at each step.
    positive_fraction: the fraction of the coordinates of a*_h(x), over (h, x, i), above 0.
    fixed_action: (m,) the best fixed action found. per_step_actions: (H, m) the best per-step
    actions found. quadrature_error: the uniform law's quadrature error estimate.
    """

    v_star: float
    gap_bound: float
    epsilon: float
    always_centre: Loss
    myopic: Loss
    uniform: Loss
    eps_floor: Loss
    best_fixed: Loss
    best_per_step: Loss
    spread: np.ndarray
    positive_fraction: float
    fixed_action: np.ndarray
    per_step_actions: np.ndarray
    quadrature_error: float
    trapped_from_centre: float = float("nan")

    LOSSES = ("always_centre", "best_fixed", "best_per_step", "myopic", "uniform", "eps_floor")

    def as_dict(self) -> dict:
        """JSON-ready: every number as a float or a list."""
        out = {"v_star": self.v_star, "gap_bound": self.gap_bound, "epsilon": self.epsilon,
               "spread_min": float(self.spread.min()), "spread_max": float(self.spread.max()),
               "spread": self.spread.tolist(), "positive_fraction": self.positive_fraction,
               "fixed_action": self.fixed_action.tolist(),
               "per_step_actions": self.per_step_actions.tolist(),
               "quadrature_error": self.quadrature_error,
               "trapped_from_centre": self.trapped_from_centre}
        for name in self.LOSSES:
            loss = getattr(self, name)
            out[name] = {"regret": loss.regret, "fraction": loss.fraction, "lower": loss.lower,
                         "lower_fraction": loss.lower_fraction}
        return out

    def rows(self) -> list[tuple[str, str]]:
        """(label, value) rows for ``lmclsvi mdp describe``."""
        def fmt(loss: Loss, bracket: bool) -> str:
            text = f"{loss.regret:.4f} per episode ({100 * loss.fraction:.2f}% of V*_1)"
            if bracket:
                text += f", certified >= {loss.lower:.4f} ({100 * loss.lower_fraction:.2f}%)"
            return text
        rows = [("regret of always-centre", fmt(self.always_centre, False)),
                ("regret of the best fixed action", fmt(self.best_fixed, True)
                 + f" at a = {np.array2string(self.fixed_action, precision=3)}"),
                ("regret of the best per-step action", fmt(self.best_per_step, True)),
                ("regret of the myopic policy", fmt(self.myopic, False)),
                ("regret of uniform actions", fmt(self.uniform, False)),
                (f"eps-greedy floor (eps = {self.epsilon:g})", fmt(self.eps_floor, False)),
                ("spread of a*_h(x) over states", f"min over h {self.spread.min():.3f}, "
                                                  f"max over h {self.spread.max():.3f}"),
                ("a* coordinates above 0", f"{100 * self.positive_fraction:.0f}%")]
        if np.isfinite(self.trapped_from_centre):
            rows.append(("ascent from the centre under w*_h ends at a non-global maximum",
                         f"{100 * self.trapped_from_centre:.0f}% of (h, x)"))
        return rows


def uniform_features(mdp: LinearMDP) -> tuple[np.ndarray, float]:
    """E_{a ~ U(box)} phi(x, a) for every state, (S, d), and the quadrature error estimate.

    Tensor Gauss-Legendre with ``QUADRATURE_NODES[m]`` nodes per dimension; the estimate is
    the largest change from half as many nodes. m > 3 is refused (the grid grows as n^m)."""
    m = mdp.action_dim
    if m not in QUADRATURE_NODES:
        raise InvalidMDPError(f"the uniform-policy diagnostic needs action_dim <= 3 (a tensor "
                              f"quadrature grid), got {m}")

    def mean_features(n: int) -> np.ndarray:
        nodes, weights = np.polynomial.legendre.leggauss(n)
        grid = np.array(np.meshgrid(*([nodes] * m), indexing="ij")).reshape(m, -1).T
        w = np.prod(np.array(np.meshgrid(*([weights] * m), indexing="ij")).reshape(m, -1),
                    axis=0) / 2.0 ** m
        S = mdp.n_states
        phi = mdp.features(np.repeat(np.arange(S), len(grid)), np.tile(grid, (S, 1)))
        return np.einsum("sgd,g->sd", phi.reshape(S, len(grid), -1), w)

    n = QUADRATURE_NODES[m]
    fine = mean_features(n)
    return fine, float(np.abs(fine - mean_features(n // 2)).max())


def mixed_policy_values(mdp: LinearMDP, actions: np.ndarray, epsilon: float,
                        phi_uniform: np.ndarray) -> np.ndarray:
    """V (H+1, S) of the policy that plays ``actions`` (H, S, m) with probability 1 - eps and a
    uniform action with probability eps: its expected features are
    (1 - eps) phi(x, pi_h(x)) + eps E_a phi(x, a), linear in the policy (exact)."""
    H, S = mdp.horizon, mdp.n_states
    V = np.zeros((H + 1, S))
    for h in range(H - 1, -1, -1):
        phi = (1 - epsilon) * mdp.features(np.arange(S), actions[h]) + epsilon * phi_uniform
        V[h] = phi @ (mdp.theta[h] + mdp.mu[h] @ V[h + 1])
    return V


def per_step_values(mdp: LinearMDP, step_actions: np.ndarray) -> np.ndarray:
    """V^pi_1(x_1) of per-step policies, vectorised: step_actions (N, H, m) -> (N,)."""
    N, H, m = step_actions.shape
    S = mdp.n_states
    v = np.zeros((N, S))
    states = np.arange(S)
    for h in range(H - 1, -1, -1):
        a = np.broadcast_to(step_actions[:, h, None, :], (N, S, m))
        phi = mdp.features(np.broadcast_to(states, (N, S)), a)                    # (N, S, d)
        v = np.einsum("nsd,nd->ns", phi, mdp.theta[h] + v @ mdp.mu[h].T)
    return v[:, mdp.initial_state]


def _start_design(m: int, n: int, seed: int = 0) -> np.ndarray:
    """About n points spread over the box [-1, 1]^m: a grid of n for m = 1, otherwise scrambled
    Sobol points, n rounded up to a power of 2 (where their balance holds)."""
    if m == 1:
        return np.linspace(-1.0, 1.0, n)[:, None]
    log2 = int(np.ceil(np.log2(n)))
    return 2.0 * qmc.Sobol(m, scramble=True, seed=seed).random_base2(log2) - 1.0


def _maximise(value, x0s: np.ndarray) -> tuple[np.ndarray, float]:
    """Maximise ``value`` (vector in the box -> float) by L-BFGS-B from each start."""
    best_x, best_v = None, -np.inf
    for x0 in x0s:
        res = minimize(lambda x: -value(x), x0, method="L-BFGS-B",
                       bounds=[(-1.0, 1.0)] * len(x0))
        x = np.clip(res.x, -1.0, 1.0)
        v = value(x)
        if v > best_v:
            best_x, best_v = x, v
    return best_x, best_v


def best_fixed_action(mdp: LinearMDP, n_starts: int = 401) -> tuple[np.ndarray, float]:
    """The best single action found, (m,), and V^pi_1(x_1) there: the start design evaluated
    exactly, then L-BFGS-B from its 4 best points."""
    H, m = mdp.horizon, mdp.action_dim
    design = _start_design(m, n_starts)
    values = per_step_values(mdp, np.repeat(design[:, None, :], H, axis=1))
    best = design[np.argsort(values)[-4:]]
    value = lambda a: float(per_step_values(mdp, np.broadcast_to(a, (1, H, m)).copy())[0])
    return _maximise(value, best)


def best_per_step_actions(mdp: LinearMDP, starts: list[np.ndarray], sweeps: int = 30,
                          n_grid: int = 101) -> tuple[np.ndarray, float]:
    """The best per-step actions found, (H, m), and V^pi_1(x_1): from each start (H, m),
    coordinate ascent over steps (each step's action by a grid search with the others fixed,
    kept only where it improves) until a sweep gains under 1e-13, then L-BFGS-B jointly."""
    H, m = mdp.horizon, mdp.action_dim
    design = _start_design(m, n_grid, seed=1)
    flat_value = lambda x: float(per_step_values(mdp, x.reshape(1, H, m))[0])
    best_x, best_v = None, -np.inf
    for start in starts:
        x = np.array(start, dtype=np.float64).reshape(H, m)
        v = flat_value(x.ravel())
        for _ in range(sweeps):
            before = v
            for h in range(H):
                trial = np.repeat(x[None], len(design), axis=0)
                trial[:, h] = design
                values = per_step_values(mdp, trial)
                if values.max() > v:
                    x, v = trial[int(np.argmax(values))], float(values.max())
            if v - before < 1e-13:
                break
        polished, pv = _maximise(flat_value, [x.ravel()])
        if pv > v:
            x, v = polished.reshape(H, m), pv
        if v > best_v:
            best_x, best_v = x, v
    return best_x, best_v


def per_step_lower_bound(mdp: LinearMDP, plan: Plan) -> float:
    """A certified lower bound on the regret of every per-step policy (module docstring):
    sum over h >= 2 of min_j min_a E_{x ~ mu_{h-1, j}} [V*_h(x) - Q*_h(x, a)], each inner max a
    certified maximisation of the mixture Q, less the planner's error on both sides."""
    H, d, S, m = mdp.horizon, mdp.feature_dim, mdp.n_states, mdp.action_dim
    if H < 2:
        return 0.0
    laws = mdp.mu[:H - 1].reshape(-1, S)                       # problem p = (h - 1, j)
    steps = np.repeat(np.arange(1, H), d)
    weights = plan.Q_weights[steps]                            # (P, d)
    fm = mdp.feature_map
    L = np.array([laws[p] @ fm.lipschitz_bound(weights[p]) for p in range(len(laws))])
    states = np.arange(S)

    def evaluate(idx, a, half):
        del half
        n = len(idx)
        x = np.broadcast_to(states, (n, S))
        aa = np.broadcast_to(a[:, None, :], (n, S, m))
        q = np.einsum("nsd,nd->ns", mdp.features(x, aa), weights[idx])
        grad = np.einsum("nsdm,nd->nsm", fm.jacobian(x, aa), weights[idx])
        law = laws[idx]
        return np.einsum("ns,ns->n", law, q), np.einsum("ns,nsm->nm", law, grad), None

    scale = max(float(np.abs(weights).max()), 1e-12)
    _, values, error = certified_maximize(evaluate, n_problems=len(laws), dim=m, lipschitz=L,
                                          tolerance=1e-7 * scale)
    expected_v = np.einsum("ps,ps->p", laws, plan.V[steps])
    gaps = (expected_v - (values + error)).reshape(H - 1, d).min(axis=1)
    return float(np.maximum(gaps - 2 * plan.gap_bound, 0.0).sum())


def _loss(v_star: float, value: float, lower: float | None = None) -> Loss:
    regret = v_star - value
    return Loss(float(regret), float(regret / v_star), float(regret if lower is None else lower))


def spread_over_states(plan: Plan) -> np.ndarray:
    """(H,) for each step, the largest distance between the optimal actions of two states."""
    a = plan.actions                                                       # (H, S, m)
    diff = a[:, :, None, :] - a[:, None, :, :]
    return np.sqrt((diff ** 2).sum(axis=-1)).max(axis=(1, 2))


# Grid of the exact uphill walk (``ascent_trap_fraction``) and the value gap it calls a trap.
TRAP_GRID = 20_001
TRAP_GAP = 1e-4


def ascent_trap_fraction(mdp: LinearMDP, plan: Plan | None = None, start: float = 0.0,
                         grid: int = TRAP_GRID, gap: float = TRAP_GAP) -> np.ndarray:
    """(H, S) bool: where gradient ascent on a -> Q*_h(x, a) = phi(x, a)^T w*_h (unclipped)
    from the action ``start`` ends at a maximum worse than the global one by more than ``gap``.

    One action dimension (m = 1), where the limit of gradient ascent with a small step is
    exact: the first point uphill of the start where Q' changes sign (or the box's end). It
    is found on a ``grid``-point grid of [-1, 1] with the family's analytic gradient, and its
    value compared with the grid's maximum (both within L h^2 / 8 of the true values, h the
    grid step; ``gap`` is far above that for the built-in families). A family satisfying PL
    gives False everywhere (ascent from any start reaches the global maximum).
    Raises InvalidMDPError (one line) for m > 1."""
    if mdp.action_dim != 1:
        raise InvalidMDPError(f"ascent_trap_fraction is exact for one action dimension; this "
                              f"{mdp.family} instance has action_dim = {mdp.action_dim}")
    plan = optimal_values(mdp) if plan is None else plan
    fm, S = mdp.feature_map, mdp.n_states
    a = np.linspace(-1.0, 1.0, grid)
    xs = np.broadcast_to(np.arange(S)[:, None], (S, grid))
    acts = np.broadcast_to(a[None, :, None], (S, grid, 1))
    i0 = int(np.argmin(np.abs(a - start)))
    trapped = np.zeros((mdp.horizon, S), dtype=bool)
    for h, w in enumerate(plan.Q_weights):
        q = fm.q_value(xs, acts, w)                                           # (S, grid)
        slope = fm.q_gradient(xs, acts, w)[..., 0]
        for x in range(S):
            if slope[x, i0] > 0:
                down = np.nonzero(slope[x, i0:] <= 0)[0]
                end = i0 + down[0] if down.size else grid - 1
                reached = q[x, max(end - 1, i0):end + 1].max()
            elif slope[x, i0] < 0:
                down = np.nonzero(slope[x, :i0 + 1][::-1] >= 0)[0]
                end = i0 - down[0] if down.size else 0
                reached = q[x, end:min(end + 2, i0 + 1)].max()
            else:
                reached = q[x, i0]
            trapped[h, x] = q[x].max() - reached > gap
    return trapped


def hardness(mdp: LinearMDP, plan: Plan | None = None,
             epsilon: float = DEFAULT_EPSILON) -> Hardness:
    """The exact hardness diagnostics of ``mdp`` (module docstring).

    Raises InvalidMDPError (one line) when V*_1(x_1) is not positive (no fraction exists) or
    epsilon is outside [0, 1]."""
    if not 0.0 <= epsilon <= 1.0:
        raise InvalidMDPError(f"epsilon must be a number in [0, 1], got {epsilon!r}")
    phi_u, quad_err = uniform_features(mdp)      # first: it refuses m > 3 before any planning
    plan = optimal_values(mdp) if plan is None else plan
    H, S, m = mdp.horizon, mdp.n_states, mdp.action_dim
    x1 = mdp.initial_state
    v_star = float(plan.V[0, x1])
    if not v_star > 0:
        raise InvalidMDPError(f"hardness needs V*_1(x_1) > 0 (losses are given as fractions "
                              f"of it), got {v_star:g}")
    value = lambda table: float(policy_values(mdp, table)[0, x1])
    centre = value(np.zeros((H, S, m)))
    myopic = value(np.stack([mdp.feature_map.maximize(mdp.theta[h]).actions for h in range(H)]))
    uniform = float(mixed_policy_values(mdp, np.zeros((H, S, m)), 1.0, phi_u)[0, x1])
    floor = float(mixed_policy_values(mdp, plan.actions, epsilon, phi_u)[0, x1])
    fixed, fixed_v = best_fixed_action(mdp)
    starts = [np.repeat(fixed[None], H, axis=0), plan.actions.mean(axis=1),
              np.zeros((H, m))]
    per_step, per_step_v = best_per_step_actions(mdp, starts)
    lower = per_step_lower_bound(mdp, plan)
    return Hardness(
        v_star=v_star, gap_bound=plan.gap_bound, epsilon=float(epsilon),
        always_centre=_loss(v_star, centre), myopic=_loss(v_star, myopic),
        uniform=_loss(v_star, uniform), eps_floor=_loss(v_star, floor),
        best_fixed=_loss(v_star, fixed_v, lower),
        best_per_step=_loss(v_star, per_step_v, lower),
        spread=spread_over_states(plan), positive_fraction=float(np.mean(plan.actions > 0)),
        fixed_action=fixed, per_step_actions=per_step, quadrature_error=quad_err,
        trapped_from_centre=(float(ascent_trap_fraction(mdp, plan).mean()) if m == 1
                             else float("nan")))

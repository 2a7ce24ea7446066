"""What each agent's rule must produce on a tiny instance, computed here in numpy from the
agents' definitions (not from lmclsvi's code), for the per-agent test files
``tests/test_agent_*.py``.

The instance: ``pl-curved`` at d = 4 (one arc, m = 1), S = 8, H = 2, whose argmax of any
phi(x, .)^T w is a closed form shared by all states (``pl_curved`` docstring), rewritten below
from the docstring. The data: ridge statistics of 6 random actions per state with *expected*
next-state counts (``fixed_data``), so Lambda_h, b_h are known exactly. The agent plans once
per key (``plans``): its committed actions (keys, H, S, m), values V_h^k (keys, H, S) and the
chains it sampled (keys, H, n, d); the test files check them against the rule.
"""

from __future__ import annotations

import math

import numpy as np

import lmclsvi
import synthetic_mdps as sm
from lmclsvi import stats
from lmclsvi.episode import make_agent
from lmclsvi.jax64 import jax, jnp
from lmclsvi.linear_env import LinearEnv
from lmclsvi.runner import resolve_constants

S, H = 8, 2
# Many ascent steps from the centre: on the PL arc the ascent converges to the closed form.
CONVERGED = dict(ascent_steps=100, ascent_init="centre")


def instance():
    return sm.make("pl-curved", seed=3, n_states=S, feature_dim=4, horizon=H,
                   optimum_offset=0.5)


def fixed_data(mdp, n_actions=6, regularization=1.0, seed=0):
    """Lambda_h = lambda I + sum phi phi^T, sum phi r and N_h = sum phi P_h(.|x, a)^T over
    n_actions uniform actions per state (numpy; the same at every h but r and P)."""
    rng = np.random.default_rng(seed)
    x = np.repeat(np.arange(mdp.n_states), n_actions)
    a = rng.uniform(-1, 1, (len(x), mdp.action_dim))
    phi = mdp.features(x, a)
    d = mdp.feature_dim
    gram = np.stack([regularization * np.eye(d) + phi.T @ phi] * mdp.horizon)
    phi_reward = np.stack([phi.T @ (phi @ mdp.theta[h]) for h in range(mdp.horizon)])
    phi_next = np.stack([phi.T @ (phi @ mdp.mu[h]) for h in range(mdp.horizon)])
    return gram, phi_reward, phi_next


def plans(cfg: lmclsvi.AgentConfig, n_keys: int, n_episodes: int = 100, mdp=None):
    """Plan with ``cfg``'s agent from the fixed data under ``n_keys`` keys: (mdp, data,
    constants, actions (n, H, S, m), values (n, H, S), chains (n, H, n_chains, d))."""
    mdp = mdp or instance()
    consts = resolve_constants(mdp, cfg, n_episodes)
    agent = make_agent(LinearEnv(mdp), cfg, consts, 0.0)
    data = fixed_data(mdp, regularization=consts.regularization)
    state = agent.init(jax.random.key(0))._replace(
        data=stats.SufficientStats(*(jnp.asarray(x) for x in data)))
    keys = jax.random.split(jax.random.key(11), n_keys)
    actions, values, outs = jax.jit(jax.vmap(lambda k: agent.plan(state, k)))(keys)
    return (mdp, data, consts, np.asarray(actions), np.asarray(values),
            np.asarray(outs.chains))


def ridge_mean(data, h, v_next):
    """w_hat_h = Lambda_h^-1 (sum phi r + N_h V_{h+1}) (Eq. 17's minimiser)."""
    gram, phi_reward, phi_next = data
    return np.linalg.solve(gram[h], phi_reward[h] + phi_next[h] @ v_next)


def arc_argmax(mdp, w) -> np.ndarray:
    """The closed-form argmax (m,) of a -> phi(x, a)^T w on pl-curved, from its docstring:
    omega = angle of w in the arc's plane, delta = omega - c0 with c0 = -o Theta;
    a* = delta / Theta inside the arc, else the end nearer delta on the circle."""
    p = mdp.params
    Theta, o = p["arc_half_width"], p.get("optimum_offset", 0.0)
    d, m = mdp.feature_dim, mdp.action_dim
    out = []
    for i in range(m):
        b, g, c = d - 3 * m + 3 * i, d - 3 * m + 3 * i + 1, d - 3 * m + 3 * i + 2
        omega = math.atan2((w[c] - w[b]) / math.sqrt(2), (2 * w[g] - w[b] - w[c]) / math.sqrt(6))
        delta = (omega + o * Theta + math.pi) % (2 * math.pi) - math.pi
        if abs(delta) <= Theta:
            out.append(delta / Theta)
        else:
            out.append(-1.0 if math.cos(-Theta - delta) >= math.cos(Theta - delta) else 1.0)
    return np.array(out)


def q_values(mdp, actions, w) -> np.ndarray:
    """phi(x, actions[x])^T w for every state: (S,)."""
    return mdp.features(np.arange(mdp.n_states), actions) @ w


def clip(values, h, horizon):
    """min{values, H - h + 1}^+ with the paper's 1-based h (H - h for 0-based h)."""
    return np.clip(values, 0.0, horizon - h)


def greedy_step(mdp, w, h):
    """What a greedy step on ``w`` must give at step h: the arc argmax at every state (S, m)
    (one argmax shared by all states) and its clipped Q values (S,)."""
    a = np.tile(arc_argmax(mdp, w), (mdp.n_states, 1))
    return a, clip(q_values(mdp, a, w), h, mdp.horizon)


def count_variance(explored: np.ndarray) -> tuple[float, float]:
    """Mean and variance over (keys, h) of how many states explored: explored (n, H, S) bool.
    One coin per (h, x) with probability eps gives Binomial(S, eps): mean S eps, variance
    S eps (1 - eps); one coin for every state of a step gives variance S^2 eps (1 - eps)."""
    counts = explored.sum(axis=-1).ravel()
    return float(counts.mean()), float(counts.var())

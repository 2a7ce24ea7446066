"""Ready-made properties of one instance (``assert_pl``, ``assert_gradient_lipschitz``,
``assert_certified_max``, ``assert_valid_linear_mdp``): each a ``search`` that raises an
AssertionError with the minimal counterexample."""

from __future__ import annotations

import numpy as np

from ..core import InvalidMDPError, LinearMDP
from .points import lipschitz_point, max_point, pl_point, valid_point
from .search import SearchResult, search
from .strategies import actions, states

def _per_state(mdp: LinearMDP, name: str, value) -> np.ndarray:
    out = np.broadcast_to(np.asarray(value, dtype=np.float64), (mdp.n_states,))
    if not np.all(np.isfinite(out)) or np.any(out < 0):
        raise InvalidMDPError(f"{name} must be finite numbers >= 0 (one, or one per state)")
    return out


def _check_w(mdp: LinearMDP, w) -> np.ndarray:
    w = np.asarray(w, dtype=np.float64)
    if w.shape != (mdp.feature_dim,) or not np.all(np.isfinite(w)):
        raise InvalidMDPError(f"w must be {mdp.feature_dim} finite numbers, got shape {w.shape}")
    return w


def _fail_if(result: SearchResult, what: str) -> None:
    if result.error is not None:
        raise AssertionError(f"{what}: {result.error}")
    if result.violation is not None:
        v = result.violation
        raise AssertionError(f"{what} fails at {v.where}: {v.text} "
                             f"(after {result.examples} examples)")


def assert_pl(mdp: LinearMDP, w, mu, *, max_examples: int = 100, seed: int = 0) -> SearchResult:
    """Search for a point where ``1/2 ||grad Q||^2 < mu(x) (Q*(x) - Q(x, a))``, Q = phi^T w."""
    w, mu = _check_w(mdp, w), _per_state(mdp, "mu", mu)
    best = mdp.feature_map.maximize(w)

    def evaluate(data):
        x = data.draw(states(mdp), label="x")
        a = data.draw(actions(mdp), label="a")
        _, finding = pl_point(mdp, x, w, float(mu[x]), float(best.values[x]), a)
        return finding._replace(where=f"x={x}, {finding.where}")

    result = search("pl", evaluate, max_examples=max_examples, seed=seed)
    _fail_if(result, "PL")
    return result


def assert_gradient_lipschitz(mdp: LinearMDP, w, L, *, max_examples: int = 100,
                              seed: int = 0) -> SearchResult:
    """Search for a pair with ``||grad Q(a) - grad Q(b)|| > L(x) ||a - b||``, Q = phi^T w."""
    w, L = _check_w(mdp, w), _per_state(mdp, "L", L)

    def evaluate(data):
        x = data.draw(states(mdp), label="x")
        a = data.draw(actions(mdp), label="a")
        b = data.draw(actions(mdp), label="b")
        _, finding = lipschitz_point(mdp, x, w, float(L[x]), a, b)
        return finding._replace(where=f"x={x}, {finding.where}")

    result = search("lipschitz", evaluate, max_examples=max_examples, seed=seed)
    _fail_if(result, "gradient-Lipschitz")
    return result


def assert_certified_max(mdp: LinearMDP, w, *, max_examples: int = 100,
                         seed: int = 0) -> SearchResult:
    """Search for an action whose Q beats ``maximize(w)``'s value plus its certified error."""
    w = _check_w(mdp, w)
    best = mdp.feature_map.maximize(w)

    def evaluate(data):
        x = data.draw(states(mdp), label="x")
        a = data.draw(actions(mdp), label="a")
        one = type(best)(best.actions[x:x + 1], best.values[x:x + 1], best.error[x:x + 1])
        _, finding = max_point(mdp, x, w, one, a)
        return finding._replace(where=f"x={x}, {finding.where}")

    result = search("maximum", evaluate, max_examples=max_examples, seed=seed)
    _fail_if(result, "certified maximum")
    return result


def assert_valid_linear_mdp(mdp: LinearMDP, *, max_examples: int = 100,
                            seed: int = 0) -> SearchResult:
    """``sm.validate(mdp)``, then a search for (x, a) off the simplex / P or r out of range."""
    from ..validate import validate
    try:
        validate(mdp)
    except InvalidMDPError as err:
        raise AssertionError(f"not a valid linear MDP: {err}") from None

    def evaluate(data):
        x = data.draw(states(mdp), label="x")
        a = data.draw(actions(mdp), label="a")
        finding = valid_point(mdp, x, a)
        return finding._replace(where=f"x={x}, {finding.where}")

    result = search("valid", evaluate, max_examples=max_examples, seed=seed)
    _fail_if(result, "validity")
    return result


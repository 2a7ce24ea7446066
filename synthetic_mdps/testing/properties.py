"""Ready-made properties of one instance (``assert_pl``, ``assert_gradient_lipschitz``,
``assert_certified_max``, ``assert_valid_linear_mdp``): each a ``search`` that raises an
AssertionError with the minimal counterexample. Each example scores the design of
``strategies.draw_design`` (Sobol actions at every state) with the drawn point and refines the
worst pair, as ``lmclsvi mdp check`` does."""

from __future__ import annotations

import numpy as np

from ..core import InvalidMDPError, LinearMDP
from .points import (Finding, lipschitz_point, max_point, max_scores, pl_point, pl_scores,
                     valid_point, valid_scores)
from .search import SearchResult, search
from .strategies import actions, draw_design, lipschitz_candidates, states, worst_starts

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


def _worst(findings):
    """The finding with the largest ratio (the first on ties)."""
    return max(findings, key=lambda f: f.ratio)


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

    claimed = np.flatnonzero(mu > 0)

    def evaluate(data):
        x0 = data.draw(states(mdp), label="x")
        a0 = data.draw(actions(mdp), label="a")
        if claimed.size == 0:           # mu = 0 everywhere: a true claim with nothing to test
            return Finding(False, 0.0, "every state", "mu = 0", checked=False)
        x, a = draw_design(data, mdp, x0 if mu[x0] > 0 else int(claimed[0]), a0,
                           states=claimed)
        findings = []
        for xi, ai in worst_starts(pl_scores(mdp, w, mu, best.values, x, a), x, a):
            _, f = pl_point(mdp, xi, w, float(mu[xi]), float(best.values[xi]), ai)
            findings.append(f._replace(where=f"x={xi}, {f.where}"))
        return _worst(findings)

    result = search("pl", evaluate, max_examples=max_examples, seed=seed)
    _fail_if(result, "PL")
    return result


def assert_gradient_lipschitz(mdp: LinearMDP, w, L, *, max_examples: int = 100,
                              seed: int = 0) -> SearchResult:
    """Search for a pair with ``||grad Q(a) - grad Q(b)|| > L(x) ||a - b||``, Q = phi^T w."""
    w, L = _check_w(mdp, w), _per_state(mdp, "L", L)

    def evaluate(data):
        x0 = data.draw(states(mdp), label="x")
        a0, b0 = data.draw(actions(mdp), label="a"), data.draw(actions(mdp), label="b")
        xs, starts, scores = lipschitz_candidates(data, mdp, w, L, x0, a0, b0)
        _, f = lipschitz_point(mdp, x0, w, float(L[x0]), a0, b0, refine=False)
        findings = [f._replace(where=f"x={x0}, {f.where}")]
        for xi, ai in worst_starts(scores, xs, starts):
            _, f = lipschitz_point(mdp, xi, w, float(L[xi]), ai, np.clip(ai + 1e-3, -1, 1),
                                   start=ai)
            findings.append(f._replace(where=f"x={xi}, {f.where}"))
        return max(findings, key=lambda f: f.ratio)

    result = search("lipschitz", evaluate, max_examples=max_examples, seed=seed)
    _fail_if(result, "gradient-Lipschitz")
    return result


def assert_certified_max(mdp: LinearMDP, w, *, max_examples: int = 100,
                         seed: int = 0) -> SearchResult:
    """Search for an action whose Q beats ``maximize(w)``'s value plus its certified error."""
    w = _check_w(mdp, w)
    best = mdp.feature_map.maximize(w)

    def evaluate(data):
        x0 = data.draw(states(mdp), label="x")
        a0 = data.draw(actions(mdp), label="a")
        x, a = draw_design(data, mdp, x0, a0)
        findings = []
        for xi, ai in worst_starts(max_scores(mdp, w, best.values, best.error, x, a), x, a):
            one = type(best)(best.actions[xi:xi + 1], best.values[xi:xi + 1],
                             best.error[xi:xi + 1])
            _, f = max_point(mdp, xi, w, one, ai)
            findings.append(f._replace(where=f"x={xi}, {f.where}"))
        return _worst(findings)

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
        x0 = data.draw(states(mdp), label="x")
        a0 = data.draw(actions(mdp), label="a")
        x, a = draw_design(data, mdp, x0, a0)
        i = int(np.argmax(valid_scores(mdp, x, a)))
        finding = valid_point(mdp, int(x[i]), a[i])
        return finding._replace(where=f"x={x[i]}, {finding.where}")

    result = search("valid", evaluate, max_examples=max_examples, seed=seed)
    _fail_if(result, "validity")
    return result


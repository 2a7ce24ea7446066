"""Hypothesis strategies and ready-made properties for any registered family (needs hypothesis).

Strategies: ``instances(family, **fixed)`` (members drawn over the family's parameter ranges,
sizes capped by ``SMALL``), ``weights(mdp)`` (the optimal Q-weights w*_h, where the claims
matter, or uniform ones in [-H, H]^d), ``states(mdp)``, ``actions(mdp)``.

Properties, to call from a plain pytest test (not from inside another ``@given``):

    assert_valid_linear_mdp(mdp)           phi on the simplex, P a distribution, r in [0, 1]
    assert_certified_max(mdp, w)           no action beats maximize(w)'s value + certified error
    assert_gradient_lipschitz(mdp, w, L)   ||grad Q(a) - grad Q(b)|| <= L ||a - b||
    assert_pl(mdp, w, mu)                  1/2 ||grad Q(a)||^2 >= mu (Q* - Q(a))

(L and mu: a number or one per state.) Each searches with Hypothesis: every example scores a
scrambled-Sobol design of actions at every state and the drawn point in one batched call, a
local optimiser (L-BFGS-B on the violation) moves from the worst of them to the locally worst
point, and Hypothesis ``target``s its scale-aware ratio (the claimed side over the other side
plus the slack, so rounding noise near an optimum scores ~0, and > 1 is exactly a confirmed
violation). A violation is reported only when float64 evaluation at the point confirms it
beyond the ``check_constants`` slack (1e-9 (1 + |Q*|) for PL and the maximum, a relative 1e-9
for L, plus the rounding of a gradient quotient); Q* is the maximiser's ATTAINED value, a
lower bound on the true maximum, so a PL violation found with it is a true one. The
AssertionError gives the minimal counterexample and both sides of the inequality.

``check_family(name, ...)`` runs every claim of a family (``lmclsvi mdp check``); PL at every
w where ``pl_constant(w)`` claims it (w*_h, around it, uniform).

Modules: ``strategies`` (the draws and the design), ``points`` (the exact check at one point,
the local optimisers, the batched scores), ``search`` (the Hypothesis search over one claim),
``properties`` (the ``assert_*`` properties of one instance), ``family_check`` (every claim of
a family), ``planted`` (families with a planted, localised error and their honest twins: the
panel of benchmarks/check_power.py).
"""

from __future__ import annotations

try:
    import hypothesis  # noqa: F401
except ImportError as err:          # say what to install, not where the import failed
    raise ImportError("synthetic_mdps.testing needs hypothesis: pip install hypothesis "
                      "(or the project's dev extra)") from err

from .family_check import CLAIMS, check_family
from .points import Finding, lipschitz_point, max_point, pl_point, valid_point
from .properties import (assert_certified_max, assert_gradient_lipschitz, assert_pl,
                         assert_valid_linear_mdp)
from .search import DEFAULT_EXAMPLES, SearchResult, search
from .strategies import SMALL, actions, family_parameters, instances, states, weights

__all__ = ["CLAIMS", "DEFAULT_EXAMPLES", "SMALL", "Finding", "SearchResult", "actions",
           "assert_certified_max", "assert_gradient_lipschitz", "assert_pl",
           "assert_valid_linear_mdp", "check_family", "family_parameters", "instances",
           "lipschitz_point", "max_point", "pl_point", "search", "states", "valid_point",
           "weights"]

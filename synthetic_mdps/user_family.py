"""Families defined outside this package: write phi, state what you claim, the rest is derived.

    import synthetic_mdps as sm

    def draw(rng, p):                          # the instance's arrays (numpy), read by phi
        S, d, m = p["n_states"], p["feature_dim"], p["action_dim"]
        return {"G": p["slope"] * rng.uniform(-1, 1, (S, d, m)), "b": rng.standard_normal((S, d))}

    def features(arrays, x, a, xp):            # x (...,) ints, a (..., m) -> (..., d) on the simplex
        z = xp.einsum("...dm,...m->...d", arrays["G"][x], a) + arrays["b"][x]
        e = xp.exp(z - z.max(axis=-1, keepdims=True))
        return e / e.sum(axis=-1, keepdims=True)

    FAMILY = sm.Family(
        name="softmax-simplex", doc="phi = softmax(G[x] a + b[x]) ...",
        params={**sm.size_params(), "slope": sm.Param(1.0, 0.0, 4.0, "logit slope bound")},
        draw=draw, features=features,
        lipschitz=lambda arrays, w, x, xp: ...,   # an analytic L (S,), or "measure"
        pl=None,                                  # or an analytic mu (S,): a PL claim
        maximize="certified")                     # or your own certified maximiser

and register it under the entry-point group ``synthetic_mdps.families`` of the package that
defines it (``softmax-simplex = "my_pkg:FAMILY"``): once installed it is in ``sm.FAMILIES``,
``lmclsvi mdp list / describe / check``, ``lmclsvi run --family``, sweep files and the
Gymnasium ids, like a built-in family. ``sm.register_family(FAMILY)`` does the same for the
current process only. docs/user-families.md is the manual.

What is derived, for a ``Family`` with only ``features`` written:

* the Jacobian ``d phi / d a`` and ``grad_a Q`` by ``jax.jacfwd`` / ``jax.vjp`` of ``features``
  called with ``xp=jax.numpy`` (in float64, scoped: the global JAX flag is not touched);
* ``lipschitz="measure"``: ``L(w, x) = span(w) / 2 * K(x)``, where ``K(x)`` is twice the largest
  ``sum_i ||Hess_a phi_i(x, a)||_2`` over 2^m vertices, the centre and 256 random actions
  (Hessians by ``jax.hessian``). The bound ``||Hess_a phi^T w|| <= sum_i |w_i - c| ||Hess phi_i||``
  holds for every c because ``sum_i phi_i = 1``; c = the midrange of w gives span(w) / 2. K is
  MEASURED, so a certificate built on it is only as good as the measurement: ``lmclsvi mdp
  check`` tests it;
* ``maximize="certified"``: ``certified_max.certified_maximize`` (branch and bound) with the
  claimed L, certified error ``tolerance * (1 + max|w|)`` (larger, and reported, when the
  search stops early);
* theta_h ~ U[0, 1]^d and mu[h, i] ~ Dirichlet(1_S), drawn after ``draw`` from the same
  generator (the ``random`` family's rule), unless ``reward_and_transitions`` is given; the
  initial state is ``initial_state``.

Every user callable is checked when an instance is made (shapes, the simplex, derivatives,
finite constants) and any failure is one ``InvalidMDPError`` line naming the family.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Callable, Mapping

import numpy as np

from .core import LinearMDP, Param
from .derived_map import DerivedFeatureMap, probe
from .errors import FamilyDefect, call_family


# Family parameter names that would collide with an argument of ``make``, the Gymnasium
# environment or ``lmclsvi mdp check``.
RESERVED_PARAMS = ("seed", "mdp_seed", "family", "mdp", "observe_step", "examples", "seconds",
                   "hypothesis_seed")
SIZE_PARAMS = ("n_states", "feature_dim", "action_dim", "horizon")
_NAME = re.compile(r"^[a-z][a-z0-9]*(-[a-z0-9]+)*$")


@dataclasses.dataclass(frozen=True, eq=False)
class Family:
    """A linear-MDP family defined by its features and its claims (module docstring).

    Attributes:
        name: lower-case words joined by '-' (it is also a Gymnasium id and a CLI word).
        doc: the family's documentation; its first line is what ``lmclsvi mdp list`` shows.
        params: name -> ``Param`` (default, closed range, meaning); must contain the size
            parameters n_states, feature_dim, action_dim and horizon (``sm.size_params()``).
        draw: ``(rng, params) -> {name: array}``: the instance's arrays that phi reads.
        features: ``(arrays, x, a, xp) -> (..., d)``: phi on the simplex for states x (...,)
            and actions a (..., m), written with ``xp`` (numpy or jax.numpy) functions only.
        lipschitz: ``(arrays, w, x, xp) -> (len(x),)`` an analytic gradient-Lipschitz bound of
            ``a -> phi(x, a)^T w`` on the box, or ``"measure"``.
        pl: ``(arrays, w, x, xp) -> (len(x),)`` an analytic PL constant (0 where none holds),
            or None: no PL claim (theory mode then refuses the family).
        maximize: ``(arrays, w, states) -> (actions (n, m), error (n,))`` a certified
            maximiser of ``phi(x, .)^T w`` for each state, or ``"certified"`` (branch and bound).
        reward_and_transitions: ``(rng, params) -> (theta (H, d), mu (H, d, S))`` or None.
        initial_state: the state every episode starts in.
        tolerance: the branch and bound's relative certified-error target.
        extras: ``(mdp, plan) -> [(label, value)]`` rows for ``lmclsvi mdp describe``, or None.
    """

    name: str
    doc: str
    params: Mapping[str, Param]
    draw: Callable
    features: Callable
    lipschitz: Callable | str = "measure"
    pl: Callable | None = None
    maximize: Callable | str = "certified"
    reward_and_transitions: Callable | None = None
    initial_state: int = 0
    tolerance: float = 1e-9
    extras: Callable | None = None

    def __post_init__(self):
        name = self.name
        if not isinstance(name, str) or not _NAME.match(name):
            raise FamilyDefect(f"family name must be lower-case words joined by '-' "
                                  f"(e.g. 'softmax-simplex'), got {name!r}")
        bad = lambda what: FamilyDefect(f"family {name!r}: {what}")
        if not isinstance(self.doc, str) or not self.doc.strip():
            raise bad("doc must be a non-empty string (its first line is the listing's)")
        if not isinstance(self.params, Mapping):
            raise bad(f"params must be a dict of name -> synthetic_mdps.Param, got "
                      f"{type(self.params).__name__}")
        for key, p in self.params.items():
            _check_param(name, key, p)
        missing = [k for k in SIZE_PARAMS if k not in self.params]
        if missing:
            raise bad(f"params must declare the size parameters {', '.join(SIZE_PARAMS)} "
                      f"(synthetic_mdps.size_params()); missing {', '.join(missing)}")
        for field in ("draw", "features"):
            if not callable(getattr(self, field)):
                raise bad(f"{field} must be a function, got {getattr(self, field)!r}")
        if not (callable(self.lipschitz) or self.lipschitz == "measure"):
            raise bad(f"lipschitz must be a function (arrays, w, x, xp) -> L or 'measure', "
                      f"got {self.lipschitz!r}")
        if not (self.pl is None or callable(self.pl)):
            raise bad(f"pl must be a function (arrays, w, x, xp) -> mu or None (no PL claim), "
                      f"got {self.pl!r}")
        if not (callable(self.maximize) or self.maximize == "certified"):
            raise bad(f"maximize must be a function (arrays, w, states) -> (actions, error) or "
                      f"'certified', got {self.maximize!r}")
        for field in ("reward_and_transitions", "extras"):
            value = getattr(self, field)
            if not (value is None or callable(value)):
                raise bad(f"{field} must be a function or None, got {value!r}")
        if isinstance(self.initial_state, bool) or not isinstance(self.initial_state, int) \
                or self.initial_state < 0:
            raise bad(f"initial_state must be an integer >= 0, got {self.initial_state!r}")
        if not _finite_number(self.tolerance) or self.tolerance <= 0:
            raise bad(f"tolerance must be a finite number > 0, got {self.tolerance!r}")

    # The protocol the registry reads from a built-in family module.
    @property
    def NAME(self) -> str:
        return self.name

    @property
    def PARAMS(self) -> Mapping[str, Param]:
        return self.params

    def make(self, rng: np.random.Generator, params: dict) -> LinearMDP:
        """The instance for resolved ``params`` drawn from ``rng``; checked (module docstring)."""
        S, d, m, H = (params[k] for k in SIZE_PARAMS)
        arrays = call_family(self.name, "draw", self.draw, rng, dict(params))
        if not isinstance(arrays, Mapping):
            raise FamilyDefect(f"family {self.name!r}: draw must return a dict of arrays, got "
                                  f"{type(arrays).__name__}")
        if self.reward_and_transitions is None:
            theta = rng.uniform(0.0, 1.0, size=(H, d))
            mu = rng.dirichlet(np.ones(S), size=(H, d))
        else:
            theta, mu = call_family(self.name, "reward_and_transitions",
                                    self.reward_and_transitions, rng, dict(params))
            theta, mu = np.asarray(theta, dtype=np.float64), np.asarray(mu, dtype=np.float64)
        fm = DerivedFeatureMap(self, arrays, S, d, m)
        probe(fm)
        return LinearMDP(self.name, params, theta, mu, self.initial_state, fm)


def _finite_number(value) -> bool:
    return (isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
            and math.isfinite(float(value)))


def _check_param(family: str, key, p) -> None:
    where = f"family {family!r}: parameter {key!r}"
    if not isinstance(key, str) or not key.isidentifier():
        raise FamilyDefect(f"family {family!r}: parameter names must be identifiers, got {key!r}")
    if key in RESERVED_PARAMS:
        raise FamilyDefect(f"{where} is reserved (one of {', '.join(RESERVED_PARAMS)})")
    if not isinstance(p, Param):
        raise FamilyDefect(f"{where} must be a synthetic_mdps.Param with a declared range, "
                              f"got {p!r}")
    # A size parameter out of order is most often a size_params tuple written in Param's order.
    order = (" (synthetic_mdps.size_params takes (low, high, default) tuples, Param(default, "
             "low, high, doc))" if key in SIZE_PARAMS else "")
    if not (_finite_number(p.low) and _finite_number(p.high) and p.low <= p.high):
        raise FamilyDefect(f"{where} has no declared range: low and high must be finite "
                              f"numbers with low <= high, got [{p.low!r}, {p.high!r}]{order}")
    if not callable(p.default) and not (_finite_number(p.default)
                                         and p.low <= p.default <= p.high):
        raise FamilyDefect(f"{where}: default {p.default!r} is not in [{p.low:g}, {p.high:g}]"
                           f"{order}")

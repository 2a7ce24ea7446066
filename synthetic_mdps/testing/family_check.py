"""Every claim of a family over its parameter ranges (``lmclsvi mdp check``)."""

from __future__ import annotations

import math
from typing import Callable

import hypothesis
import numpy as np
from hypothesis import strategies as st

from ..core import InvalidMDPError
from ..derived_map import FamilyDefect
from .points import Finding, _fmt, lipschitz_point, max_point, pl_point, valid_point
from .search import DEFAULT_EXAMPLES, SearchResult, search
from .strategies import _frozen, _instance, _plan, actions, family_parameters, states

CLAIMS = ("valid", "maximum", "lipschitz", "pl")


def check_family(family: str, fixed: dict | None = None, *, max_examples: int = DEFAULT_EXAMPLES,
                 seconds: float | None = None, seed: int = 0, caps: dict | None = None,
                 claims: tuple[str, ...] = CLAIMS,
                 progress: Callable[[str], None] | None = None) -> list[SearchResult]:
    """Property-test every claim of ``family`` on instances drawn over its parameter ranges.

    ``fixed``: parameters to hold (value or strategy). Budget per claim: ``max_examples``, or
    ``seconds`` (``search``). The PL claim is tested at the optimal weights w*_h (where the
    theory uses it) and only for families that claim PL; the others at w*_h or uniform w.
    Returns one ``SearchResult`` per claim of ``claims`` (a subset of ``CLAIMS``, in that
    order); the PL one has ``error`` 'no PL claim' when none is made.
    """
    fixed = dict(fixed or {})
    draws = _ClaimDraws(family, family_parameters(family, caps, **fixed))
    results = []
    for claim in CLAIMS:
        if claim not in claims:
            continue
        if claim == "pl" and not _claims_pl(family, fixed):
            results.append(SearchResult("pl", 0, 0.0, None, None, "no PL claim"))
            continue
        if results and results[0].violation is not None \
                and results[0].violation.where == "making the instance":
            results.append(SearchResult(claim, 0, 0.0, None, None,
                                        "not checked: the family cannot make an instance"))
            continue
        if progress is not None:
            progress(claim)
        results.append(search(claim, getattr(draws, claim), max_examples=max_examples,
                              seconds=seconds, seed=seed))
    return results


class _ClaimDraws:
    """One evaluator per claim (``valid``, ``maximum``, ``lipschitz``, ``pl``): each draws an
    instance of ``family`` from ``params``, then a point, and returns its ``Finding``."""

    def __init__(self, family: str, params: st.SearchStrategy):
        self.family, self.params = family, params

    def draw_instance(self, data):
        p = data.draw(self.params, label="params")
        seed_ = data.draw(st.integers(0, 2**31 - 1), label="seed")
        key = (self.family, _frozen(p), seed_)
        try:
            mdp = _instance(*key)
        except FamilyDefect:
            raise
        except InvalidMDPError:
            hypothesis.reject()
        shown = ", ".join(f"{k}={v:g}" for k, v in p.items() if v is not None)
        return mdp, key, f"{self.family}({shown or 'defaults'}) seed {seed_}"

    @staticmethod
    def draw_weight(data, mdp, key, optimal_only=False):
        plan = _plan(*key)
        h = data.draw(st.integers(0, mdp.horizon - 1), label="h")
        if optimal_only or data.draw(st.booleans(), label="uniform w"):
            return plan, h, plan.Q_weights[h], f"w = w*_{h}"
        H, d = mdp.horizon, mdp.feature_dim
        w = np.array(data.draw(st.lists(st.floats(-H, H, allow_nan=False), min_size=d,
                                        max_size=d), label="w"))
        return plan, h, w, f"w = {_fmt(w)}"

    def valid(self, data):
        mdp, key, name = self.draw_instance(data)
        try:
            from ..validate import validate
            validate(mdp)
        except InvalidMDPError as err:
            return Finding(True, math.inf, name, f"validate: {err}")
        x, a = data.draw(states(mdp), label="x"), data.draw(actions(mdp), label="a")
        f = valid_point(mdp, x, a)
        return f._replace(where=f"{name}, x={x}, {f.where}")

    def maximum(self, data):
        mdp, key, name = self.draw_instance(data)
        _, _, w, wtext = self.draw_weight(data, mdp, key)
        x, a = data.draw(states(mdp), label="x"), data.draw(actions(mdp), label="a")
        best = mdp.feature_map.maximize(w, states=np.array([x]))
        _, f = max_point(mdp, x, w, best, a)
        return f._replace(where=f"{name}, {wtext}, x={x}, {f.where}")

    def lipschitz(self, data):
        mdp, key, name = self.draw_instance(data)
        _, _, w, wtext = self.draw_weight(data, mdp, key)
        x = data.draw(states(mdp), label="x")
        a, b = data.draw(actions(mdp), label="a"), data.draw(actions(mdp), label="b")
        L = float(np.asarray(mdp.feature_map.lipschitz_bound(w, x=np.array([x])))[0])
        _, f = lipschitz_point(mdp, x, w, L, a, b)
        return f._replace(where=f"{name}, {wtext}, x={x}, {f.where}")

    def pl(self, data):
        mdp, key, name = self.draw_instance(data)
        if not mdp.feature_map.claims_pl:
            hypothesis.reject()
        plan, h, w, wtext = self.draw_weight(data, mdp, key, optimal_only=True)
        x, a = data.draw(states(mdp), label="x"), data.draw(actions(mdp), label="a")
        mu = float(np.asarray(mdp.feature_map.pl_constant(w, x=np.array([x])))[0])
        _, f = pl_point(mdp, x, w, mu, float(plan.V[h, x]), a)
        return f._replace(where=f"{name}, {wtext}, x={x}, {f.where}")


def _claims_pl(family: str, fixed: dict) -> bool:
    """Whether members of ``family`` claim PL (asked of its default member, with ``fixed``)."""
    values = {k: v for k, v in fixed.items() if not isinstance(v, st.SearchStrategy)}
    try:
        return bool(_instance(family, _frozen(values), 0).feature_map.claims_pl)
    except InvalidMDPError:
        return True             # cannot tell: search; instances without the claim are skipped

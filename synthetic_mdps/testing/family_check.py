"""Every claim of a family over its parameter ranges (``lmclsvi mdp check``)."""

from __future__ import annotations

import math
from typing import Callable

import hypothesis
import numpy as np
from hypothesis import strategies as st

from ..core import InvalidMDPError
from ..errors import FamilyDefect
from .points import (Finding, fmt_array, lipschitz_point, max_point, max_scores, pl_point,
                     pl_scores, valid_point, valid_scores)
from .search import DEFAULT_EXAMPLES, SearchResult, search
from .strategies import (actions, cached_instance, cached_plan, draw_design, family_parameters,
                         frozen_params, lipschitz_candidates, states, worst_starts)

CLAIMS = ("valid", "maximum", "lipschitz", "pl")


def check_family(family: str, fixed: dict | None = None, *, max_examples: int = DEFAULT_EXAMPLES,
                 seconds: float | None = None, seed: int = 0, caps: dict | None = None,
                 claims: tuple[str, ...] = CLAIMS,
                 progress: Callable[[str], None] | None = None) -> list[SearchResult]:
    """Property-test every claim of ``family`` on instances drawn over its parameter ranges.

    ``fixed``: parameters to hold (value or strategy). Budget per claim: ``max_examples``, or
    ``seconds`` (``search``). Each example draws an instance, a weight and a point, and scores
    a scrambled-Sobol design of actions at every state (``strategies.draw_design``) before the
    local optimisers refine the worst pairs. The PL claim is tested wherever
    ``pl_constant(w)`` makes one (mu > 0): at w*_h, at w*_h + sigma xi on the scale of the
    LMC posterior spread and beyond (``SIGMA_RANGE``), and at uniform w in [-H, H]^d; the other
    claims at w*_h or uniform w. Returns one ``SearchResult`` per claim of ``claims`` (a subset
    of ``CLAIMS``, in that order); the PL one has ``error`` 'no PL claim' when none is made,
    and a claim no example could test has ``error`` 'not checked, because ...'. A broken
    family (``FamilyDefect``, e.g. a NaN or negative constant) is raised, not reported.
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
        if progress is not None:
            progress(claim)
        result = search(claim, getattr(draws, claim), max_examples=max_examples,
                        seconds=seconds, seed=seed)
        if result.error is None and result.violation is None and result.checked == 0:
            why = ("pl_constant(w) was 0 at every state of every drawn instance and weight"
                   if claim == "pl" else "no drawn example could be evaluated")
            result = result._replace(error=f"not checked, because {why}")
        results.append(result)
    return results


# PL weights around w*_h: w*_h + sigma xi, xi ~ N(0, I_d), sigma log-uniform on this range. The
# LMC posterior of Algorithm 3 has covariance (2 beta Lambda)^-1 with Lambda >= I: sigma =
# 1 / sqrt(2 beta) is about 0.22 at the tuned beta = 10 before any data, smaller later, larger
# under the theory beta_K; the range covers both and goes beyond.
SIGMA_RANGE = (1e-3, 3.0)
COVERS = ("w*_h", "w*_h + sigma xi", "uniform")


class _ClaimDraws:
    """One evaluator per claim (``valid``, ``maximum``, ``lipschitz``, ``pl``): each draws an
    instance of ``family`` from ``params``, a weight, a point and a design (``draw_design``),
    and returns the worst ``Finding`` over the design and the point, each of the worst pairs
    refined by the local optimisers of ``points``."""

    def __init__(self, family: str, params: st.SearchStrategy):
        self.family, self.params = family, params

    def draw_instance(self, data):
        p = data.draw(self.params, label="params")
        seed_ = data.draw(st.integers(0, 2**31 - 1), label="seed")
        key = (self.family, frozen_params(p), seed_)
        try:
            mdp = cached_instance(*key)
        except FamilyDefect:
            raise
        except InvalidMDPError:
            hypothesis.reject()
        shown = ", ".join(f"{k}={v:g}" for k, v in p.items() if v is not None)
        return mdp, key, f"{self.family}({shown or 'defaults'}) seed {seed_}"

    @staticmethod
    def draw_weight(data, mdp, key, around_optimum=False):
        """(plan, h, w, text, cover): w*_h, uniform in [-H, H]^d, or (``around_optimum``, for
        PL) w*_h + sigma xi with sigma log-uniform on SIGMA_RANGE."""
        plan = cached_plan(*key)
        h = data.draw(st.integers(0, mdp.horizon - 1), label="h")
        H, d = mdp.horizon, mdp.feature_dim
        kind = data.draw(st.sampled_from(COVERS if around_optimum else COVERS[::2]),
                         label="weight kind")
        if kind == COVERS[0]:
            return plan, h, plan.Q_weights[h], f"w = w*_{h}", kind
        if kind == COVERS[2]:
            w = np.array(data.draw(st.lists(st.floats(-H, H, allow_nan=False), min_size=d,
                                            max_size=d), label="w"))
            return plan, h, w, f"w = {fmt_array(w)}", kind
        lo, hi = np.log10(SIGMA_RANGE)
        sigma = 10.0 ** data.draw(st.floats(lo, hi), label="log10 sigma")
        xi_seed = data.draw(st.integers(0, 2**32 - 1), label="xi seed")
        xi = np.random.default_rng(xi_seed).standard_normal(d)
        w = plan.Q_weights[h] + sigma * xi
        return plan, h, w, f"w = w*_{h} + {sigma:.3g} xi = {fmt_array(w)}", kind

    def valid(self, data):
        mdp, key, name = self.draw_instance(data)
        try:
            from ..validate import validate
            validate(mdp)
        except InvalidMDPError as err:
            return Finding(True, math.inf, name, f"validate: {err}")
        x0, a0 = data.draw(states(mdp), label="x"), data.draw(actions(mdp), label="a")
        x, a = draw_design(data, mdp, x0, a0)
        i = int(np.argmax(valid_scores(mdp, x, a)))
        f = valid_point(mdp, int(x[i]), a[i])
        return f._replace(where=f"{name}, x={x[i]}, {f.where}")

    def maximum(self, data):
        mdp, key, name = self.draw_instance(data)
        _, _, w, wtext, cover = self.draw_weight(data, mdp, key)
        x0, a0 = data.draw(states(mdp), label="x"), data.draw(actions(mdp), label="a")
        best = mdp.feature_map.maximize(w)
        x, a = draw_design(data, mdp, x0, a0)
        worst = None
        for xi, ai in worst_starts(max_scores(mdp, w, best.values, best.error, x, a), x, a):
            one = type(best)(best.actions[xi:xi + 1], best.values[xi:xi + 1],
                             best.error[xi:xi + 1])
            _, f = max_point(mdp, xi, w, one, ai)
            f = f._replace(where=f"{name}, {wtext}, x={xi}, {f.where}", cover=cover)
            worst = f if worst is None or f.ratio > worst.ratio else worst
        return worst

    def lipschitz(self, data):
        mdp, key, name = self.draw_instance(data)
        _, _, w, wtext, cover = self.draw_weight(data, mdp, key)
        x0 = data.draw(states(mdp), label="x")
        a0, b0 = data.draw(actions(mdp), label="a"), data.draw(actions(mdp), label="b")
        L = claimed_constant(mdp, "lipschitz", mdp.feature_map.lipschitz_bound(w), w)
        xs, starts, scores = lipschitz_candidates(data, mdp, w, L, x0, a0, b0)
        _, f = lipschitz_point(mdp, x0, w, float(L[x0]), a0, b0, refine=False)
        findings = [f._replace(where=f"{name}, {wtext}, x={x0}, {f.where}", cover=cover)]
        for xi, ai in worst_starts(scores, xs, starts):
            _, f = lipschitz_point(mdp, xi, w, float(L[xi]), ai, np.clip(ai + 1e-3, -1, 1),
                                   start=ai)
            findings.append(f._replace(where=f"{name}, {wtext}, x={xi}, {f.where}",
                                       cover=cover))
        return max(findings, key=lambda f: f.ratio)

    def pl(self, data):
        mdp, key, name = self.draw_instance(data)
        if not mdp.feature_map.claims_pl:
            hypothesis.reject()
        plan, h, w, wtext, cover = self.draw_weight(data, mdp, key, around_optimum=True)
        mu = claimed_constant(mdp, "pl", mdp.feature_map.pl_constant(w), w)
        x0, a0 = data.draw(states(mdp), label="x"), data.draw(actions(mdp), label="a")
        claimed = np.flatnonzero(mu > 0)
        if claimed.size == 0:                      # pl_constant(w) makes no claim at this w
            return Finding(False, 0.0, f"{name}, {wtext}", "mu = 0 at every state",
                           checked=False, cover=cover)
        if mu[x0] == 0:
            x0 = int(claimed[0])
        q_star = plan.V[h] if cover == COVERS[0] else mdp.feature_map.maximize(w).values
        x, a = draw_design(data, mdp, x0, a0, states=claimed)
        worst = None
        for xi, ai in worst_starts(pl_scores(mdp, w, mu, q_star, x, a), x, a):
            _, f = pl_point(mdp, xi, w, float(mu[xi]), float(q_star[xi]), ai)
            f = f._replace(where=f"{name}, {wtext}, x={xi}, {f.where}", cover=cover)
            worst = f if worst is None or f.ratio > worst.ratio else worst
        return worst


def claimed_constant(mdp, what: str, value, w) -> np.ndarray:
    """A claimed constant at ``w`` as (S,) finite numbers >= 0, or a ``FamilyDefect`` naming
    the family, the claim and the weight (a claim that is NaN or negative cannot be checked)."""
    try:
        out = np.broadcast_to(np.asarray(value, dtype=np.float64), (mdp.n_states,))
    except (TypeError, ValueError):
        out = None
    if out is None or not np.all(np.isfinite(out)) or np.any(out < 0):
        shown = np.array2string(np.asarray(value, dtype=object).ravel()[:4], separator=", ")
        field = "pl_constant (the family's pl)" if what == "pl" else \
            "lipschitz_bound (the family's lipschitz)"
        raise FamilyDefect(f"family {mdp.family!r}: {field} must give {mdp.n_states} finite "
                           f"numbers >= 0, got {shown} at w = {fmt_array(w)}")
    return out


def _claims_pl(family: str, fixed: dict) -> bool:
    """Whether members of ``family`` claim PL (asked of its default member, with ``fixed``)."""
    values = {k: v for k, v in fixed.items() if not isinstance(v, st.SearchStrategy)}
    try:
        return bool(cached_instance(family, frozen_params(values), 0).feature_map.claims_pl)
    except InvalidMDPError:
        return True             # cannot tell: search; instances without the claim are skipped

"""Hypothesis strategies over a registered family: parameter dicts, members, states, actions and
weight vectors (module docstring of ``synthetic_mdps.testing``)."""

from __future__ import annotations

import functools
import math

import hypothesis
import numpy as np
from hypothesis import strategies as st

from ..core import InvalidMDPError, LinearMDP
from ..planning import optimal_values
from ..registry import family_entry, family_params, make
from ..errors import FamilyDefect
from .points import design_actions, hessian_norms, lipschitz_limit, segment_starts

# Size caps of drawn instances (a parameter's own range is used below its cap).
SMALL = dict(n_states=4, feature_dim=8, action_dim=2, horizon=3)


def _param_strategy(p, cap=None):
    high = p.high if cap is None else max(p.low, min(p.high, cap))
    if p.integer:
        return st.integers(int(math.ceil(p.low)), int(math.floor(high)))
    return st.floats(p.low, high, allow_nan=False, allow_infinity=False)


def family_parameters(family: str, caps: dict | None = None, **fixed) -> st.SearchStrategy:
    """Parameter dicts of ``family``: each drawn as its default or over its range.

    ``fixed`` values (a value or a strategy) replace a parameter's draw; size parameters are
    drawn up to ``caps`` (default ``SMALL``). A None entry means "the default" (``make``
    resolves it, so a default that depends on other parameters stays consistent).
    """
    spec = family_params(family)
    caps = SMALL if caps is None else caps
    unknown = sorted(set(fixed) - set(spec))
    if unknown:
        raise InvalidMDPError(f"unknown parameter {unknown[0]!r} for family {family!r}; "
                              f"allowed: {', '.join(spec)}")
    parts = {}
    for key, p in spec.items():
        if key in fixed:
            value = fixed[key]
            parts[key] = value if isinstance(value, st.SearchStrategy) else st.just(value)
        elif key in caps:
            parts[key] = _param_strategy(p, caps[key])
        else:
            parts[key] = st.one_of(st.none(), _param_strategy(p))
    return st.fixed_dictionaries(parts)


def cached_instance(family: str, params: tuple, seed: int) -> LinearMDP:
    """The instance of ``family`` at ``params`` (``frozen_params``) and ``seed``, built once."""
    return _instance_of_definition(family, _definition(family), params, seed)


def cached_plan(family: str, params: tuple, seed: int):
    """The exact plan (``optimal_values``) of ``cached_instance(family, params, seed)``."""
    return _plan_of_definition(family, _definition(family), params, seed)


def _definition(family: str):
    """Which definition ``family`` names now (its builder, hashed by identity): a family
    registered again under the same name (a test, a notebook) must not get the instances
    cached for the old one."""
    return family_entry(family).build


@functools.lru_cache(maxsize=64)
def _instance_of_definition(family: str, definition, params: tuple, seed: int) -> LinearMDP:
    return make(family, seed=seed, **{k: v for k, v in params if v is not None})


@functools.lru_cache(maxsize=64)
def _plan_of_definition(family: str, definition, params: tuple, seed: int):
    return optimal_values(_instance_of_definition(family, definition, params, seed))


def frozen_params(params: dict) -> tuple:
    """``params`` as a hashable key of ``cached_instance`` (sorted items; None = default)."""
    return tuple(sorted(params.items()))


@st.composite
def instances(draw, family: str, caps: dict | None = None, **fixed) -> LinearMDP:
    """Members of ``family`` over its parameter ranges (``family_parameters``) and seeds.

    Parameter combinations the family refuses (``InvalidMDPError``) are rejected; a defect of
    the family itself (``FamilyDefect``: off the simplex, not differentiable, ...) is raised.
    """
    params = draw(family_parameters(family, caps, **fixed))
    seed = draw(st.integers(0, 2**31 - 1))
    try:
        return cached_instance(family, frozen_params(params), seed)
    except FamilyDefect:
        raise
    except InvalidMDPError:
        hypothesis.reject()


def states(mdp: LinearMDP) -> st.SearchStrategy:
    return st.integers(0, mdp.n_states - 1)


def actions(mdp: LinearMDP) -> st.SearchStrategy:
    """Actions in the box ``[-1, 1]^m`` (Hypothesis favours the faces and corners)."""
    m = mdp.action_dim
    return st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=m, max_size=m) \
        .map(lambda v: np.array(v, dtype=np.float64))


def weights(mdp: LinearMDP, plan=None, optimal_only: bool = False) -> st.SearchStrategy:
    """Weight vectors (d,): the optimal Q-weights w*_h of the instance (first, so shrinking
    goes there) or, unless ``optimal_only``, uniform in [-H, H]^d."""
    plan = optimal_values(mdp) if plan is None else plan
    optimal = st.integers(0, mdp.horizon - 1).map(lambda h: plan.Q_weights[h].copy())
    if optimal_only:
        return optimal
    H, d = mdp.horizon, mdp.feature_dim
    uniform = st.lists(st.floats(-H, H, allow_nan=False), min_size=d, max_size=d) \
        .map(lambda v: np.array(v, dtype=np.float64))
    return st.one_of(optimal, uniform)



# The design: DESIGN_POINTS scrambled-Sobol actions at every state of the instance (at most
# DESIGN_STATES of them) and the point Hypothesis drew are scored in one batched call; the
# REFINE worst pairs are refined by the local optimisers of ``points``; the worst is the
# finding.
DESIGN_POINTS = 64
DESIGN_STATES = 64
REFINE = 1


def draw_design(data, mdp: LinearMDP, x_drawn: int, a_drawn: np.ndarray, states=None):
    """(x (n,), a (n, m)): the drawn pair first, then DESIGN_POINTS scrambled-Sobol actions at
    each of ``states`` (default every state; at most DESIGN_STATES of them, the drawn one
    included), from a seed drawn from ``data`` (so Hypothesis replays and shrinks it)."""
    seed = data.draw(st.integers(0, 2**32 - 1), label="design seed")
    rng = np.random.default_rng(seed)
    states = np.arange(mdp.n_states) if states is None else np.asarray(states)
    if len(states) > DESIGN_STATES:
        others = rng.choice(states[states != x_drawn], DESIGN_STATES - 1, replace=False)
        states = np.concatenate([[x_drawn], others])
    design = design_actions(mdp.action_dim, DESIGN_POINTS, seed)
    x = np.concatenate([[x_drawn], np.repeat(states, DESIGN_POINTS)])
    a = np.concatenate([np.asarray(a_drawn)[None], np.tile(design, (len(states), 1))])
    return x, a


def lipschitz_candidates(data, mdp: LinearMDP, w: np.ndarray, L: np.ndarray, x_drawn: int,
                         a_drawn: np.ndarray, b_drawn: np.ndarray):
    """Where the L search looks: the segments from the drawn pair (``segment_starts``) at the
    drawn state, then the design (``draw_design``) at every state, each scored by its Hessian
    norm over the limit of L(x) (S,): (x (n,), starts (n, m), scores (n,))."""
    x, a = draw_design(data, mdp, x_drawn, a_drawn)
    seg = segment_starts(a_drawn, b_drawn)
    xs = np.concatenate([np.full(len(seg), x_drawn), x[1:]])
    starts = np.concatenate([seg, a[1:]])
    return xs, starts, hessian_norms(mdp, w, xs, starts) / lipschitz_limit(L[xs])


def worst_starts(scores: np.ndarray, x: np.ndarray, a: np.ndarray, k: int = REFINE):
    """The ``k`` pairs with the largest scores (NaN counts as largest; ties: the first, so the
    drawn pair at index 0 wins them): [(x, a)]."""
    order = np.argsort(-np.nan_to_num(scores, nan=np.inf), kind="stable")[:k]
    return [(int(x[i]), a[i]) for i in order]

"""The linear MDP container, the feature-map contract, and parameter checking.

A continuous-action linear MDP here has finite states ``S``, horizon ``H``, the action
box ``A = [-1, 1]^m`` and features ``phi(x, a)`` on the probability simplex of ``R^d``:

    P_h(x' | x, a) = sum_i phi_i(x, a) mu[h, i, x']        (mu[h, i] a distribution over S)
    r_h(x, a)      = phi(x, a) . theta[h]                   (theta[h] in [0, 1]^d)

so every ``Q_h(x, .) = phi(x, .)^T w`` and exact planning reduces to certified
maximisations of ``a -> phi(x, a)^T w`` over the box (see ``planning``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, NamedTuple

import numpy as np

from .errors import InvalidMDPError
from .noise import NONE, RewardNoise

ACTION_LOW, ACTION_HIGH = -1.0, 1.0


class ActionMaximum(NamedTuple):
    """Certified maximisation of ``a -> phi(x, a)^T w`` over the box, for each state.

    actions: (S, m) a maximiser candidate per state.
    values:  (S,)   ``phi(x, actions[x])^T w`` (the value actually attained).
    error:   (S,)   certified bound on ``max_a phi(x, a)^T w - values`` (>= 0).
    """

    actions: np.ndarray
    values: np.ndarray
    error: np.ndarray


def rounding_error(values: np.ndarray, scale: float) -> np.ndarray:
    """Bound on float64 rounding in a d-term dot product of magnitude ``scale``.

    Closed-form maximisers are exact up to rounding; this is what they report as error,
    so ``gap_bound`` is never a bare zero.
    """
    return 64.0 * np.finfo(np.float64).eps * (np.abs(values) + scale)


class FeatureMap:
    """The action-dependent part of a family: ``phi`` and its certified maximiser.

    Subclasses implement, for state indices ``x`` (int array (...,)) and actions
    ``a`` ((..., m), inside the box):

    * ``features(x, a, xp=np) -> (..., d)`` on the simplex. Written with array
      functions common to numpy and ``jax.numpy`` so the agent can pass ``xp=jnp``
      and differentiate it.
    * ``jacobian(x, a) -> (..., d, m)``: ``d phi / d a``, analytic.
    * ``maximize(w, states=None) -> ActionMaximum`` for a weight ``w`` (d,): certified.
    * ``lipschitz_bound(w, x=None, xp=np) -> (S,)`` (or (...,) for states ``x``): an
      analytic ``L`` with ``||grad_a Q(x,a) - grad_a Q(x,b)|| <= L ||a - b||`` on the box,
      ``Q = phi^T w``. Array-generic like ``features``, so an agent can use it under jit.
    * ``pl_constant(w, x=None, xp=np) -> (S,)`` (only families that claim PL): analytic
      ``mu`` with ``1/2 ||grad Q||^2 >= mu (max Q - Q)``; 0 where the sign condition fails.
    """

    n_states: int
    feature_dim: int
    action_dim: int
    claims_pl: bool = False

    def features(self, x, a, xp=np):  # pragma: no cover - interface
        raise NotImplementedError

    def jacobian(self, x, a):  # pragma: no cover - interface
        raise NotImplementedError

    def maximize(self, w: np.ndarray, states: np.ndarray | None = None) -> ActionMaximum:  # pragma: no cover
        raise NotImplementedError

    def lipschitz_bound(self, w, x=None, xp=np):  # pragma: no cover - interface
        raise NotImplementedError

    def pl_constant(self, w, x=None, xp=np):
        raise NotImplementedError(f"{type(self).__name__} does not claim the PL inequality")

    def _states(self, x, xp):
        """All states when ``x`` is None, else ``x`` as an index array."""
        return xp.arange(self.n_states) if x is None else x

    def q_value(self, x, a, w):
        """``Q(x, a) = phi(x, a)^T w``: x (...,), a (..., m), w (d,) -> (...,)."""
        return self.features(x, a) @ w

    def q_gradient(self, x, a, w):
        """``grad_a Q(x, a)``: x (...,), a (..., m), w (d,) -> (..., m)."""
        return np.einsum("...dm,d->...m", self.jacobian(x, a), w)


@dataclasses.dataclass(frozen=True, eq=False)
class LinearMDP:
    """A finite-state, continuous-action, finite-horizon linear MDP.

    Attributes:
        family: the family name it was made by (``synthetic_mdps.FAMILIES``).
        params: every parameter used to make it, defaults filled in, seed included.
        theta: (H, d) float64 in [0, 1]; ``r_h(x, a) = phi(x, a) . theta[h]``.
        mu: (H, d, S) float64; ``mu[h, i]`` is a distribution over next states.
        initial_state: the state every episode starts in.
        feature_map: the ``FeatureMap`` giving ``phi`` and its maximiser.
        reward_noise: what an agent observes besides the mean reward (``noise``); it changes
            no value, only the observations. ``params`` records it when it is not "none".
    """

    family: str
    params: Mapping[str, Any]
    theta: np.ndarray
    mu: np.ndarray
    initial_state: int
    feature_map: FeatureMap
    reward_noise: RewardNoise = NONE

    @property
    def horizon(self) -> int:
        return self.theta.shape[0]

    @property
    def feature_dim(self) -> int:
        return self.theta.shape[1]

    @property
    def n_states(self) -> int:
        return self.mu.shape[2]

    @property
    def action_dim(self) -> int:
        return self.feature_map.action_dim

    def features(self, x, a, xp=np):
        """``phi(x, a)``: x int array (...,), a (..., m) -> (..., d) on the simplex."""
        return self.feature_map.features(x, a, xp=xp)

    def rewards(self, h: int, x, a) -> np.ndarray:
        """``r_h(x, a)``, h 0-based: x (...,), a (..., m) -> (...,)."""
        return self.features(x, a) @ self.theta[h]

    def transition(self, h: int, x, a) -> np.ndarray:
        """``P_h(. | x, a)``, h 0-based: x (...,), a (..., m) -> (..., S)."""
        return self.features(x, a) @ self.mu[h]

    def describe(self) -> str:
        return (f"{self.family}: S={self.n_states} d={self.feature_dim} "
                f"m={self.action_dim} H={self.horizon} x1={self.initial_state}"
                + ("" if self.reward_noise.kind == "none" else
                   f" reward_noise={self.reward_noise.spec}"))


# ---------------------------------------------------------------------------
# Family parameters: declared once, checked with one-line errors.


@dataclasses.dataclass(frozen=True)
class Param:
    """One family parameter: its default, its allowed closed range and its meaning.

    ``default`` may be a callable of the already-resolved parameters (so a default can
    depend on, say, the horizon), or None for a parameter the caller must give (``required``;
    e.g. the budget a budget-scaled family is built for). ``integer`` parameters refuse
    non-integral values. ``high_open``: the range is [low, high) (``describe_range`` says so).
    ``recorded_at_default`` False: a parameter added to a family after results were stored;
    ``make`` leaves it out of the instance's recorded ``params`` while it has its
    (non-callable) default, so the parameters, and the store's config hashes, of earlier
    instances are unchanged.
    """

    default: Any
    low: float
    high: float
    doc: str
    integer: bool = False
    high_open: bool = False
    recorded_at_default: bool = True

    @property
    def required(self) -> bool:
        return self.default is None

    def describe_range(self, name: str) -> str:
        kind = "an integer" if self.integer else "a number"
        return f"{name} must be {kind} in [{self.low:g}, {self.high:g}{')' if self.high_open else ']'}"


def resolve_params(family: str, spec: Mapping[str, Param], given: Mapping[str, Any]) -> dict:
    """Fill defaults and check ranges; raise ``InvalidMDPError`` naming the parameter.

    Parameters are resolved in the order of ``spec``, so a callable default sees the
    ones before it.
    """
    unknown = sorted(set(given) - set(spec))
    if unknown:
        raise InvalidMDPError(
            f"unknown parameter {unknown[0]!r} for family {family!r}; "
            f"allowed: {', '.join(spec)}")
    out: dict[str, Any] = {}
    for name, p in spec.items():
        value = given.get(name)
        if value is None and p.required:
            raise InvalidMDPError(f"{family}: {name} is required ({p.doc}); "
                                  f"{p.describe_range(name)}")
        if value is None:
            value = p.default(out) if callable(p.default) else p.default
        out[name] = _checked_value(family, name, p, value)
    return out


def _checked_value(family: str, name: str, p: Param, value: Any):
    # A number, never a string that looks like one: a sweep file's n_states = "5" is refused,
    # not coerced (the command line converts its strings before they get here).
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidMDPError(f"{family}: {p.describe_range(name)}, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or not (p.low <= number <= p.high) or \
            (p.high_open and number == p.high):
        raise InvalidMDPError(f"{family}: {p.describe_range(name)}, got {value!r}")
    if p.integer:
        if number != int(number) or isinstance(value, bool):
            raise InvalidMDPError(f"{family}: {p.describe_range(name)}, got {value!r}")
        return int(number)
    return number


def require(condition: bool, message: str) -> None:
    """Raise ``InvalidMDPError(message)`` unless ``condition``."""
    if not condition:
        raise InvalidMDPError(message)


def size_params(*, states=(1, 100_000, 20), dim=(2, 512, 8), actions=(1, 8, 2),
                horizon=(1, 1000, 10)) -> dict[str, Param]:
    """The four size parameters every family takes, with family-specific ranges."""
    return {
        "n_states": Param(states[2], states[0], states[1], "number of states S", integer=True),
        "feature_dim": Param(dim[2], dim[0], dim[1], "feature dimension d", integer=True),
        "action_dim": Param(actions[2], actions[0], actions[1], "action dimension m; A = [-1, 1]^m",
                            integer=True),
        "horizon": Param(horizon[2], horizon[0], horizon[1], "horizon H", integer=True),
    }


def box_vertices(m: int) -> np.ndarray:
    """All ``2^m`` vertices of ``[-1, 1]^m``: (2^m, m)."""
    grid = np.array(np.meshgrid(*([[-1.0, 1.0]] * m), indexing="ij"))
    return grid.reshape(m, -1).T.copy()

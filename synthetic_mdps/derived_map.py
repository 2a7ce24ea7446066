"""The feature map derived from a user family's ``features`` (JAX Jacobians, measured curvature,
certified maximiser) and the checks every new instance of it passes (``probe``); the module
docstring of ``synthetic_mdps.user_family`` says what is derived and how."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .certified_max import certified_maximize
from .core import ActionMaximum, FeatureMap, box_vertices
from .errors import FamilyDefect, call_family

# Attributes of DerivedFeatureMap itself; an instance array may not take these names.
_RESERVED_ARRAYS = ("family", "n_states", "feature_dim", "action_dim", "claims_pl",
                    "measured_curvature", "array_names")
SIMPLEX_TOLERANCE = 1e-9
MEASURE_SAFETY = 2.0          # K(x) = MEASURE_SAFETY * the largest sampled curvature
MEASURE_SAMPLES = 256


# ---------------------------------------------------------------------------------------------
# JAX-derived pieces. Compiled once per family and argument shapes; batches are padded to a
# power of four (at least 64) so the branch and bound's varying batch sizes reuse a handful of
# programs (each compile costs ~0.3 s; a padded evaluation costs far less).

_COMPILED: dict[int, dict] = {}


def _jax():
    import jax
    import jax.numpy as jnp
    return jax, jnp


def _compiled(family) -> dict:
    key = id(family)
    if key not in _COMPILED:
        jax, jnp = _jax()

        def one(arrays, x, a):                                   # phi at one point: (d,)
            return family.features(arrays, x, a, jnp)

        def q_and_grad(arrays, x, a, w):
            # Q at each point depends only on that point's action, so the gradient of the sum
            # is every point's gradient (vmap makes that true whatever the batch code does).
            q = lambda b: jax.vmap(one, in_axes=(None, 0, 0))(arrays, x, b) @ w
            value, pullback = jax.vjp(q, a)
            return value, pullback(jnp.ones_like(value))[0]

        jacobian = jax.vmap(jax.jacfwd(one, argnums=2), in_axes=(None, 0, 0))
        hessian = jax.vmap(jax.hessian(one, argnums=2), in_axes=(None, 0, 0))

        def curvature(arrays, x, a):                             # sum_i ||Hess phi_i||_2: (n,)
            h = hessian(arrays, x, a)                            # (n, d, m, m)
            h = 0.5 * (h + jnp.swapaxes(h, -1, -2))
            return jnp.abs(jnp.linalg.eigvalsh(h)).max(axis=-1).sum(axis=-1)

        _COMPILED[key] = dict(q_and_grad=jax.jit(q_and_grad), jacobian=jax.jit(jacobian),
                              curvature=jax.jit(curvature), family=family)
    return _COMPILED[key]


def _padded_call(fn, arrays, x, a, *rest):
    """``fn(arrays, x, a, *rest)`` on flattened, power-of-four padded batches, as numpy."""
    jax, _ = _jax()
    a = np.asarray(a, dtype=np.float64)
    lead = a.shape[:-1]
    x = np.broadcast_to(np.asarray(x), lead).reshape(-1)
    a = a.reshape(-1, a.shape[-1])
    n = len(x)
    size = 64
    while size < n:
        size *= 4
    xp_, ap = np.zeros(size, dtype=np.int64), np.zeros((size, a.shape[1]))
    xp_[:n], ap[:n] = x, a
    with jax.enable_x64(True):
        out = fn(arrays, xp_, ap, *rest)
        out = jax.tree_util.tree_map(lambda v: np.asarray(v)[:n], out)
    return jax.tree_util.tree_map(lambda v: v.reshape(lead + v.shape[1:]), out)


class DerivedFeatureMap(FeatureMap):
    """The ``FeatureMap`` of a ``Family`` instance: phi as written, the rest derived.

    The instance's arrays are attributes (so ``lmclsvi``'s compiled programs take them as
    arguments, as they do a built-in family's); ``array_names`` lists them.
    """

    def __init__(self, family, arrays: Mapping[str, Any], n_states: int,
                 feature_dim: int, action_dim: int):
        self.family = family
        self.n_states, self.feature_dim, self.action_dim = n_states, feature_dim, action_dim
        self.claims_pl = family.pl is not None
        names = []
        for key, value in arrays.items():
            if not isinstance(key, str) or not key.isidentifier() or key.startswith("_") \
                    or key in _RESERVED_ARRAYS:
                raise FamilyDefect(f"family {family.name!r}: draw returned an array named "
                                      f"{key!r}; names must be identifiers, not start with '_', "
                                      f"and not be one of {', '.join(_RESERVED_ARRAYS)}")
            try:
                array = np.asarray(value)
            except Exception:  # noqa: BLE001
                array = np.asarray(None, dtype=object)
            if array.dtype.kind not in "biuf":
                raise FamilyDefect(f"family {family.name!r}: draw returned {key!r} that is not "
                                      f"a numeric array ({type(value).__name__})")
            setattr(self, key, array.astype(np.float64) if array.dtype.kind == "f" else array)
            names.append(key)
        self.array_names = tuple(names)
        if family.lipschitz == "measure":
            self.measured_curvature = measure_curvature(self)

    def arrays(self) -> dict:
        """The instance's arrays by name (numpy, or traced inside an ``lmclsvi`` program)."""
        return {k: getattr(self, k) for k in self.array_names}

    def _host_arrays(self) -> dict:
        return {k: np.asarray(v) for k, v in self.arrays().items()}

    def features(self, x, a, xp=np):
        return self.family.features(self.arrays(), x, a, xp)

    def jacobian(self, x, a):
        return _padded_call(_compiled(self.family)["jacobian"], self._host_arrays(), x, a)

    def q_and_gradient(self, x, a, w):
        """(Q (...,), grad_a Q (..., m)) by one vjp of the features."""
        return _padded_call(_compiled(self.family)["q_and_grad"], self._host_arrays(), x, a,
                            np.asarray(w, dtype=np.float64))

    def q_gradient(self, x, a, w):
        return self.q_and_gradient(x, a, w)[1]

    def lipschitz_bound(self, w, x=None, xp=np):
        x = self._states(x, xp)
        if self.family.lipschitz == "measure":
            return 0.5 * (w.max() - w.min()) * xp.asarray(self.measured_curvature)[x]
        return self.family.lipschitz(self.arrays(), w, x, xp)

    def pl_constant(self, w, x=None, xp=np):
        if self.family.pl is None:
            return super().pl_constant(w, x, xp)
        return self.family.pl(self.arrays(), w, self._states(x, xp), xp)

    def maximize(self, w, states=None):
        states = np.arange(self.n_states) if states is None else np.asarray(states)
        w = np.asarray(w, dtype=np.float64)
        if self.family.maximize == "certified":
            L = _claimed(self, "lipschitz", self.lipschitz_bound(w, states), len(states))
            tol = self.family.tolerance * (1.0 + np.abs(w).max(initial=0.0))

            def evaluate(idx, a, half):
                q, g = self.q_and_gradient(states[idx], a, w)
                return q, g, None

            actions, found, error = certified_maximize(
                evaluate, n_problems=len(states), dim=self.action_dim, lipschitz=L,
                tolerance=tol)
        else:
            out = call_family(self.family.name, "maximize", self.family.maximize,
                              self._host_arrays(), w, states)
            if not (isinstance(out, tuple) and len(out) == 2):
                raise FamilyDefect(f"family {self.family.name!r}: maximize must return "
                                      f"(actions, error)")
            actions = np.asarray(out[0], dtype=np.float64)
            error = _claimed(self, "maximize error", out[1], len(states))
            if actions.shape != (len(states), self.action_dim) or not np.all(np.isfinite(actions)) \
                    or np.abs(actions).max(initial=0.0) > 1.0:
                raise FamilyDefect(f"family {self.family.name!r}: maximize returned actions of "
                                      f"shape {actions.shape}, expected {(len(states), self.action_dim)} "
                                      f"finite and inside [-1, 1]^{self.action_dim}")
            found = None
        values = self.q_value(states, actions, w)
        if found is not None:
            # The search compared JAX's values; report numpy's, and add their difference.
            error = error + np.abs(found - values)
        return ActionMaximum(actions, values, np.asarray(error, dtype=np.float64))


def _claimed(fm: DerivedFeatureMap, what: str, value, n: int) -> np.ndarray:
    """A claimed per-state constant as a finite (n,) array >= 0, or one line naming the family."""
    try:
        out = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,))
    except (TypeError, ValueError):
        out = None
    if out is None or not np.all(np.isfinite(out)) or np.any(out < 0):
        shown = np.array2string(np.asarray(value, dtype=object).ravel()[:4], separator=", ")
        raise FamilyDefect(f"family {fm.family.name!r}: {what} must give {n} finite "
                              f"numbers >= 0, got {shown}")
    return out


def _probe_actions(m: int, rng: np.random.Generator, n_random: int) -> np.ndarray:
    vertices = box_vertices(m) if m <= 8 else rng.choice([-1.0, 1.0], size=(256, m))
    return np.concatenate([np.zeros((1, m)), vertices, rng.uniform(-1, 1, (n_random, m))])


def measure_curvature(fm: DerivedFeatureMap) -> np.ndarray:
    """K(x) (S,): MEASURE_SAFETY times the largest sampled ``sum_i ||Hess_a phi_i(x, a)||_2``."""
    rng = np.random.default_rng(0)                  # the same probe points for every instance
    actions = _probe_actions(fm.action_dim, rng, MEASURE_SAMPLES)
    S = fm.n_states
    x = np.repeat(np.arange(S), len(actions))
    a = np.tile(actions, (S, 1))
    try:
        curv = _padded_call(_compiled(fm.family)["curvature"], fm._host_arrays(), x, a)
    except Exception as err:  # noqa: BLE001 - reported as the family's problem
        raise _not_differentiable(fm.family, err) from None
    curv = curv.reshape(S, len(actions))
    if not np.all(np.isfinite(curv)):
        raise FamilyDefect(f"family {fm.family.name!r}: features has a non-finite second "
                              f"derivative in a (needed for lipschitz='measure')")
    return MEASURE_SAFETY * curv.max(axis=1)


def _not_differentiable(family, err: Exception) -> FamilyDefect:
    first = (str(err).strip().splitlines() or [""])[0][:200]
    return FamilyDefect(f"family {family.name!r}: features is not differentiable by JAX "
                           f"(write it with the xp functions it is given): "
                           f"{type(err).__name__}: {first}")


def probe(fm: DerivedFeatureMap) -> None:
    """Check a new instance's features and claims at probe points; one line on failure.

    At the centre, the vertices and 8 random actions of up to 64 states: phi has shape
    (n, d), is finite and on the simplex; its Jacobian by JAX is finite; the claimed L (and mu)
    at two weights are finite numbers >= 0, one per state.
    """
    family, S, d, m = fm.family, fm.n_states, fm.feature_dim, fm.action_dim
    rng = np.random.default_rng(1)
    actions = _probe_actions(m, rng, 8)
    states = np.arange(min(S, 64))
    x = np.repeat(states, len(actions))
    a = np.tile(actions, (len(states), 1))
    phi = call_family(family.name, "features", fm.features, x, a)
    phi = np.asarray(phi)
    if phi.shape != (len(x), d):
        raise FamilyDefect(f"family {family.name!r}: features returns shape {phi.shape} for "
                              f"{len(x)} points, expected {(len(x), d)}")
    sums = phi.sum(axis=1)
    bad = ~np.all(np.isfinite(phi), axis=1) | (phi.min(axis=1) < -SIMPLEX_TOLERANCE) \
        | (np.abs(sums - 1.0) > SIMPLEX_TOLERANCE)
    if bad.any():
        n = int(np.argmax(bad))
        raise FamilyDefect(f"family {family.name!r}: features leaves the simplex at x={x[n]}, "
                              f"a={np.array2string(a[n], precision=3)}: sum {sums[n]:.12g}, "
                              f"min {phi[n].min():.3g}")
    try:
        jac = fm.jacobian(x, a)
    except Exception as err:  # noqa: BLE001
        raise _not_differentiable(family, err) from None
    if jac.shape != (len(x), d, m) or not np.all(np.isfinite(jac)):
        n = int(np.argmax(~np.all(np.isfinite(jac.reshape(len(x), -1)), axis=1)))
        raise FamilyDefect(f"family {family.name!r}: features has a non-finite derivative "
                              f"in a at x={x[n]}, a={np.array2string(a[n], precision=3)}")
    for w in (np.linspace(0.0, 1.0, d), rng.uniform(-1.0, 1.0, d)):
        _claimed(fm, "lipschitz",
                 call_family(family.name, "lipschitz", fm.lipschitz_bound, w, states), len(states))
        if family.pl is not None:
            _claimed(fm, "pl", call_family(family.name, "pl", fm.pl_constant, w, states),
                     len(states))

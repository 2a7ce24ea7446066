"""Our tests' family members: ``synthetic_mdps.testing.instances`` with small per-family draws.

Only the sizes and the parameters a test needs vary; every other parameter is its default
(the PL tests rely on the default transition_sensitivity certifying PL for w*).
"""

from hypothesis import strategies as st

import synthetic_mdps as sm
from synthetic_mdps import testing
from synthetic_mdps.families.lower_bound import smallest_budget

# Every built-in family, from the registry: a family added there is property-tested at once,
# at the default sizes below unless it needs others.
BUILTIN = sm.registry.BUILTIN_NAMES
MAX_ACTION_DIM = {"multimodal": 3, "random": 2}     # branch and bound stays quick there; 4 else
_EVEN_DIM = st.integers(1, 6).map(lambda k: 2 * k)
DRAWN = {
    "pl-bump": dict(feature_dim=_EVEN_DIM),
    "pl-quadratic": dict(feature_dim=_EVEN_DIM),
    "multimodal": dict(feature_dim=_EVEN_DIM, bandwidth=st.floats(0.2, 1.0),
                       tolerance=1e-6),                 # keeps branch and bound quick at m = 3
    "random": dict(feature_dim=_EVEN_DIM, tolerance=1e-6),
    "chain": dict(n_states=st.integers(2, 10), sharpness=st.floats(2.0, 6.0)),
    # needs 3m + 1 <= d for every m <= 4. The PL certificate needs Theta (1 + o) + |omega| < pi
    # (|omega| <= ~0.3 at the default margin): with Theta <= 1.5 every offset o <= 0.69 keeps
    # the family's PL claim for every Q*_h.
    "pl-curved": dict(feature_dim=st.integers(13, 16), arc_half_width=st.floats(0.05, 1.5),
                      state_weight_max=st.floats(0.0, 0.9), optimum_offset=st.floats(0.0, 0.69)),
    # needs 3m + 2 <= d for every m <= 4. PL for every Q*_h needs Theta (1 + o_max) +
    # |omega*| < pi, and |omega*| stays under about 0.8 at the default rewards and
    # transitions: Theta <= 1.2 and o_max <= 0.6 keep Theta (1 + o_max) <= 1.92.
    "pl-rotated": dict(feature_dim=st.integers(14, 16), arc_half_width=st.floats(0.05, 1.2),
                       state_rotation=st.floats(0.0, 0.6)),
}

# The parameters a family requires (no default), as the tests give them for its default member.
REQUIRED = {"lower-bound": {"budget_episodes": 4000}}


def default_params(family: str) -> dict:
    """What ``sm.make(family, seed)`` needs besides the defaults: {} for most families."""
    return dict(REQUIRED.get(family, {}))


# The families whose default member claims PL (its feature map's ``claims_pl``): what the PL
# properties are tested on.
PL_FAMILIES = tuple(f for f in BUILTIN
                    if sm.make(f, seed=0, **default_params(f)).feature_map.claims_pl)


@st.composite
def _lower_bound(draw):
    """lower-bound: S = 2, d = 2m + 1, H >= 2, K above its smallest budget (coupled sizes, so
    drawn here rather than over the independent ranges ``testing.instances`` uses)."""
    m, H = draw(st.integers(1, MAX_ACTION_DIM.get("lower-bound", 4))), draw(st.integers(2, 5))
    c, delta = draw(st.floats(0.01, 10.0)), draw(st.floats(1e-3, 0.5))
    K = smallest_budget(c, m, delta) + draw(st.integers(0, 10_000))
    return sm.make("lower-bound", seed=draw(st.integers(0, 2**31 - 1)), feature_dim=2 * m + 1,
                   horizon=H, budget_episodes=K, gap_scale=c, base_probability=delta)


def member(name):
    """``testing.instances`` of ``name``: S <= 8, m <= MAX_ACTION_DIM, H <= 5, the rest as DRAWN
    or the default."""
    if name == "lower-bound":
        return _lower_bound()
    spec = sm.family_params(name)
    caps = dict(n_states=8, feature_dim=12, action_dim=MAX_ACTION_DIM.get(name, 4), horizon=5)
    fixed = {k: None for k in spec if k not in caps}
    fixed.update(DRAWN.get(name, {}))
    return testing.instances(name, caps=caps, **fixed)


def family_instances(families=BUILTIN):
    return st.sampled_from(families).flatmap(member)

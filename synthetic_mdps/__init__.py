"""Continuous-action linear MDPs with certified exact planning.

    import synthetic_mdps as sm
    mdp = sm.make("pl-bump", seed=0, n_states=20, feature_dim=8, action_dim=2, horizon=10)
    sm.validate(mdp)
    plan = sm.optimal_values(mdp)          # plan.V, plan.Q_weights, plan.actions, plan.gap_bound
    V = sm.policy_values(mdp, plan.actions)
    sm.policy_regret(mdp, lambda h, x: plan.actions[h, x])   # exact regret of any (h, x) -> a

As Gymnasium environments: ``gymnasium.make("synthetic_mdps/pl-bump-v0", **family_params)``
after ``import synthetic_mdps`` (which registers the ids when gymnasium is installed; the core
package does not need it).

Families (``sm.FAMILIES``): ``pl-bump`` (PL with analytic mu and L), ``multimodal`` (several
local maxima; PL fails), ``chain`` (hard exploration), ``random`` (random linear MDP),
``pl-quadratic`` (PL; argmax moves with w), ``pl-curved`` (PL; constant-norm arcs, the
sqrt(T) regime of a fixed instance), ``lower-bound`` (hypercube lower-bound instances scaled
for a budget K: the worst-case d and H dependence; needs ``budget_episodes``) and
``pl-rotated`` (PL; the arcs turned per state: an RL test bed whose optimum depends on the state
and whose myopic policy loses). ``synthetic_mdps.hardness`` gives an instance's exact hardness
diagnostics (what the policies that do not learn lose).
``sm.family_doc(name)`` gives each family's construction and guarantees. Other packages add
families (``sm.Family``: write phi, state the claims; entry-point group
``synthetic_mdps.families``); ``synthetic_mdps.testing`` property-tests any family's claims with
Hypothesis (docs/user-families.md).
"""

from .constants import (ConstantCheck, MeasuredConstants, check_constants, measure_constants,
                        pl_condition_number)
from .core import ActionMaximum, FeatureMap, InvalidMDPError, LinearMDP, Param, size_params
from .planning import Plan, optimal_values, policy_values
from .registry import (COMMON_OPTIONS, family_doc, family_params, family_source, families, make,
                       plugin_errors, register_family, unregister_family)
from .regret import policy_regret, policy_table
from .user_family import Family
from .validate import validate

__all__ = [
    "FAMILIES", "COMMON_OPTIONS", "make", "validate", "optimal_values", "policy_values", "family_doc",
    "family_params", "InvalidMDPError", "LinearMDP", "FeatureMap", "ActionMaximum", "Plan",
    "measure_constants", "check_constants", "MeasuredConstants", "ConstantCheck",
    "pl_condition_number", "policy_regret", "policy_table", "Family", "Param", "size_params",
    "families", "family_source", "register_family", "unregister_family", "plugin_errors",
]


def __getattr__(attr: str):
    # sm.FAMILIES: every registered family, plugins included (loaded on first use).
    if attr == "FAMILIES":
        return families()
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")


# The Gymnasium ids (synthetic_mdps/<family>-v0) exist after `import synthetic_mdps` wherever
# gymnasium is installed; without it only synthetic_mdps.gym_env says what to install.
try:
    from . import gym_env as _gym_env  # noqa: F401,E402
except ImportError as _err:
    if "needs gymnasium" not in str(_err):
        raise

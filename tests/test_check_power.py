"""The claim search of ``lmclsvi mdp check`` against known answers: the planted-error panel's
constants are the closed forms its docstring states (dense grids), planted errors are found
and their honest (tight) twins are not, ratios near an optimum are not rounding noise, PL is
checked at the w's where pl_constant(w) claims, and a claim that cannot be evaluated is
'not checked' or bad input, never 'holds'."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import synthetic_mdps as sm
from lab.cli import main
from synthetic_mdps import testing
from synthetic_mdps.errors import FamilyDefect
from synthetic_mdps.testing import planted
from synthetic_mdps.testing.points import hessian_norms, pl_scores

ex = pytest.importorskip("example_families", reason="make .venv/.installed-dev installs it")




def _grid(m, n):
    axis = np.linspace(-1, 1, n)
    return np.stack(np.meshgrid(*([axis] * m), indexing="ij"), -1).reshape(-1, m)


# ---------------------------------------------------------------------------------------------
# The panel's constants are what its docstring says

@pytest.mark.parametrize("where", ["corner", "interior"])
@pytest.mark.parametrize("m", [1, 2])
def test_radial_pl_has_the_closed_form_ratio_and_fails_on_5_percent(registered, where, m):
    name = registered(planted.radial_pl(where, m))
    twin = registered(planted.radial_pl(where, m, honest=True))
    mdp, honest = (sm.make(n, seed=0, n_states=2, feature_dim=3, horizon=1) for n in (name, twin))
    fm, shape = mdp.feature_map, planted._pl_shape(where, m)
    grid = _grid(m, 2001 if m == 1 else 301)
    x = 0
    w = (fm.q[x] - fm.p[x]) / ((fm.q[x] - fm.p[x]) ** 2).sum()        # kappa = 1 at x
    kappa = (fm.q[x] - fm.p[x]) @ w
    q, g = fm.q_and_gradient(np.full(len(grid), x), grid, w)
    gap = mdp.feature_map.maximize(w).values[x] - q
    far = gap > 1e-6 * kappa                                          # away from rounding
    ratio = 0.5 * (g[far] ** 2).sum(-1) / gap[far]                    # Q's PL ratio
    r = np.linalg.norm(grid[far] - shape.c, axis=1)
    np.testing.assert_allclose(ratio, kappa * planted._pl_n(shape, r, np) ** 2 / shape.Z,
                               rtol=1e-6)
    assert ratio.min() == pytest.approx(kappa / shape.Z / planted.DEPTH, rel=1e-6)
    mu, mu_true = fm.pl_constant(w)[x], kappa / shape.Z / planted.DEPTH
    assert mu == pytest.approx(planted.DEPTH * mu_true) and ratio.min() >= mu_true * (1 - 1e-9)
    hw = honest.feature_map.q[x] - honest.feature_map.p[x]            # the twin claims mu_true
    assert honest.feature_map.pl_constant(hw)[x] == pytest.approx(hw @ hw / shape.Z / 1.5)
    fails = pl_scores(mdp, w, fm.pl_constant(w), fm.maximize(w).values,
                      np.full(len(grid), x), grid) > 1
    assert 0.04 < fails.mean() <= 0.051                                # a localised error
    assert np.all(r[ratio < mu * (1 - 1e-6)] < shape.r_b)              # only inside its disc


@pytest.mark.parametrize("where", ["corner", "interior"])
@pytest.mark.parametrize("m", [1, 2])
def test_radial_l_has_its_largest_curvature_on_the_cap_only(registered, where, m):
    name = registered(planted.radial_l(where, m))
    twin = registered(planted.radial_l(where, m, honest=True))
    mdp, honest = (sm.make(n, seed=1, n_states=1, feature_dim=3, horizon=1) for n in (name, twin))
    shape = planted._l_shape(where, m)
    w = mdp.feature_map.q[0] - mdp.feature_map.p[0]
    grid = _grid(m, 2001 if m == 1 else 201)
    hess = hessian_norms(mdp, w, np.zeros(len(grid), int), grid)
    L, L_true = mdp.feature_map.lipschitz_bound(w)[0], planted.DEPTH * (w @ w) / shape.Z
    assert L == pytest.approx(w @ w / shape.Z)
    hw = honest.feature_map.q[0] - honest.feature_map.p[0]            # the twin claims L_true
    assert honest.feature_map.lipschitz_bound(hw)[0] == pytest.approx(1.5 * hw @ hw / shape.Z)
    assert hess.max() == pytest.approx(L_true, rel=1e-5) and hess.max() <= L_true * (1 + 1e-6)
    rho = np.linalg.norm(grid - shape.p, axis=1)
    np.testing.assert_allclose(hess[rho > shape.r_b + 1e-3], L, rtol=1e-5)  # the bowl outside
    assert 0.02 < (hess > L * (1 + 1e-6)).mean() <= 0.052


def test_one_state_errors_break_only_state_13(registered):
    for claim in ("pl", "lipschitz"):
        mdp = sm.make(registered(planted.one_state(claim)), seed=0)
        fm, m = mdp.feature_map, mdp.action_dim
        w = np.linspace(-1.0, 1.0, mdp.feature_dim)
        kappa = (fm.q - fm.p) @ w                                    # the bowl's exact constants
        exact = np.maximum(kappa, 0) / (2 * m) if claim == "pl" else np.abs(kappa) / (2 * m)
        claimed = fm.pl_constant(w) if claim == "pl" else fm.lipschitz_bound(w)
        factor = np.where(np.arange(20) == planted.ONE_STATE,
                          planted.DEPTH if claim == "pl" else 1 / planted.DEPTH, 1.0)
        np.testing.assert_allclose(claimed, factor * exact, rtol=1e-12)
        assert mdp.n_states == planted.ONE_STATE_S


# ---------------------------------------------------------------------------------------------
# The search finds planted errors and passes their tight twins

@pytest.mark.parametrize("row", [r for r in planted.panel() if r.family.name in (
    "planted-pl-interior-m2", "honest-pl-interior-m2", "planted-l-interior-m1",
    "honest-l-interior-m1", "planted-pl-one-state", "honest-pl-one-state")],
    ids=lambda r: r.family.name)
def test_a_planted_error_is_found_and_its_honest_twin_holds(registered, row):
    name = registered(row.family)
    result, = testing.check_family(name, seed=3, max_examples=8, claims=(row.claim,))
    if row.honest:
        assert result.violation is None and result.worst.ratio <= 1.0, result.worst
        assert result.worst.ratio > 0.99                            # the twin's claim is tight
    else:
        assert result.violation is not None, result.worst
        v = result.violation
        assert v.violated and v.ratio > 1.0 and (" < mu " in v.text or " > L = " in v.text)


def test_the_ratio_near_an_optimum_is_not_rounding_noise():
    """At the maximiser both sides of PL are ~1e-17 or less: the raw ratio is noise (it was
    1e+159 on such points), the scale-aware one is far below 1."""
    mdp = sm.make("bowl", seed=0, n_states=3, feature_dim=4, action_dim=2, horizon=2)
    fm, plan = mdp.feature_map, sm.optimal_values(mdp)
    w = plan.Q_weights[0]
    x = int(np.argmax(fm.pl_constant(w)))
    a_star = plan.actions[0, x]
    for offset in (0.0, 1e-12, 1e-9):
        a = np.clip(a_star + offset, -1, 1)
        _, f = testing.pl_point(mdp, x, w, 2 * fm.pl_constant(w)[x], plan.V[0, x], a,
                                refine=False)
        assert not f.violated and -1e-6 < f.ratio < 1e-3, (offset, f)
    _, far = testing.pl_point(mdp, x, w, 2 * fm.pl_constant(w)[x], plan.V[0, x],
                              np.clip(a_star + 0.5, -1, 1), refine=False)
    assert far.violated and far.ratio == pytest.approx(2.0, rel=1e-4)   # mu claimed 2x


# ---------------------------------------------------------------------------------------------
# PL where pl_constant(w) claims it

def _pl_wrong_off_optimum(arrays, w, x, xp):
    # w*_h >= 0 entrywise (theta >= 0, mu V >= 0): right there, 1.5x too large at any w with a
    # negative entry, which the LMC iterates around w*_h have
    return ex.bowl_pl(arrays, w, x, xp) * (1.5 if w.min() < 0 else 1.0)


def test_pl_is_checked_at_weights_around_and_beyond_the_optimum(registered, capsys):
    name = registered(dataclasses.replace(ex.BOWL, name="bowl-off-optimum",
                                          pl=_pl_wrong_off_optimum))
    for seed in range(3):
        result, = testing.check_family(name, seed=seed, claims=("pl",))
        assert result.violation is not None, seed
        assert "w = w*_" not in result.violation.where or " xi" in result.violation.where
    honest, = testing.check_family("bowl", seed=0, max_examples=20, claims=("pl",))
    kinds = dict(honest.covers)
    assert honest.violation is None and set(kinds) == set(testing.family_check.COVERS)
    assert honest.checked == sum(kinds.values()) and honest.checked <= honest.examples
    assert main(["mdp", "check", "bowl", "--examples", "6"]) == 0
    line = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("  pl "))
    assert " with a claim; w: " in line and "holds" in line


@pytest.mark.parametrize("value, needle", [(np.nan, "nan"), (-1.0, "-1")])
def test_a_pl_constant_that_is_nan_or_negative_at_a_drawn_w_is_bad_input(registered, capsys,
                                                                         value, needle):
    def pl(arrays, w, x, xp):          # fine at w*_h >= 0 and the probe's weights (in [-1, 1]^d)
        return ex.bowl_pl(arrays, w, x, xp) + (value if w.min() < -1.0 else 0.0)
    name = registered(dataclasses.replace(ex.BOWL, name="bowl-bad-mu", pl=pl))
    with pytest.raises(FamilyDefect, match="pl_constant"):
        testing.check_family(name, claims=("pl",))
    assert main(["mdp", "check", name, "--mdp-n-states", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "'bowl-bad-mu'" in err
    assert "pl_constant" in err and needle in err


def test_a_claim_that_is_never_made_is_not_checked_rather_than_holding(registered, capsys):
    name = registered(dataclasses.replace(
        ex.BOWL, name="bowl-no-mu", pl=lambda arrays, w, x, xp: 0.0 * ex.bowl_pl(arrays, w, x, xp)))
    result, = testing.check_family(name, max_examples=5, claims=("pl",))
    assert result.violation is None and result.error.startswith("not checked, because ")
    assert main(["mdp", "check", name, "--examples", "3"]) == 0
    line = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("  pl "))
    assert "not checked, because pl_constant(w) was 0" in line and "holds" not in line


def test_a_budget_below_one_is_refused():
    for kwargs in (dict(max_examples=0), dict(max_examples=-3), dict(seconds=0.0),
                   dict(seconds=float("nan"))):
        with pytest.raises(sm.InvalidMDPError, match="max_examples|seconds"):
            testing.check_family("bowl", claims=("valid",), **kwargs)


def test_size_params_in_param_order_is_refused_with_the_order_named():
    for wrong in ((2, 1, 8), (1, 1, 8)):            # Param's (default, low, high) order
        with pytest.raises(sm.InvalidMDPError, match=r"size_params takes \(low, high, default\)"):
            dataclasses.replace(ex.BOWL, name="bowl-order",
                                params=sm.size_params(actions=wrong))


# ---------------------------------------------------------------------------------------------
# The small things

def test_the_gymnasium_id_works_after_import_synthetic_mdps_and_plugins_stay_lazy():
    pytest.importorskip("gymnasium")
    code = ("import gymnasium as gym, synthetic_mdps\n"
            "from synthetic_mdps import registry\n"
            "print(registry._ENTRIES is None)\n"
            "print(gym.make('synthetic_mdps/bowl-v0', n_states=3).reset(seed=0)[1])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out == ["True", "{'h': 0}"]


def test_sweep_help_points_to_the_doc_with_the_format():
    out = subprocess.run([sys.executable, "-m", "lab.cli", "sweep", "--help"],
                         capture_output=True, text=True, check=True).stdout
    assert "docs/theory.md" in " ".join(out.split()) and "README" not in out


def test_a_gradient_quotient_over_a_rounding_sized_distance_is_not_a_violation(registered):
    """At a = 1 - 1e-16, b = 1 the gradients differ by a few ulps, which divided by 1e-16 is
    0.125: 2.9 times the tight L of this twin. The quotient's rounding is part of the limit."""
    mdp = sm.make(registered(planted.radial_l("corner", 1, honest=True)), seed=0, n_states=1,
                  feature_dim=2, horizon=1)
    w = sm.optimal_values(mdp).Q_weights[0]
    L = float(mdp.feature_map.lipschitz_bound(w)[0])
    a, b = np.array([np.nextafter(1.0, 0.0)]), np.array([1.0])
    _, f = testing.lipschitz_point(mdp, 0, w, L, a, b, refine=False)
    assert not f.violated and f.ratio < 1.0
    _, f = testing.lipschitz_point(mdp, 0, w, L / planted.DEPTH, np.array([0.99]),
                                   np.array([0.9901]), refine=False)
    assert f.violated and f.ratio == pytest.approx(planted.DEPTH, rel=1e-3)  # a real one is

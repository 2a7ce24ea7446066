"""Families defined outside the package: registration, derived pieces, every path, the claim search.

The example package (examples/user_families, installed by the Makefile's dev step) registers
``softmax-simplex`` and ``bowl`` through the ``synthetic_mdps.families`` entry-point group. The
negative controls (tests/negative_families.py) must be caught by ``lmclsvi mdp check``.
"""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import synthetic_mdps as sm
from lab.cli import main
from synthetic_mdps import registry, testing

ex = pytest.importorskip("example_families", reason="make .venv/.installed-dev installs it")
import negative_families as nf  # noqa: E402
from mdp_strategies import default_params  # noqa: E402

SMALL = dict(n_states=3, feature_dim=4, action_dim=1, horizon=2)


def _one_line_error(capsys):
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    return err




# ---------------------------------------------------------------------------------------------
# Registration and seeds

def test_the_installed_example_families_are_listed_with_their_package(capsys):
    assert {"softmax-simplex", "bowl"} <= set(sm.FAMILIES)
    assert sm.FAMILIES[:6] == ("pl-bump", "multimodal", "chain", "random", "pl-quadratic",
                               "pl-curved")                       # built-ins first, in order
    assert sm.family_source("bowl") == "package lmclsvi-example-families"
    assert main(["mdp", "list"]) == 0
    out = capsys.readouterr().out
    assert "bowl  [from package lmclsvi-example-families]" in out and "--mdp-slope" in out


def test_builtin_instances_are_unchanged_and_plugins_seed_from_their_name():
    # Recorded before plugins existed: SeedSequence([seed, index]) (pl-bump 0, random 3).
    assert sm.make("pl-bump", seed=3).theta[0, :3].tolist() == [
        0.8353533480037948, 0.8915855729823967, 0.9006756668718511]
    assert sm.make("random", seed=3, n_states=3).mu[0, 0].tolist() == [
        0.019113367090760326, 0.8952149174783534, 0.08567171543088631]
    rng = np.random.default_rng(np.random.SeedSequence([5, *registry.plugin_seed_words("bowl")]))
    mdp = sm.make("bowl", seed=5, **SMALL)
    np.testing.assert_array_equal(mdp.feature_map.p, rng.dirichlet(np.ones(4), 3))
    assert registry.plugin_seed_words("bowl")[0] == registry.PLUGIN_TAG
    again = sm.make("bowl", seed=5, **SMALL)
    np.testing.assert_array_equal(mdp.mu, again.mu)


class _FakeEntryPoint:
    def __init__(self, name, value, dist, obj=None, error=None):
        self.name, self.value, self._obj, self._error = name, value, obj, error
        self.dist = type("Dist", (), {"name": dist})()

    def load(self):
        if self._error is not None:
            raise self._error
        return self._obj


def test_clashing_and_broken_plugins_are_skipped_in_one_line_each(monkeypatch):
    twin = dataclasses.replace(ex.BOWL, name="twin")
    points = [_FakeEntryPoint("twin", "a:T", "pkg-a", twin),
              _FakeEntryPoint("twin", "b:T", "pkg-b", twin),
              _FakeEntryPoint("chain", "c:C", "pkg-c", dataclasses.replace(ex.BOWL, name="chain")),
              _FakeEntryPoint("broken", "d:B", "pkg-d", error=ImportError("no module named zz")),
              _FakeEntryPoint("odd", "e:O", "pkg-e", obj=object()),
              _FakeEntryPoint("fine", "f:F", "pkg-f", dataclasses.replace(ex.BOWL, name="fine"))]
    fake = type("M", (), {"entry_points": staticmethod(lambda group: points)})
    monkeypatch.setattr(registry, "metadata", fake)
    monkeypatch.setattr(registry, "_ENTRIES", None)
    monkeypatch.setattr(registry, "_ERRORS", [])
    assert sm.FAMILIES[-1] == "fine" and "twin" not in sm.FAMILIES
    assert registry.family_source("chain") == registry.BUILTIN_SOURCE
    errors = sm.plugin_errors()
    assert len(errors) == 4 and all("\n" not in e for e in errors)
    assert any("package pkg-a and package pkg-b" in e for e in errors)
    assert any("'chain' from package pkg-c" in e and "built-in" in e for e in errors)
    assert any("no module named zz" in e for e in errors)
    assert any("not a synthetic_mdps.Family" in e for e in errors)
    assert sm.make("fine", seed=0, **SMALL).family == "fine"


@pytest.mark.parametrize("change, needle", [
    (dict(features=lambda arr, x, a, xp: ex.bowl_features(arr, x, a, xp)[..., :-1]),
     "features returns shape"),
    (dict(features=lambda arr, x, a, xp: 2.0 * ex.bowl_features(arr, x, a, xp)),
     "leaves the simplex"),
    (dict(features=lambda arr, x, a, xp: np.asarray(ex.bowl_features(arr, x, a, xp))),
     "not differentiable by JAX"),
    (dict(lipschitz=lambda arr, w, x, xp: np.full(len(x), np.nan)), "finite numbers >= 0"),
    (dict(pl=lambda arr, w, x, xp: -np.ones(len(x))), "finite numbers >= 0"),
])
def test_a_broken_family_is_one_line_naming_it(registered, capsys, change, needle):
    name = registered(dataclasses.replace(ex.BOWL, name="broken-bowl", **change))
    assert main(["mdp", "describe", name, "--mdp-n-states", "3"]) == 2
    err = _one_line_error(capsys)
    assert "'broken-bowl'" in err and needle in err


@pytest.mark.parametrize("change, needle", [
    (dict(params={**sm.size_params(), "k": sm.Param(1.0, 0.0, float("inf"), "k")}),
     "no declared range"),
    (dict(params={"k": sm.Param(1.0, 0.0, 2.0, "k")}), "size parameters"),
    (dict(params={**sm.size_params(), "seed": sm.Param(1, 0, 2, "s")}), "reserved"),
    (dict(lipschitz=3.0), "lipschitz must be"),
    (dict(name="Bad Name"), "lower-case"),
])
def test_a_bad_definition_is_refused_at_registration(change, needle):
    with pytest.raises(sm.InvalidMDPError, match=needle):
        dataclasses.replace(ex.BOWL, **change)


# ---------------------------------------------------------------------------------------------
# Derived pieces

def test_the_derived_jacobian_is_the_softmax_closed_form():
    mdp = sm.make("softmax-simplex", seed=1, n_states=4, feature_dim=5, action_dim=2, horizon=2)
    fm = mdp.feature_map
    rng = np.random.default_rng(0)
    x, a = rng.integers(0, 4, 7), rng.uniform(-1, 1, (7, 2))
    pi, G = fm.features(x, a), fm.G[x]                                        # (n, d), (n, d, m)
    closed = pi[..., None] * (G - np.einsum("nd,ndm->nm", pi, G)[:, None, :])  # diag(pi)G - pi pi^T G
    np.testing.assert_allclose(fm.jacobian(x, a), closed, atol=1e-13)
    w = rng.standard_normal(5)
    np.testing.assert_allclose(fm.q_gradient(x, a, w), np.einsum("ndm,d->nm", closed, w),
                               atol=1e-13)


def test_the_derived_maximiser_is_certified_against_a_dense_grid():
    mdp = sm.make("softmax-simplex", seed=2, n_states=5, feature_dim=6, action_dim=1, horizon=2,
                  slope=4.0)
    w = np.random.default_rng(1).uniform(-1, 1, 6)
    best = mdp.feature_map.maximize(w)
    grid = np.linspace(-1, 1, 20001)[:, None]
    for x in range(5):
        dense = mdp.feature_map.q_value(np.full(len(grid), x), grid, w).max()
        assert dense <= best.values[x] + best.error[x] + 1e-12   # the certificate holds
        assert best.values[x] >= dense - 1e-6                    # and the grid cannot do better
        assert best.error[x] < 1e-6


def test_measured_lipschitz_bounds_the_sampled_hessian(registered):
    name = registered(dataclasses.replace(ex.SOFTMAX_SIMPLEX, name="softmax-measured",
                                          lipschitz="measure"))
    size = dict(n_states=2, feature_dim=4, action_dim=1, horizon=2)
    mdp = sm.make(name, seed=0, **size)
    analytic = sm.make("softmax-simplex", seed=0, **size)
    w = np.array([0.0, 1.0, 0.3, -0.5])
    measured = mdp.feature_map.lipschitz_bound(w)
    for x in range(2):
        m = sm.measure_constants(mdp, x, w, n_samples=128)
        assert m.L <= measured[x]
    assert np.all(measured <= 4 * analytic.feature_map.lipschitz_bound(w))  # same order


# ---------------------------------------------------------------------------------------------
# Every path: describe, run, theory mode, sweep + report, Gymnasium

def test_describe_run_and_theory_mode_on_the_example(capsys):
    assert main(["mdp", "describe", "bowl", "--mdp-n-states", "4"]) == 0
    assert "analytic mu" in capsys.readouterr().out
    assert main(["run", "--family", "softmax-simplex", "--mdp-n-states", "3", "--mdp-horizon",
                 "2", "--agent", "lmc-lsvi,random", "--episodes", "6", "--seeds", "2",
                 "--no-plot", "--no-progress"]) == 0
    assert "softmax-simplex" in capsys.readouterr().out
    mdp = sm.make("bowl", seed=0, **SMALL)                  # bowl claims PL: L / mu for t*
    plan = sm.optimal_values(mdp)
    mus = np.array([mdp.feature_map.pl_constant(w) for w in plan.Q_weights])
    assert np.isfinite(sm.pl_condition_number(mdp, plan)) == bool(mus.min() > 0)
    assert main(["run", "--family", "softmax-simplex", "--mode", "theory", "--episodes", "4",
                 "--no-plot", "--no-progress"]) == 2        # no PL claim: refused in one line
    _one_line_error(capsys)


def test_a_sweep_file_and_the_report_run_on_the_example(tmp_path, capsys):
    sweep = tmp_path / "user.toml"
    sweep.write_text('name = "user"\nseeds = 2\nepisodes = 6\n[[study]]\nname = "U"\n'
                     'mdp = [{ family = "bowl", n_states = 3, feature_dim = 4, horizon = 2 },\n'
                     '       { family = "softmax-simplex", n_states = 3, horizon = 2 }]\n'
                     'agents = [{ agent = "random" }]\n')
    store = tmp_path / "s.sqlite"
    assert main(["sweep", str(sweep), "--store", str(store), "--workers", "1"]) == 0
    capsys.readouterr()
    assert main(["report", "--store", str(store)]) == 0
    report = capsys.readouterr().out
    assert "bowl" in report and "softmax-simplex" in report
    assert main(["results", "ls", "--store", str(store)]) == 0
    out = capsys.readouterr().out
    assert "bowl" in out and "softmax-simplex" in out


def test_the_gymnasium_id_of_an_in_process_family(registered):
    gym = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env
    from synthetic_mdps import gym_env
    name = registered(dataclasses.replace(ex.BOWL, name="bowl-copy"))
    env = gym.make(gym_env.env_id(name), **SMALL)
    check_env(env.unwrapped, skip_render_check=True)


# ---------------------------------------------------------------------------------------------
# The public properties and `lmclsvi mdp check`

def test_assert_properties_accept_true_claims_and_report_both_sides_of_false_ones():
    mdp = sm.make("bowl", seed=0, n_states=3, feature_dim=4, action_dim=2, horizon=2)
    fm = mdp.feature_map
    w = sm.optimal_values(mdp).Q_weights[0]
    mu, L = fm.pl_constant(w), fm.lipschitz_bound(w)
    assert mu.max() > 0
    testing.assert_valid_linear_mdp(mdp, max_examples=10)
    testing.assert_certified_max(mdp, w, max_examples=10)
    testing.assert_pl(mdp, w, mu, max_examples=10)
    testing.assert_gradient_lipschitz(mdp, w, L, max_examples=10)
    with pytest.raises(AssertionError, match=r"PL fails at x=\d.*1/2 \|\|grad Q\|\|\^2 = .* < mu"):
        testing.assert_pl(mdp, w, 2 * mu, max_examples=20)
    with pytest.raises(AssertionError, match=r"gradient-Lipschitz fails .* > L = "):
        testing.assert_gradient_lipschitz(mdp, w, 0.5 * L, max_examples=20)


def test_a_reported_violation_is_a_real_one():
    """The PL finding at a point is exactly 1/2 ||g||^2 vs mu (Q* - Q) in float64 (its ratio
    the claimed side over the other side plus the slack), and the claim's own tight mu is not
    reported (bowl's PL ratio is 1 at every action)."""
    mdp = sm.make("bowl", seed=0, n_states=3, feature_dim=4, action_dim=2, horizon=2)
    fm, plan = mdp.feature_map, sm.optimal_values(mdp)
    w = plan.Q_weights[0]
    x = int(np.argmax(fm.pl_constant(w)))
    a = np.array([0.3, -0.9])
    for scale, violated in ((1.0, False), (1.5, True)):
        _, f = testing.pl_point(mdp, x, w, scale * fm.pl_constant(w)[x], plan.V[0, x], a,
                                refine=False)
        q, g = fm.q_value(np.array([x]), a[None], w)[0], fm.q_gradient(np.array([x]), a[None], w)[0]
        assert f.violated == violated
        slack = 1e-9 * (1 + abs(plan.V[0, x]))              # the scale-aware ratio
        assert f.ratio == pytest.approx(scale * fm.pl_constant(w)[x] * (plan.V[0, x] - q)
                                        / (0.5 * g @ g + slack), rel=1e-12)


@pytest.mark.parametrize("family", registry.BUILTIN_NAMES)
def test_mdp_check_finds_no_violation_in_a_builtin_family(family, capsys):
    # a required parameter (lower-bound's budget) is fixed, as a user must fix it
    required = [f"--mdp-{k.replace('_', '-')}={v}" for k, v in default_params(family).items()]
    assert main(["mdp", "check", family, "--examples", "4", *required]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith("0 violated")
    holds = sum(" holds " in line for line in out)
    skipped = sum("skipped: no PL claim" in line for line in out)
    assert holds + skipped == 4 and holds >= 3
    mdp = sm.make(family, seed=0, **default_params(family))
    assert (skipped == 0) == mdp.feature_map.claims_pl


def test_mdp_check_bad_input_exits_2(capsys):
    for argv in (["mdp", "check", "nope"], ["mdp", "check", "bowl", "--examples", "0"],
                 ["mdp", "check", "bowl", "--seconds", "-1"],
                 ["mdp", "check", "bowl", "--mdp-n-states", "0"],
                 ["mdp", "check", "bowl", "--n-states", "0"],
                 ["mdp", "check", "bowl", "--examples", "3", "--seconds", "1"]):
        assert main(argv) == 2
        _one_line_error(capsys)


@pytest.mark.slow
@pytest.mark.parametrize("claim", ["pl", "lipschitz", "maximum"])
def test_mdp_check_catches_each_negative_control_in_5_of_5_seeds(registered, claim, capsys):
    name = registered(nf.CONTROLS[claim])
    needed = []
    for seed in range(5):
        result, = testing.check_family(name, seed=seed, claims=(claim,))
        assert result.violation is not None, (claim, seed, result.worst)
        assert result.examples <= testing.DEFAULT_EXAMPLES
        needed.append(result.examples)
    print(f"{name}: examples needed per seed {needed}")
    assert main(["mdp", "check", name]) == 1                    # the command says so too
    out = capsys.readouterr().out
    assert f"  {claim}" in out and "VIOLATED" in out


@pytest.mark.slow
@pytest.mark.parametrize("family", ["pl-bump", "multimodal", "chain", "random", "pl-quadratic",
                                    "pl-curved", "bowl", "softmax-simplex"])
def test_mdp_check_default_budget_finds_no_violation(family):
    results = testing.check_family(family)
    assert all(r.violation is None for r in results), [r.violation for r in results]


def test_the_testing_module_says_what_to_install_without_hypothesis():
    code = ("import sys; sys.modules['hypothesis'] = None\n"
            "try:\n    import synthetic_mdps.testing\n"
            "except ImportError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
    assert "needs hypothesis: pip install hypothesis" in out

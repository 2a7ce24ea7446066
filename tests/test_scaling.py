"""The scaling study's analysis (mean-curve exponent, lower bound, ratio) and presets."""

import numpy as np
import pytest

from lmclsvi import analysis, exponents
from lmclsvi.presets import PRESETS, preset
from lmclsvi.results import RunRecord, config_hash


def _record(label, regret, seed=0, d=8, H=5, family="pl-bump"):
    params = {"n_states": 10, "feature_dim": d, "horizon": H, "action_dim": 1, "seed": 0}
    agent = {"agent": "lmc-lsvi", "mode": "tuned"}
    return RunRecord(config_hash(family, params, agent, len(regret), label), seed, "syn", label,
                     family, params, agent, 10, d, 1, H, len(regret), 1.0, 0.0, 0.0, "t",
                     np.asarray(regret, float), {})


def _increments(cumulative):
    return np.diff(np.concatenate([[0.0], cumulative]))


def test_mean_curve_exponent_recovers_power_laws_and_its_ci_narrows_with_seeds():
    k = np.arange(1, 4001)
    rng = np.random.default_rng(0)
    for alpha in (0.5, 0.8):
        runs = [_record("T:a", _increments(c * (5 * k) ** alpha), seed=s)
                for s, c in enumerate(rng.uniform(0.5, 1.5, 8))]
        row = analysis.report(runs)["runs"][0]
        assert row["exponent_T_curve"] == pytest.approx(alpha, abs=1e-9)
        lo, hi = row["exponent_T_curve_ci"]
        assert lo == pytest.approx(alpha, abs=1e-9) and hi == pytest.approx(alpha, abs=1e-9)
    # Seeds with different exponents: the CI must cover the mean curve's slope and be wide.
    runs = [_record("T:b", _increments((5 * k) ** a), seed=s) for s, a in enumerate((0.3, 0.5, 0.7, 0.9))]
    row = analysis.report(runs)["runs"][0]
    lo, hi = row["exponent_T_curve_ci"]
    assert lo < row["exponent_T_curve"] < hi and hi - lo > 0.1
    assert row["exponent_T_curve_ci_halfwidth"] == pytest.approx((hi - lo) / 2)


def test_curve_episodes_are_log_spaced_over_the_last_fifteen_sixteenths():
    k = exponents.curve_episodes(8000)
    assert k[0] == 500 and k[-1] == 8000 and len(k) == exponents.CURVE_POINTS
    ratios = k[1:] / k[:-1]
    assert np.allclose(ratios, ratios[0], rtol=1e-2)
    assert list(exponents.curve_episodes(3)) == [2, 3] and list(exponents.curve_episodes(2)) == [1, 2]


def test_ratio_falls_flag_and_lower_bound_verdicts():
    k = np.arange(1, 2001)
    rep = analysis.report([_record("T:s", _increments((5 * k) ** 0.3)),
                           _record("T:l", _increments(5.0 * k))])
    rows = {r["label"]: r for r in rep["runs"]}
    assert rows["T:s"]["ratio_falls"] is True                  # T^0.3 / sqrt(T) falls
    assert rows["T:l"]["ratio_falls"] is False
    assert rows["T:s"]["lower_bound_exponent_T"] == 0.5
    # d exponent 1.2: between the lower bound's 1.0 and the theorem's 1.5.
    runs = [_record("d:x", np.r_[np.zeros(9), c * d ** 1.2], s, d=d)
            for d in (4, 8, 16, 32) for s, c in enumerate((1.0, 1.05))]
    (s,) = analysis.report(runs)["scaling"]
    assert s["exponent"] == pytest.approx(1.2, abs=0.02) and s["lower_bound"] == 1.0
    assert "between the lower bound's 1 and the theorem's 1.5" in s["verdict"]
    assert s["ratio_falls"] is True and len(s["ratio_to_bound"]) == 4
    assert exponents.rate_verdict(0.7, (0.6, 0.8), 1.5, 1.0).startswith("below the theorem's 1.5 and")


@pytest.mark.parametrize("name", ["scaling", "scaling-smoke"])
def test_scaling_presets_load_and_cover_T_d_H_on_the_new_family(name):
    sweep = preset(name)
    studies = {t.study for t in sweep.tasks}
    assert {"T", "d", "H"} <= studies
    families = {t.family for t in sweep.tasks}
    assert "pl-curved" in families and "pl-bump" in families
    assert name in PRESETS


def test_proof_beta_rule_is_the_fixed_point_of_the_proofs_equation():
    import math

    from lmclsvi import theory
    from lmclsvi.config import AgentConfig

    for H, K, d in ((3, 6, 4), (10, 1000, 8)):
        beta = theory.inverse_temperature(0.5, H, K, d, "proof")
        c = theory.c_delta(0.5, beta, H, K, d)
        assert 1 / math.sqrt(beta) == pytest.approx(10 * H * math.sqrt(d) * c + 8 / 3, rel=1e-10)
        ratio = theory.inverse_temperature(0.5, H, K, d, "sqrt") / beta
        assert 100 < ratio < 130                                  # about 110-124x at these sizes
    assert theory.inverse_temperature(0.5, 3, 6, 4, "proof") == pytest.approx(2.09e-5, rel=1e-2)
    AgentConfig(mode="theory", beta_rule="proof")
    with pytest.raises(ValueError, match="beta_rule must be one of sqrt, literal, proof"):
        AgentConfig(beta_rule="nope")


def test_increment_exponent_sees_through_an_offset_that_fools_the_loglog_slope():
    """Linear regret after a transient (eps-greedy's shape) fits a small log-log slope; the
    per-episode exponent says 1. A pure sqrt(T) law gives 0.5 from both (negative control)."""
    k = np.arange(1, 4001)
    offset_linear = [_record("T:l", _increments(400.0 * (1 - np.exp(-k / 20)) + 0.04 * k), seed=s)
                     for s in range(3)]
    sqrt_law = [_record("T:s", _increments(c * np.sqrt(5 * k)), seed=s) for s, c in enumerate((1, 1.3, 0.8))]
    rows = {r["label"]: r for r in analysis.report(offset_linear + sqrt_law)["runs"]}
    assert rows["T:l"]["exponent_T_curve"] < 0.5                       # fooled
    assert rows["T:l"]["exponent_T_increments"] == pytest.approx(1.0, abs=0.02)
    assert rows["T:s"]["exponent_T_increments"] == pytest.approx(0.5, abs=0.01)
    assert rows["T:s"]["exponent_T_curve"] == pytest.approx(0.5, abs=1e-9)


def test_scaling_buckets_follow_parameters_whose_default_depends_on_the_variable():
    """pl-curved's action_dim defaults to (d - 1) // 3: a d study that leaves it unset is one
    bucket; one that fixes action_dim = 1 is another (pl-bump's transition_sensitivity vs H
    likewise)."""
    import synthetic_mdps as sm

    runs = []
    for label, d_values, extra in (("d:default", (4, 8, 16, 32), {}),
                                   ("d:one", (8, 16, 32, 64), {"action_dim": 1})):
        for d in d_values:
            params = dict(sm.make("pl-curved", seed=0, feature_dim=d, **extra).params)
            for s in range(2):
                r = _record(label, np.r_[np.zeros(9), (1 + 0.1 * s) * d], s, d=d,
                            family="pl-curved")
                runs.append(_with_params(r, params))
    scaling = {s["label"]: s for s in analysis.report(runs)["scaling"]}
    assert set(scaling) == {"d:default", "d:one"}
    assert [x for x, _ in scaling["d:default"]["points"]] == [4, 8, 16, 32]
    assert scaling["d:one"]["exponent"] == pytest.approx(1.0, abs=1e-9)


def _with_params(record, params):
    fields = record._asdict() if hasattr(record, "_asdict") else dict(vars(record))
    return type(record)(**{**fields, "mdp_params": params})


def test_corner_trap_preset_crosses_every_ascent_init_with_three_betas():
    sweep = preset("corner-trap")
    lmc = [t.agent_config for t in sweep.tasks if t.agent_config["agent"] == "lmc-lsvi"]
    assert {(c["ascent_init"], c["inverse_temperature"]) for c in lmc} == {
        (i, b) for i in ("previous", "centre", "uniform", "best-of-n") for b in (1.0, 10.0, 100.0)}
    assert {t.family for t in sweep.tasks} == {"pl-quadratic"}


def test_increment_exponent_is_zero_when_the_regret_stops():
    regret = np.r_[np.linspace(1.0, 0.1, 20), np.full(980, 1e-15)]     # rounding-level floor
    row = analysis.report([_record("T:z", regret, seed=s) for s in range(2)])["runs"][0]
    assert row["exponent_T_increments"] == 0.0 and row["exponent_T_increments_ci"] == (0.0, 0.0)


def test_per_episode_and_exponent_figures_draw_from_records(tmp_path):
    from paper_figures import theory as figs

    k = np.arange(1, 801)
    runs = ([_record("T:lmc-lsvi", _increments(c * np.sqrt(5 * k)), seed=s) for s, c in enumerate((1, 1.2))]
            + [_record("d:x", np.r_[np.zeros(9), d ** 1.2], 0, d=d) for d in (4, 8)])
    groups = analysis.group_runs(runs)
    for paths in (figs.regret_per_episode(groups, tmp_path), figs.exponents(groups, runs, tmp_path)):
        assert {p.suffix for p in paths} == {".png", ".pdf"}
        assert all(p.stat().st_size > 1000 for p in paths)


@pytest.mark.slow
def test_scaling_smoke_gives_algorithm3_a_sqrt_T_exponent_on_pl_curved(tmp_path):
    """The scaling study's acceptance check: lmclsvi sweep scaling-smoke, then the report's T-exponent of
    Algorithm 3 on pl-curved lies in [0.3, 0.7] (every estimator), eps-greedy's above it."""
    from lmclsvi.results import Store
    from lmclsvi.sweep import run_sweep

    with Store(tmp_path / "s.sqlite") as store:
        run_sweep(preset("scaling-smoke"), store, workers=2, progress=False)
        runs = store.runs(sweep="scaling-smoke")
    rows = {(r["label"], r["family"]): r for r in analysis.report(runs)["runs"]}
    alg3 = rows[("T:Alg. 3 (beta = 1)", "pl-curved")]
    for key in ("exponent_T", "exponent_T_curve", "exponent_T_increments"):
        assert 0.3 <= alg3[key] <= 0.7, (key, alg3[key])
    assert rows[("T:eps-greedy (0.1)", "pl-curved")]["exponent_T_increments"] > 0.8
    assert rows[("T:Alg. 3 (beta = 1)", "pl-bump")]["exponent_T_increments"] == 0.0


def test_loglog_slopes_is_loglog_slope_row_by_row_and_the_exact_slope_of_a_power_law():
    rng = np.random.default_rng(3)
    x = np.geomspace(10, 1000, 12)
    ys = np.exp(rng.normal(size=(50, 12))) * x ** 0.5
    ys[7, 3] = 0.0                          # a row with a point left out
    ys[9, :11] = -1.0                       # a row with one positive point: no slope
    got = exponents.loglog_slopes(x, ys)
    want = [exponents.loglog_slope(x, y) for y in ys]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert np.isnan(got[9]) and np.isnan(want[9])
    # Closed form and np.polyfit agree; an exact power law has its exponent.
    keep = ys[0] > 0
    assert exponents.loglog_slope(x, ys[0]) == pytest.approx(
        np.polyfit(np.log(x[keep]), np.log(ys[0][keep]), 1)[0], rel=1e-12)
    assert exponents.loglog_slope(x, 3 * x ** 0.75) == pytest.approx(0.75, rel=1e-12)


def test_the_report_reads_the_regret_but_no_diagnostic_array(tmp_path):
    """``Store.runs(diagnostics=False)`` gives the same runs without decoding a diagnostic:
    a store whose diagnostics blobs are unreadable still reports, with the same numbers."""
    import sqlite3

    from lmclsvi.results import Store
    k = np.arange(1, 201)
    records = [_record("T:lmc-lsvi", _increments(c * np.sqrt(5 * k)), seed=s)._replace(
        diagnostics={"kappa": np.full(200, 2.0)}) for s, c in enumerate((1.0, 1.3, 0.8))]
    path = tmp_path / "s.sqlite"
    with Store(path) as store:
        store.add_task(records)
        full = store.runs()
    with sqlite3.connect(path) as db:
        db.execute("UPDATE runs SET diagnostics = x'00'")       # not an .npz any more
    with Store(path, readonly=True) as store:
        lazy = store.runs(diagnostics=False)
        with pytest.raises(Exception):
            store.runs()
    assert all(r.diagnostics is None for r in lazy) and full[0].diagnostics["kappa"][0] == 2.0
    for a, b in zip(full, lazy):
        np.testing.assert_array_equal(a.regret, b.regret)
    assert analysis.report(lazy) == analysis.report(full)

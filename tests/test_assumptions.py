"""The assumption study's tables (lmclsvi.assumptions) and figures (paper_figures.assumptions):
the smallest t* with the rate, the per-instance ratios to the certified agent, and the figures
drawn from a report and its curves."""

import csv
import json

import pytest

from lmclsvi.assumptions import smallest_rate_t_star, trap_ratios


def _row(t_star, init, ci, agent="lmc-lsvi", label=None, finals=None):
    return {"label": label or f"tstar:Alg. 3[{init},{t_star}]", "agent": agent,
            "ascent_steps": t_star, "ascent_init": init, "exponent_T_curve": sum(ci) / 2,
            "exponent_T_curve_ci": ci, "final_regret": 1.0, "final_regret_ci": (0.5, 1.5),
            "per_instance_final": finals or {}, "K": 100, "instances": 2,
            "seeds_per_instance": 2, "gap_last_eighth": 1e-3, "gap_last_eighth_ci": (1e-4, 1e-2)}


def test_smallest_rate_t_star_is_the_first_fixed_t_star_whose_ci_contains_one_half():
    rows = [_row(1, "previous", (0.7, 0.8)), _row(2, "previous", (0.45, 0.6)),
            _row(5, "previous", (0.4, 0.55)), _row("prop-c3", "previous", (0.6, 0.7)),
            _row(1, "centre", (0.6, 0.9)), _row(20, "centre", (0.55, 0.6)),
            _row(None, "previous", (0.4, 0.6), agent="lmc-lsvi-exact")]
    out = smallest_rate_t_star(rows)
    assert out["previous"] == {"smallest_fixed_t_star_with_rate": 2,
                               "prop_c3_ci_contains_half": False}
    # none contains 0.5 (a CI touching it from above at 0.55 does not), and no Prop. C.3 row
    assert out["centre"] == {"smallest_fixed_t_star_with_rate": None,
                             "prop_c3_ci_contains_half": None}


def test_trap_ratios_divide_each_instance_by_the_certified_agents():
    rows = [_row(20, "previous", (0.9, 1.0), label="trap:Alg. 3", finals={0: 40.0, 1: 9.0}),
            _row(None, "previous", (0.2, 0.3), agent="lmc-lsvi-exact",
                 label="trap:certified argmax", finals={0: 4.0, 1: 3.0})]
    assert trap_ratios(rows) == {"trap:Alg. 3": {"0": 10.0, "1": 3.0}}
    assert trap_ratios(rows[:1]) == {}                       # no reference: no ratio


def test_figures_are_drawn_from_a_report_and_its_curves(tmp_path):
    pytest.importorskip("matplotlib")
    from paper_figures.assumptions import draw
    tstar = [_row(t, init, (0.45, 0.6)) for t in (1, 2, 5, 20, 100, "prop-c3")
             for init in ("previous", "centre")]
    tstar.append(_row(None, "previous", (0.45, 0.55), agent="lmc-lsvi-exact",
                      label="tstar:certified argmax"))
    trap = [_row(20, "previous", (0.9, 1.0), label="trap:Alg. 3")]
    (tmp_path / "r.json").write_text(json.dumps({"tstar": tstar, "trap": trap, "theory": []}))
    with open(tmp_path / "c.csv", "w", newline="") as f:
        w = csv.DictWriter(f, ["study", "label", "episode", "regret_mean", "regret_min",
                               "regret_max", "gap_mean"])
        w.writeheader()
        for k in (1, 10, 100):
            w.writerow({"study": "trap", "label": "trap:Alg. 3", "episode": k,
                        "regret_mean": k, "regret_min": k / 2, "regret_max": 2 * k,
                        "gap_mean": ""})
    paths = draw(tmp_path / "r.json", tmp_path / "c.csv", tmp_path / "out")
    assert sorted(p.name for p in paths) == ["assumptions_trap.pdf", "assumptions_trap.png",
                                             "assumptions_tstar.pdf", "assumptions_tstar.png"]
    again = draw(tmp_path / "r.json", tmp_path / "c.csv", tmp_path / "out2")
    pdf = [p for p in paths if p.suffix == ".pdf"][0]
    assert pdf.read_bytes() == [p for p in again if p.name == pdf.name][0].read_bytes()


def test_exponent_in_d_recovers_a_power_law_and_a_ratio_that_does_not_move():
    import numpy as np
    from lmclsvi.assumptions import exponent_in_d
    dims = [5, 9, 17]
    rng = np.random.default_rng(0)
    noise = lambda: np.exp(0.01 * rng.normal(size=(6, 3, 1)))
    exact = [np.full((6, 3, 1), 2.0 * d ** 1.5) for d in dims]
    slope, ci = exponent_in_d(dims, exact)
    assert slope == pytest.approx(1.5, abs=1e-12) and ci == pytest.approx((1.5, 1.5), abs=1e-12)
    noisy = [v * noise() for v in exact]
    slope, ci = exponent_in_d(dims, noisy)
    assert ci[0] < slope < ci[1] and abs(slope - 1.5) < 0.02 and 0 < ci[1] - ci[0] < 0.05
    # two agents that both scale like d^1.5: their ratio's exponent is 0, the first's is not
    pairs = [np.concatenate([v, 0.5 * v * noise()], axis=-1) for v in exact]
    slope, ci = exponent_in_d(dims, pairs, lambda m: m[0] / m[1])
    assert ci[0] < 0.0 < ci[1] and abs(slope) < 0.02
    slope, _ = exponent_in_d(dims, pairs)
    assert slope == pytest.approx(1.5, abs=1e-12)


D_SWEEP = """
name = "dh"
seeds = 2
episodes = 400
[[study]]
name = "d-headroom"
mdp_seed = { range = [0, 2] }
mdp = [{ family = "lower-bound", feature_dim = [5, 9], horizon = 3, budget_episodes = 400, gap_scale = 1.0 }]
agents = [
  { agent = "lmc-lsvi", lmc_steps = 5, ascent_steps = 1, inverse_temperature = 1.0, label = "Alg. 3" },
  { agent = "lmc-lsvi-exact", lmc_sampler = "posterior", inverse_temperature = 1.0, label = "exact TS" },
  { agent = "eps-greedy", ascent_steps = 1, label = "eps" },
]
"""


def test_d_headroom_rows_are_the_stored_finals_over_the_exact_centre_regret(tmp_path):
    import numpy as np
    import synthetic_mdps as sm
    from lab.cli import main
    from lmclsvi.assumptions import d_headroom_rows
    from lmclsvi.exponents import loglog_slope
    from lmclsvi.results import Store
    from synthetic_mdps.families.lower_bound import regret_bounds
    (tmp_path / "dh.toml").write_text(D_SWEEP)
    store_path = tmp_path / "dh.sqlite"
    assert main(["sweep", str(tmp_path / "dh.toml"), "--store", str(store_path),
                 "--no-progress"]) == 0
    with Store(store_path, readonly=True) as store:
        rows, relative = d_headroom_rows(store, "dh")
        runs = store.runs("dh", diagnostics=False)
    assert {r["label"] for r in rows} == {"d-headroom:Alg. 3", "d-headroom:exact TS",
                                          "d-headroom:eps"}
    finals = {}
    for r in runs:
        finals.setdefault((r.label, r.feature_dim), []).append(r.regret.sum())
    for row in rows:
        for cell in row["per_d"]:
            d = cell["d"]
            centre = regret_bounds(sm.make("lower-bound", seed=0, feature_dim=d, horizon=3,
                                           budget_episodes=400, gap_scale=1.0)).centre
            mean = np.mean(finals[(row["label"], d)])
            assert cell["final_regret"] == pytest.approx(mean, rel=1e-12)
            assert cell["ratio_to_centre"] == pytest.approx(mean / centre, rel=1e-9)
            lo, hi = cell["ratio_to_centre_ci"]
            assert lo <= cell["ratio_to_centre"] <= hi and cell["instances"] == 2
        slope = loglog_slope(np.array([5.0, 9.0]), np.array([c["final_regret"] for c in row["per_d"]]))
        assert row["exponent_d"] == pytest.approx(slope, rel=1e-9)
    (rel,) = relative
    assert rel["learner"] == "d-headroom:Alg. 3" and rel["reference"] == "d-headroom:exact TS"
    for cell in rel["per_d"]:
        expected = (np.mean(finals[("d-headroom:Alg. 3", cell["d"])])
                    / np.mean(finals[("d-headroom:exact TS", cell["d"])]))
        assert cell["ratio"] == pytest.approx(expected, rel=1e-9)
    pytest.importorskip("matplotlib")
    from paper_figures.assumptions import d_figure
    as_json = lambda x: json.loads(json.dumps(x, default=float))      # as the report stores it
    paths = d_figure(as_json(rows), as_json(relative), tmp_path / "fig")
    assert sorted(p.name for p in paths) == ["assumptions_d.pdf", "assumptions_d.png"]

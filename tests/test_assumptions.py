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

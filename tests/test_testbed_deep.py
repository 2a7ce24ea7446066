"""paper_figures.testbed_deep: the deep agents' exact regret is V* minus their stored exact
evaluations, at the episode the evaluation follows; Algorithm 3 runs on the same instance."""

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import paper_figures.testbed_deep as td  # noqa: E402
from pets.sweep_results import EvalRow  # noqa: E402


def test_rows_are_v_star_minus_the_evaluations_beside_algorithm3_window_means(monkeypatch):
    from pets.envs import Env
    env = Env("LinearMDPTestbed-v0", 0)
    v_star, H = env.optimal_return, env.mdp.horizon
    stored = [EvalRow("s", "testbed", "LinearMDPTestbed-v0", label, f"{label}-{seed}", seed,
                      step, v_star - 0.01 * (seed + 1) * (1 + (label == "B")) * step / 100)
              for label in ("A", "B") for seed in range(3) for step in (100, 200)]
    monkeypatch.setattr("pets.sweep_results.evaluations", lambda store, sweep: stored)
    fake = np.arange(3 * 40, dtype=float).reshape(3, 40)          # (seeds, K = 200 / H)
    monkeypatch.setattr(td, "algorithm3_regret", lambda env, K, n: fake[:n, :K])
    table, context = td.rows("unused", "s")
    assert (context["K"], context["seeds"], context["H"]) == (200 // H, 3, H)
    by = {(r["curve"], r["episode"]): r for r in table}
    a = by[("A", 200 // H)]
    assert a["regret_mean"] == pytest.approx(np.mean([0.02, 0.04, 0.06]), abs=1e-12)
    assert a["regret_lo"] <= a["regret_mean"] <= a["regret_hi"] and a["seeds"] == 3
    assert by[("B", 200 // H)]["regret_mean"] == pytest.approx(2 * a["regret_mean"], rel=1e-9)
    alg = by[("Alg. 3 (J = 20, beta = 2)", 100 // H)]
    assert alg["regret_mean"] == pytest.approx(fake[:, :100 // H].mean(), rel=1e-12)
    assert context["centre"] == pytest.approx(
        v_star - env.exact_return(lambda o: np.zeros(1)), abs=1e-12)


def test_algorithm3_runs_on_the_deep_envs_instance_and_another_instance_is_refused():
    from lab.validation import InputError
    from pets.envs import Env
    env = Env("LinearMDPTestbed-v0", 0)
    regret = td.algorithm3_regret(env, 3, 1)
    assert regret.shape == (1, 3) and np.all(regret >= -1e-9)

    class Other:                          # the negative control: another instance
        mdp = __import__("synthetic_mdps").make("pl-rotated", seed=1,
                                                reward_noise="bernoulli")
    with pytest.raises(InputError, match="is not the RL test bed's instance 0"):
        td.algorithm3_regret(Other(), 3, 1)


def test_the_doc_table_prints_the_regret_csv_and_refuses_a_missing_episode(tmp_path):
    import csv
    path = tmp_path / "r.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, ["curve", "episode", "regret_mean", "regret_lo", "regret_hi",
                               "seeds"])
        w.writeheader()
        for curve, base in (("SAC", 0.2), ("Alg. 3 (J = 20, beta = 2)", 0.1)):
            for e in (10, 20):
                w.writerow({"curve": curve, "episode": e, "regret_mean": base / e,
                            "regret_lo": base / e / 2, "regret_hi": 2 * base / e, "seeds": 3})
    rows = td.summary(path, [20])
    assert rows[0] == "| episode | SAC | Alg. 3 (J = 20, beta = 2) |"
    assert rows[2] == "| 20 | 0.010 [0.005, 0.020] | 0.005 [0.003, 0.010] |"
    with pytest.raises(ValueError, match="no episode 30"):
        td.summary(path, [30])

"""paper_figures.pets_learning_curves: IQM / bootstrap against closed forms; reads the store."""
import numpy as np
import pytest
from scipy import stats

import csv

from paper_figures.pets_learning_curves import (bootstrap_ci, iqm, load_curves, load_runs, plot,
                                                summary, write_csv)


def test_iqm_is_the_25_percent_trimmed_mean_and_ignores_outliers():
    x = np.array([[1.0], [2.0], [3.0], [4.0], [5.0], [6.0], [7.0], [1000.0]])
    assert iqm(x)[0] == pytest.approx(stats.trim_mean(x[:, 0], 0.25))  # n divisible by 4
    assert iqm(x)[0] == pytest.approx(4.5)
    assert x.mean() > 100  # the mean is dragged by the outlier, the IQM is not
    y = np.random.default_rng(0).normal(size=(5, 3))
    sorted_ = np.sort(y, axis=0)
    # n=5: rliable's IQM cuts floor(5/4) = 1 run at each end: the mean of the middle three.
    np.testing.assert_allclose(iqm(y), sorted_[1:4].mean(0))


def test_bootstrap_ci_covers_and_shrinks_with_more_runs():
    rng = np.random.default_rng(1)
    small, large = rng.normal(size=(10, 1)), rng.normal(size=(400, 1))
    lo_s, hi_s = bootstrap_ci(small, stat=lambda s: s.mean(0), n_boot=1000)
    lo_l, hi_l = bootstrap_ci(large, stat=lambda s: s.mean(0), n_boot=1000)
    assert lo_l[0] < large.mean() < hi_l[0]
    # Coverage of the true mean 0 over 40 independent data sets of 30 runs (nominal 95%).
    sets = np.random.default_rng(2).normal(size=(40, 30, 1))
    cover = [lo[0] < 0 < hi[0] for lo, hi in
             (bootstrap_ci(d, stat=lambda s: s.mean(0), n_boot=500) for d in sets)]
    assert np.mean(cover) >= 0.85
    assert (hi_l - lo_l)[0] < 0.4 * (hi_s - lo_s)[0]
    # The mean's 95% CI half-width ≈ 1.96 σ/√n.
    assert (hi_l - lo_l)[0] / 2 == pytest.approx(1.96 * large.std() / 20, rel=0.15)


def test_bootstrap_ci_is_a_function_of_its_seed_and_leaves_the_global_generator_alone():
    x = np.random.default_rng(3).normal(size=(5, 4))
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    a, b = bootstrap_ci(x, seed=7, n_boot=100), bootstrap_ci(x, seed=7, n_boot=100)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    # Another seed: other resamples (at 100 of them; at the default 10,000 the endpoints of
    # 5 runs' IQM are stable, which is what the default is for).
    c = bootstrap_ci(x, seed=8, n_boot=100)
    assert not (np.array_equal(a[0], c[0]) and np.array_equal(a[1], c[1]))
    np.testing.assert_array_equal(np.random.get_state()[1], before)


def test_figure_reads_the_store(tmp_path):
    from pets.results import Store

    store = Store(tmp_path / "s.sqlite")
    for agent, seed in [("sac", 0), ("sac", 1), ("pets-sac", 0)]:
        rid = f"{agent}-{seed}"
        store.start_run(rid, "h", agent, "Hopper-v5", seed,
                        {"thompson": {"action_search": "adam"},
                         "langevin": {"n_chains": 10, "chains_per_step": None, "burn_in": 1}})
        for step in (1000, 2000):
            store.log_eval(rid, step, [step / 1000 + seed, 1.0])
    store.close()
    curves = load_curves(tmp_path / "s.sqlite")
    steps, returns = curves["Hopper-v5"]["SAC"]
    np.testing.assert_array_equal(steps, [1000, 2000])
    np.testing.assert_allclose(returns, [[1.0, 1.5], [1.5, 2.0]])
    assert "PETS-SAC (adam, n=10)" in curves["Hopper-v5"]
    paths = plot("Hopper-v5", curves["Hopper-v5"], tmp_path / "fig")
    assert all(p.stat().st_size > 0 for p in paths)
    rows = list(csv.reader(open(write_csv(load_runs(tmp_path / "s.sqlite"), tmp_path / "c.csv"))))
    assert rows[0] == ["env", "label", "run_id", "seed", "step", "mean_return"]
    table = summary(curves["Hopper-v5"])
    assert any(r.startswith("| SAC | 2 | 2000 | 1.8 = mean of 2 (IQM needs 4) [")
               and "| 1.8 | 2 / 2 | 1.5 |" in r
               for r in table)  # finals 1.5, 2.0; mean over both evaluations 1.5
    assert len(rows) == 1 + 6 and ["Hopper-v5", "SAC", "sac-1", "1", "2000", "2.0"] in rows


def test_train_sweep_figures_are_one_per_study_and_env_with_the_sweeps_labels(tmp_path):
    """A sweep with an env grid in one study and a second study: one figure per (study, env);
    curves are the agent entries' labels without the study and the env grid key; the note
    is a heading of its own, not glued to the first panel's title."""
    import paper_figures.pets_learning_curves as plc
    from pets.sweep_results import curve_label
    from paper_figures.train_sweep import draw
    from pets.results import Store

    store = Store(tmp_path / "s.sqlite")
    members = [("tasks", "tasks:SAC[env=Hopper-v5]", "Hopper-v5", "sac", 0),
               ("tasks", "tasks:SAC[env=Hopper-v5]", "Hopper-v5", "sac", 1),
               ("tasks", "tasks:SAC[env=Ant-v5]", "Ant-v5", "sac", 0),
               ("n", "n:P[env=Ant-v5,n_chains=5]", "Ant-v5", "pets-sac", 0)]
    for study, label, env, agent, seed in members:
        rid = f"{agent}-{env}-{seed}"
        store.start_run(rid, "h", agent, env, seed, {})
        for step in (1000, 2000, 3000):            # 3000 lies past the sweep's budget
            store.log_eval(rid, step, [step / 1000 + seed])
        store.add_to_sweep([("f", label, seed, study, rid, 2000)])
    store.close()
    titles = []
    real_save = plc.save
    plc.save = lambda fig, *a, **k: titles.append(
        (fig.axes[0].get_title(), fig._suptitle.get_text())) or real_save(fig, *a, **k)
    try:
        figures = draw(tmp_path / "s.sqlite", "f", tmp_path / "out")
    finally:
        plc.save = real_save
    assert sorted((f.study, f.env, f.runs) for f in figures) == [
        ("n", "Ant-v5", 1), ("tasks", "Ant-v5", 1), ("tasks", "Hopper-v5", 2)]
    # The heading names the budget and the seeds; "?" where the stored config lacks a field
    # (these hand-made runs store {}), never a made-up number.
    assert sorted(titles) == [
        ("Ant-v5: every seed", "Ant-v5, ? steps, ? networks, 1 seed per curve "
                               "(train-sweep f, study n)"),
        ("Ant-v5: every seed", "Ant-v5, ? steps, ? networks, 1 seed per curve "
                               "(train-sweep f, study tasks)"),
        ("Hopper-v5: every seed", "Hopper-v5, ? steps, ? networks, 2 seeds per curve "
                                  "(train-sweep f, study tasks)")]
    assert hopper_csv_rows(figures) == 4  # 2 runs x evaluations 1000, 2000 (within budget)
    hopper = next(f for f in figures if f.env == "Hopper-v5")
    assert hopper.paths[0].name == "f_tasks_Hopper-v5.png" and hopper.paths[1].exists()
    assert any(r.startswith("| SAC | 2 | 2000 | 2.5 = mean of 2") for r in hopper.table)  # 2, 3
    n = next(f for f in figures if f.study == "n")
    assert any(r.startswith("| P[n_chains=5] | 1 | 2000 |") for r in n.table)
    for stored, want in [("t:A[env=X]", "A"), ("t:A[env=X,n=2]", "A[n=2]"),
                         ("t:A[a=1,env=X,hidden=64,64]", "A[a=1,hidden=64,64]"),
                         ("t:A[a=1,env=X]", "A[a=1]"), ("t:A[env=Y]", "A[env=Y]"), ("A", "A")]:
        assert curve_label(stored, "t", "X") == want


def hopper_csv_rows(figures) -> int:
    """Rows of the Hopper figure's CSV (written beside the figure), header excluded."""
    hopper = next(f for f in figures if f.env == "Hopper-v5")
    assert hopper.csv.name == "f_tasks_Hopper-v5.csv"
    return len(list(csv.reader(open(hopper.csv)))) - 1


def _diversity_store(path, runs):
    """A store with ``runs = [(run_id, agent, action_search, seed, heights)]`` recorded."""
    from pets.diversity import record
    from pets.results import Store

    store = Store(path)
    for rid, agent, search, seed, _ in runs:
        store.start_run(rid, "h", agent, "Hopper-v5", seed,
                        {"thompson": {"action_search": search},
                         "langevin": {"n_chains": 10, "chains_per_step": None, "burn_in": 1}})
    store.close()
    for rid, _, _, _, h in runs:
        record(path, rid, h)


def test_action_diversity_curves_aggregate_seeds_and_name_the_agent(tmp_path):
    from paper_figures import pets_action_diversity as fig

    rng = np.random.default_rng(0)
    # Per-run heights (rollouts 5, steps 4): POMP's spread grows with its seed, PETS-POMP's
    # is 10x larger; one PETS rollout terminates after step 2 (NaN), another run has only
    # one rollout alive at the last step (that step drops out of the curve: no std there).
    runs = []
    for seed in range(3):
        runs.append((f"pomp-Hopper-v5-s{seed}-aaaa", "pomp", "adam", seed,
                     1.2 + (seed + 1) * 1e-3 * rng.normal(size=(5, 4))))
        h = 1.2 + 1e-2 * rng.normal(size=(5, 4))
        h[0, 2:] = np.nan
        if seed == 2:
            h[1:, 3] = np.nan
        runs.append((f"pets-pomp-Hopper-v5-s{seed}-bbbb", "pets-pomp", "adam", seed, h))
    _diversity_store(tmp_path / "d.sqlite", runs)
    data = fig.load(tmp_path / "d.sqlite")
    assert {r.label for r in data.values()} == {"POMP", "GB-PETS-POMP (adam, n=10)"}
    cs = fig.curves(data)
    steps, stds, seeds = cs["POMP"]
    assert seeds == [0, 1, 2] and list(steps) == [1, 2, 3, 4]
    for i, (_, _, _, _, h) in enumerate(r for r in runs if r[1] == "pomp"):
        np.testing.assert_allclose(stds[i], np.std(h, axis=0))      # population std per step
    steps, stds, _ = cs["GB-PETS-POMP (adam, n=10)"]
    assert list(steps) == [1, 2, 3]                                # seed 2's last step has 1 alive
    pets_runs = [r for r in runs if r[1] == "pets-pomp"]
    np.testing.assert_allclose(stds[0, 2], np.nanstd(pets_runs[0][4][:, 2]))  # over the alive
    assert stds.mean() > 3 * cs["POMP"][1].mean()
    table = fig.summary(cs)
    assert any(r.startswith("| POMP | 3 | ") for r in table)
    assert not any("aaaa" in r or "bbbb" in r for r in table)     # curves named by agent
    paths = fig.plot(data, tmp_path / "fig", "div", "note")
    assert all(p.stat().st_size > 0 for p in paths)
    rows = list(csv.reader(open(fig.write_csv(data, tmp_path / "d.csv"))))
    assert rows[0] == ["label", "run_id", "agent", "seed", "rollout", "step", "height"]
    assert len(rows) == 1 + 6 * 5 * 4
    assert ["GB-PETS-POMP (adam, n=10)", "pets-pomp-Hopper-v5-s0-bbbb", "pets-pomp", "0", "0",
            "3", ""] in rows                                       # a terminated rollout: empty
    back = {(r[1], int(r[4]), int(r[5])): r[6] for r in rows[1:]}
    assert float(back[("pomp-Hopper-v5-s1-aaaa", 2, 1)]) == runs[2][4][2, 1]   # exact repr


def test_action_diversity_legend_names_agents_not_run_ids(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from unittest import mock

    from paper_figures import pets_action_diversity as fig

    rng = np.random.default_rng(1)
    _diversity_store(tmp_path / "d.sqlite", [
        ("pomp-Hopper-v5-s0-e9581b5499", "pomp", "adam", 0, rng.normal(size=(3, 2))),
        ("pets-pomp-Hopper-v5-s0-f8c12c5a00", "pets-pomp", "adam", 0, rng.normal(size=(3, 2))),
        ("pets-pomp-Hopper-v5-s1-ef6fb7405c", "pets-pomp", "adam", 1, rng.normal(size=(3, 2)))])
    import matplotlib.pyplot as plt
    seen = []
    real_legend = matplotlib.axes.Axes.legend

    def spy(ax, *a, **k):
        seen.extend(t.get_text() for t in real_legend(ax, *a, **k).get_texts())
    with mock.patch.object(matplotlib.axes.Axes, "legend", spy):
        fig.plot(fig.load(tmp_path / "d.sqlite"), tmp_path)
    plt.close("all")
    assert seen == ["GB-PETS-POMP (adam, n=10): mean of 2 seeds", "POMP: mean of 1 seed"]


def test_diversity_bad_store_or_run_is_one_line(tmp_path, capsys):
    import sqlite3

    from pets.diversity import main

    foreign = tmp_path / "foreign.sqlite"
    sqlite3.connect(foreign).execute("CREATE TABLE t (x)").connection.commit()
    _diversity_store(tmp_path / "d.sqlite", [])
    for store, msg in [(foreign, "not a results store"), (tmp_path / "d.sqlite", "no run 'nope'")]:
        assert main(["--run-id", "nope", "--store", str(store)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: ") and msg in err, err


def test_a_redrawn_figure_is_the_same_bytes(tmp_path):
    """common.save writes no creation date into the PDF: the same figure drawn twice, a second
    apart, gives identical files (a committed figure changes in git only when it changed)."""
    import time
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from paper_figures.common import save

    def draw(out):
        fig, ax = plt.subplots()
        ax.plot([1, 2, 3], [3, 1, 2])
        paths = save(fig, out, "f")
        plt.close(fig)
        return [p.read_bytes() for p in paths]

    first = draw(tmp_path / "a")
    time.sleep(1.1)
    assert draw(tmp_path / "b") == first

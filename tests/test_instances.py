"""Instances as a sweep axis: mdp_seed lists and ranges, one program per setting for all its
instances and seeds, the hierarchical bootstrap, crossovers, and the bad-input refusals."""

import re

import numpy as np
import pytest

import lmclsvi
import synthetic_mdps as sm
from lmclsvi import analysis, exponents
from lab.cli import main
from lmclsvi.results import config_hash
from lmclsvi.sweepfile import SweepFileError, load

BATCH = """
name = "b"
seeds = 2
episodes = 12
mdp_seed = {seeds}
[[study]]
name = "T"
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = 2, n_states = 3, optimum_offset = 0.7, reward_noise = "bernoulli" }}]
agents = [{{ agent = "lmc-lsvi", lmc_steps = 3, ascent_steps = 3 }}]
"""


def test_a_range_or_list_is_one_task_whose_rows_name_the_batch():
    sweep = load(BATCH.format(seeds="{ range = [2, 5] }"))
    (task,) = sweep.tasks
    assert task.batch == (2, 3, 4) and task.instance_seeds == (2, 3, 4) and sweep.n_runs == 6
    assert [p["seed"] for p in task.instance_params()] == [2, 3, 4]
    assert len(set(task.config_hashes)) == 3
    for params, h in zip(task.instance_params(), task.config_hashes):
        assert h == config_hash(task.family, params, task.agent_config, 12, "T", (2, 3, 4))
        assert h != config_hash(task.family, params, task.agent_config, 12, "T")
    assert load(BATCH.format(seeds="[2, 3, 4]")).tasks[0].config_hashes == task.config_hashes
    # one seed: no batch, and the hash a one-instance task always had
    (single,) = load(BATCH.format(seeds="3")).tasks
    assert single.batch == () and single.config_hash == config_hash(
        single.family, single.mdp_params, single.agent_config, 12, "T")


@pytest.mark.parametrize("seeds", ["{ range = [3, 3] }", "{ range = [0] }", "{ range = [0, 1], x = 1 }",
                                   "[1, 1]", "[]", "[-1]", "-1", '"0"', "{ range = [0, 1.5] }"])
def test_bad_instance_seeds_are_one_line_naming_mdp_seed(seeds):
    with pytest.raises(SweepFileError, match=r"mdp_seed must be an integer in \[0, 4294967295\], "
                                             r"a list of distinct ones or \{ range") as err:
        load(BATCH.format(seeds=seeds))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("edit,match", [
    (('"bernoulli"', '"gaussian:-1"'), r"reward_noise: SIGMA of 'gaussian:SIGMA' must be a finite "
                                        r"number >= 0, got '-1'"),
    (('"bernoulli"', '"gauss:1"'), r"reward_noise must be 'none', 'bernoulli' or 'gaussian:SIGMA'"),
    (('"bernoulli"', '"gaussian:inf"'), r"SIGMA of 'gaussian:SIGMA' must be a finite number"),
    (("optimum_offset = 0.7", "optimum_offset = 1.0"), r"optimum_offset must be a number in "
                                                        r"\[0, 1\), got 1.0"),
    (('family = "pl-curved", feature_dim = 4', 'family = "lower-bound", feature_dim = 5'),
     r"lower-bound: budget_episodes is required"),
])
def test_bad_input_exits_2_with_one_line_and_writes_no_store(tmp_path, capsys, edit, match):
    text = BATCH.format(seeds="{ range = [0, 2] }").replace(*edit)
    if "lower-bound" in text:
        text = text.replace(", optimum_offset = 0.7", "").replace("n_states = 3", "n_states = 2")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    store = tmp_path / "s.sqlite"
    assert main(["sweep", str(path), "--store", str(store)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(match, err), err
    assert not store.exists() and list(tmp_path.iterdir()) == [path]


def test_one_program_for_all_instances_gives_each_instance_its_own_run():
    """run_instances equals run instance by instance up to rounding (a wider vmap may change
    the last bits, which is why the batch is in the hash), and bit for bit itself."""
    mdps = [sm.make("pl-curved", seed=s, feature_dim=4, horizon=2, n_states=3,
                    optimum_offset=0.7, reward_noise="bernoulli") for s in (0, 5)]
    cfg = lmclsvi.AgentConfig(lmc_steps=3, ascent_steps=3)
    batch = lmclsvi.run_instances(mdps, cfg, 15, seeds=[0, 1], progress=False)
    again = lmclsvi.run_instances(mdps, cfg, 15, seeds=[0, 1], progress=False)
    for mdp, b, a in zip(mdps, batch, again):
        alone = lmclsvi.run(mdp, cfg, 15, seeds=[0, 1], progress=False)
        np.testing.assert_allclose(b.regret, alone.regret, rtol=0, atol=1e-11)
        assert np.array_equal(a.regret, b.regret)
    assert not np.allclose(batch[0].regret, batch[1].regret)      # two instances, two runs
    other = sm.make("pl-curved", seed=0, feature_dim=7, horizon=2, n_states=3)
    with pytest.raises(lmclsvi.ConfigError, match="one structure"):
        lmclsvi.run_instances([mdps[0], other], cfg, 5, progress=False)


def _group(label, mdp_seed, curves, agent="lmc-lsvi", epsilon=0.1):
    config = {"agent": agent, "mode": "tuned", "epsilon": epsilon}
    return analysis.Group("s", label, "pl-curved", {"feature_dim": 4, "seed": mdp_seed}, config,
                          5, 4, np.cumsum(curves, axis=1))


def test_hierarchical_bootstrap_carries_the_spread_between_instances():
    """Instance effects only (seeds of an instance identical): a bootstrap of the seeds sees no
    spread, the hierarchical one the between-instance spread, about 1.96 sd / sqrt(n) each way;
    with identical instances too it collapses to the value (the negative control)."""
    rng = np.random.default_rng(0)
    effects = rng.normal(10.0, 2.0, 16)
    values = np.repeat(effects[:, None, None], 4, axis=1)                 # (16, 4, 1)
    value, (lo, hi) = exponents.hierarchical_bootstrap(values, lambda c: c[0])
    assert value == pytest.approx(effects.mean())
    half = 1.96 * effects.std() / np.sqrt(16)
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.2)
    assert exponents.bootstrap_ci(values[0, :, 0]) == (effects[0], effects[0])
    flat = np.full((16, 4, 1), 3.0)
    assert exponents.hierarchical_bootstrap(flat, lambda c: c[0]) == (3.0, (3.0, 3.0))


def test_settings_gather_instances_and_crossovers_follow_the_curves():
    """Algorithm 3 pays c / sqrt(k) per episode (sqrt(K) regret), greedy a constant g: the
    curves cross where sum_j c / sqrt(j) = 2 c sqrt(k) + zeta(1/2) c = g k (Euler-Maclaurin,
    zeta(1/2) = -1.4604); the report finds it, per instance too."""
    K = 4000
    k = np.arange(1, K + 1)
    groups = []
    for mdp_seed, (c, g) in enumerate([(1.0, 0.2), (1.2, 0.25), (0.8, 0.15)]):
        alg = np.tile(c / np.sqrt(k), (2, 1))
        greedy = np.full((2, K), g)
        groups += [_group("T:alg3", mdp_seed, alg),
                   _group("T:greedy", mdp_seed, greedy, agent="eps-greedy", epsilon=0.0)]
    settings = analysis.group_settings(groups)
    assert sorted(len(st.instances) for st in settings) == [3, 3]
    (cross,) = analysis.crossovers(settings)
    alg3 = next(st for st in settings if st.label == "T:alg3").mean_curve()
    greedy = next(st for st in settings if st.label == "T:greedy").mean_curve()
    below = alg3 < greedy
    assert below[cross["crossing_episode"] - 1:].all() and not below[cross["crossing_episode"] - 2]
    assert cross["learner_below_on"] == 3 and cross["instances"] == 3
    lo, hi = cross["crossing_episode_ci"]
    assert lo <= cross["crossing_episode"] * 1.05 and hi >= cross["crossing_episode"] * 0.95
    assert cross["never_fraction"] == 0.0
    for p, (c, g) in zip(cross["per_instance"], [(1.0, 0.2), (1.2, 0.25), (0.8, 0.15)]):
        root = (2 * c + np.sqrt(4 * c ** 2 - 4 * g * 1.4603545 * c)) / (2 * g)
        assert abs(p["crossing_episode"] - root ** 2) < 0.03 * root ** 2
    rep = analysis.setting_report(next(st for st in settings if st.label == "T:alg3"))
    assert rep["exponent_T_increments"] == pytest.approx(0.5, abs=0.01)
    assert rep["instances"] == 3 and len(rep["per_instance"]) == 3


def test_crossing_interval_widens_to_never_when_instances_disagree():
    """Negative control: on half the instances the learner ends above the baseline, so
    resampling instances often finds no crossing and the CI reaches K + 1; with every instance
    agreeing the CI is finite (the positive case above)."""
    K = 2000
    k = np.arange(1, K + 1)
    groups = []
    for mdp_seed, g in enumerate([0.05, 0.05, 0.02, 0.02, 0.05, 0.02]):
        groups += [_group("T:alg3", mdp_seed, np.tile(1.0 / np.sqrt(k), (2, 1))),
                   _group("T:greedy", mdp_seed, np.full((2, K), g), agent="eps-greedy",
                          epsilon=0.0)]
    (cross,) = analysis.crossovers(analysis.group_settings(groups))
    assert cross["learner_below_on"] == 3
    assert cross["crossing_episode_ci"][1] == K + 1
    assert 0.0 < cross["never_fraction"] < 1.0


def _layout(d, n_inst, n_seeds, between, within, rng):
    """Groups of one setting at feature_dim ``d``: instance i's seeds' final regret is
    100 d + between z_i + within e_is (z, e standard normal), K = 1."""
    effects = 100.0 * d + between * rng.standard_normal(n_inst)
    groups = []
    for i, m in enumerate(effects):
        finals = m + within * rng.standard_normal((n_seeds, 1))
        config = {"agent": "lmc-lsvi", "mode": "tuned", "epsilon": 0.1}
        groups.append(analysis.Group("s", "D:alg3", "pl-curved", {"feature_dim": d, "seed": i},
                                     config, 5, d, finals))
    return groups


def _two_level_variance(values):
    """The variance of a two-level bootstrap replicate of the instance-mean of seed-means,
    by the law of total variance: var_between / I + mean_i var_within_i / (I S) (plug-in)."""
    n_inst, n_seeds = values.shape
    between = values.mean(1).var()
    within = values.var(1).mean()
    return between / n_inst + within / (n_inst * n_seeds)


@pytest.mark.parametrize("between,within", [(12.0, 0.1), (0.1, 25.0), (8.0, 20.0)],
                         ids=["instances-apart", "seeds-apart", "both"])
def test_across_settings_ci_has_the_width_of_the_two_level_variance(between, within):
    """The d exponent of two settings (d = 5 with 30 instances of 6 seeds, d = 10 with 20 of 4)
    is (log y_10 - log y_5) / log 2; its 95% CI is about 2 x 1.96 sd wide with, by the delta
    method, sd^2 = sum_j V_j / y_j^2 / log(2)^2 and V_j the two-level variance. Instances far
    apart and seeds close: dropping the instance draw narrows it far below that; seeds far
    apart: so does dropping the seed draw. The same holds for ``hierarchical_bootstrap``, the
    one resampler both use."""
    rng = np.random.default_rng(3)
    groups = _layout(5, 30, 6, between, within, rng) + _layout(10, 20, 4, between, within, rng)
    settings = sorted(analysis.group_settings(groups), key=lambda st: st.feature_dim)
    assert [len(st.instances) for st in settings] == [30, 20]
    finals = [st.at([1])[..., 0] for st in settings]                        # (I, S) each
    slope, (lo, hi), points = analysis.exponent_across_settings(settings, "d")
    y = [f.mean() for f in finals]
    assert slope == pytest.approx(np.log(y[1] / y[0]) / np.log(2.0), rel=1e-12)
    assert points == [(5.0, pytest.approx(y[0])), (10.0, pytest.approx(y[1]))]
    sd = np.sqrt(sum(_two_level_variance(f) / m ** 2 for f, m in zip(finals, y))) / np.log(2.0)
    assert hi - lo == pytest.approx(2 * 1.96 * sd, rel=0.1)
    assert lo < slope < hi
    for f in finals:
        _, (lo1, hi1) = exponents.hierarchical_bootstrap(f[..., None], lambda c: c[0])
        assert hi1 - lo1 == pytest.approx(2 * 1.96 * np.sqrt(_two_level_variance(f)), rel=0.1)


def test_crossing_of_curves_that_cross_twice_is_the_later_crossing():
    """Algorithm 3 pays 1, 1, then 0.5 on episodes 3-5, 1.5 on 6-10 and 0.7 from 11 on; the
    baseline 1 every episode. The cumulative gap (baseline - Alg. 3) is 0, 0, 0.5, 1, 1.5, 1,
    0.5, 0, -0.5, -1, -0.7, -0.4, -0.1, 0.2, ...: below on 3-7, not on 8-13, below from 14
    on. The crossing is 14, the later one (the first episode below would be 3). Curves that
    end above never stay below (None); one below from the start crosses at 1."""
    K = 40
    greedy = np.full((2, K), 1.0)
    alg = np.ones((2, K))
    alg[:, 2:5], alg[:, 5:10], alg[:, 10:] = 0.5, 1.5, 0.7
    groups = [_group("T:alg3", 0, alg), _group("T:greedy", 0, greedy, agent="eps-greedy")]
    (cross,) = analysis.crossovers(analysis.group_settings(groups))
    below = np.cumsum(alg[0]) < np.cumsum(greedy[0]) - 1e-12
    assert below[2:7].all() and not below[7:13].any() and below[13:].all()   # the premise
    assert cross["crossing_episode"] == 14
    assert cross["per_instance"][0]["crossing_episode"] == 14
    ends_above = alg.copy()
    ends_above[:, -5:] = 5.0
    groups = [_group("T:alg3", 0, ends_above), _group("T:greedy", 0, greedy, agent="eps-greedy")]
    assert analysis.crossovers(analysis.group_settings(groups))[0]["crossing_episode"] is None
    groups = [_group("T:alg3", 0, 0.5 * greedy), _group("T:greedy", 0, greedy, agent="eps-greedy")]
    assert analysis.crossovers(analysis.group_settings(groups))[0]["crossing_episode"] == 1


def test_figure_7_draws_every_agent_of_the_table_in_one_panel_and_in_its_own_style():
    """Panels come from the agent table: each agent (and each setting figure 7 tells apart)
    is in exactly one panel besides Algorithm 3 and greedy, in a style no other kind has."""
    import lmclsvi
    from paper_figures import testbed
    kinds = set(lmclsvi.AGENTS) | {"greedy", "exact-posterior", "lmc-lsvi-exact long J"}
    first, second = (members for _, members in testbed.panels(kinds))
    assert first[0] == second[0] == "lmc-lsvi" and second[-1] == "greedy"
    drawn = list(first[1:]) + [k for k in second[1:-1]]
    assert sorted(drawn) == sorted(kinds - {"lmc-lsvi"}) and len(drawn) == len(set(drawn))
    styles = [testbed.style(k) for k in kinds]
    assert len(set(styles)) == len(styles)
    # A kind the table does not know yet is drawn too, in the second panel.
    (_, _), (_, second) = testbed.panels({"lmc-lsvi", "greedy", "new-agent"})
    assert second == ("lmc-lsvi", "new-agent", "greedy")


def test_figure_7_is_drawn_with_its_csv_from_batched_settings(tmp_path):
    from paper_figures import testbed
    K = 400
    k = np.arange(1, K + 1)
    groups = []
    for mdp_seed, (c, g) in enumerate([(1.0, 0.2), (1.2, 0.25)]):
        groups += [_group("T:alg3", mdp_seed, np.tile(c / np.sqrt(k), (2, 1))),
                   _group("T:greedy", mdp_seed, np.full((2, K), g), agent="eps-greedy",
                          epsilon=0.0),
                   _group("T:ts", mdp_seed, np.tile(0.9 * c / np.sqrt(k), (2, 1)),
                          agent="eps-ts")]
    paths = testbed.testbed_regret(groups, tmp_path, tmp_path / "curves.csv")
    assert {p.suffix for p in paths} == {".png", ".pdf"} and all(p.stat().st_size > 1000
                                                                 for p in paths)
    rows = (tmp_path / "curves.csv").read_text().splitlines()
    assert {r.split(",")[1] for r in rows[1:]} == {"T:alg3", "T:greedy", "T:ts"}

"""pets.outcomes and the exploration study's analysis (paper_figures.exploration_outcomes):
flag hits from returns, Wilson intervals against their closed form, the survival curve, the
bootstrap difference, the episodes before a hit (the survival curve's area), and the tables
from stored-like rows, through the committed CSV and back."""
import math

import numpy as np
import pytest

from hypothesis import given, strategies as st

from pets.outcomes import (difference_ci, episodes_before_hit, first_hit, hits, survival,
                           wilson)


def test_a_hit_is_a_positive_return_and_the_first_hit_is_one_based():
    assert list(hits([-0.3, 0.0, 93.1, -99.9])) == [False, False, True, False]
    assert first_hit([-1.0, -2.0, 95.0, 97.0]) == 3
    assert first_hit([-1.0, -0.0]) is None
    # The bound behind it: 999 steps of |a| = 1 cost 99.9 < 100, the flag's reward.
    assert 100.0 - 0.1 * 999 > 0


def test_wilson_matches_its_closed_form_and_is_not_empty_at_zero():
    z = 1.959963984540054
    for k, n in [(0, 20), (3, 20), (20, 20), (7, 10)]:
        p = k / n
        c = (p + z * z / (2 * n)) / (1 + z * z / n)
        h = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        lo, hi = wilson(k, n)
        assert lo == pytest.approx(max(0, c - h)) and hi == pytest.approx(min(1, c + h))
        assert lo <= p <= hi
    lo, hi = wilson(0, 20)
    assert lo == 0 and hi == pytest.approx(z * z / (20 + z * z))   # 0.161, not [0, 0]
    assert wilson(10, 20)[0] == pytest.approx(0.299, abs=1e-3)    # a textbook value
    with pytest.raises(ValueError):
        wilson(3, 2)


def test_survival_is_the_fraction_without_a_hit_and_refuses_short_runs():
    e, s, lo, hi = survival([1, 3, None, None], 4)
    assert list(e) == [0, 1, 2, 3, 4]
    assert list(s) == [1.0, 0.75, 0.75, 0.5, 0.5]
    assert np.all(lo <= s) and np.all(s <= hi)
    with pytest.raises(ValueError, match="fewer than 4"):
        survival([None, 2], 4, episodes_run=[3, 9])


def test_episodes_before_a_hit_closed_form():
    assert list(episodes_before_hit([1, 3, None, 9], 4)) == [0.0, 2.0, 4.0, 4.0]
    with pytest.raises(ValueError, match="n_episodes >= 1"):
        episodes_before_hit([1], 0)


@given(st.lists(st.one_of(st.none(), st.integers(1, 40)), min_size=1, max_size=25),
       st.integers(1, 30))
def test_episodes_before_a_hit_is_the_area_under_the_survival_curve(first_hits, n):
    _, s, _, _ = survival(first_hits, n)
    assert episodes_before_hit(first_hits, n).mean() == pytest.approx(s[1:].sum())


def test_difference_ci_covers_the_difference_and_excludes_zero_only_when_it_should():
    d, lo, hi = difference_ci([1] * 18 + [0] * 2, [0] * 18 + [1] * 2)
    assert d == pytest.approx(0.8) and 0 < lo <= d <= hi
    d, lo, hi = difference_ci([1, 0] * 10, [0, 1] * 10)   # the negative control: no difference
    assert d == 0 and lo < 0 < hi


def test_outcome_tables_from_episode_rows():
    from paper_figures.exploration_outcomes import arms, comparisons, outcome_rows
    from pets.sweep_results import EpisodeRow

    rows = []
    for label, per_seed in [("PETS-SAC (Adam)", [[-1, 95], [-1, -1]]),
                            ("eps-uniform 0.4", [[-1, -1], [-1, -1]])]:
        for seed, rets in enumerate(per_seed):
            for i, r in enumerate(rets):
                rows.append(EpisodeRow("x", "p0.0010", "MountainCarContinuous-v0", label,
                                       f"{label}-{seed}", seed, 2000, 999 * (i + 1), r))
    groups = arms(rows)
    table = {r["label"]: r for r in outcome_rows(groups)}
    assert table["PETS-SAC (Adam)"]["hit_seeds"] == 1 and table["PETS-SAC (Adam)"]["episodes"] == 2
    assert table["PETS-SAC (Adam)"]["median_first_hit"] == 2
    assert table["eps-uniform 0.4"]["hit_seeds"] == 0
    assert table["PETS-SAC (Adam)"]["before_hit"] == 1.5     # seeds: 1 and 2 (no hit) of 2
    assert table["eps-uniform 0.4"]["before_hit"] == 2.0
    (cmp,) = comparisons(groups)
    assert cmp["arm"] == "PETS-SAC (Adam)" and cmp["difference"] == 0.5
    assert cmp["before_hit_difference"] == -0.5


def _episode_rows(per_arm: dict, study="power-0.0010", steps=2000):
    from pets.sweep_results import EpisodeRow
    return [EpisodeRow("x", study, "MountainCarContinuous-v0", label, f"{label}-{seed}", seed,
                       steps, 999 * (i + 1), float(r))
            for label, per_seed in per_arm.items() for seed, rets in enumerate(per_seed)
            for i, r in enumerate(rets)]


def test_the_episodes_csv_round_trips_and_its_tables_are_the_doc_blocks(tmp_path):
    from paper_figures import doc_tables
    from paper_figures.exploration_outcomes import (arms, comparison_table, outcome_table,
                                                    read_csv, write_csv)

    rows = _episode_rows({"PETS-SAC (DBAS)": [[-0.25, 93.5], [-1.0, -2.0], [94.0, 95.0]],
                          "held eps-uniform 0.4, k 20": [[96.0, 97.0]] * 3,
                          "SAC": [[-0.5, -0.5]] * 3})
    path = write_csv(rows, tmp_path / "study_episodes.csv")
    back = read_csv(path)
    key = lambda r: (r.study, r.label, r.run_id, r.seed, r.steps, r.step, r.episode_return)  # noqa: E731
    assert [key(r) for r in back] == [key(r) for r in rows]          # bit for bit (repr)
    groups = arms(back)
    lines = outcome_table(groups)
    pets = next(line for line in lines if "PETS-SAC (DBAS)" in line)
    assert "| 2 of 3 |" in pets and "0.67 [" in pets and "| 1.0 (of 2) |" in pets
    (diff,) = comparison_table(groups)[2:]        # SAC is neither a PETS arm nor a control
    assert "held eps-uniform" in diff and "-0.33 [" in diff and "+1.0 [" in diff
    assert doc_tables.table(f"first-hit {path.name}", tmp_path) == lines
    assert doc_tables.table(f"first-hit-differences {path.name}", tmp_path) == \
        comparison_table(groups)


def test_an_episodes_csv_that_is_not_one_is_refused_in_one_line(tmp_path):
    from lab.validation import UsageError
    from paper_figures.exploration_outcomes import read_csv

    bad = tmp_path / "x.csv"
    bad.write_text("step,mean_return\n1,2\n")
    with pytest.raises(UsageError, match="not an episodes CSV"):
        read_csv(bad)
    with pytest.raises(UsageError, match="no file"):
        read_csv(tmp_path / "missing.csv")


def test_a_sweeps_outcomes_leave_out_its_runs_in_flight(tmp_path):
    """--sweep reads a sweep while it trains: a finished run is an outcome, a started one not
    (its episodes so far would read as a seed that never hit)."""
    from paper_figures.exploration_outcomes import finished_episodes
    from pets.results import Store

    path = tmp_path / "s.sqlite"
    with Store(path) as store:
        for rid, seed, status in [("a", 0, "done"), ("b", 1, "running")]:
            store.start_run(rid, "h", "sac", "MountainCarContinuous-v0", seed, {})
            for i, ret in enumerate([-1.0, 95.0]):
                store.log_metrics(rid, 999 * (i + 1), {"train/episode_return": ret})
            store.set_progress(rid, 2000 if status == "done" else 1500, status)
        store.add_to_sweep([("x", "p:SAC", 0, "p", "a", 2000), ("x", "p:SAC", 1, "p", "b", 2000)])
    rows, unfinished = finished_episodes(path, "x")
    assert unfinished == 1 and {r.run_id for r in rows} == {"a"}
    assert [r.episode_return for r in rows] == [-1.0, 95.0] and rows[0].label == "SAC"


def test_a_sweep_files_outcomes_need_every_run_finished(tmp_path):
    """--sweep-file is the committed form: one run not finished is a one-line refusal naming
    it, and once it is, the file's runs are read under the file's labels."""
    from lab.validation import UsageError
    from paper_figures.exploration_outcomes import sweep_file_episodes
    from pets.results import Store
    from pets.sweepfile import load_path

    file = tmp_path / "level.toml"
    file.write_text('name = "lvl"\nseeds = 2\nenv = "MountainCarContinuous-v0"\nsteps = 2000\n'
                    'learning_starts = 1000\nhidden = [32, 32]\n\n[[study]]\n'
                    'name = "power-0.0022"\npower = 0.0022\n'
                    'agents = [{ agent = "sac", label = "SAC" }]\n')
    specs = load_path(file).runs
    path = tmp_path / "s.sqlite"
    with Store(path) as store:
        for spec in specs:
            store.start_run(spec.run_id, "h", "sac", "MountainCarContinuous-v0", spec.seed, {})
            store.log_metrics(spec.run_id, 999, {"train/episode_return": 90.0 + spec.seed})
        store.set_progress(specs[0].run_id, 2000, "done")
        store.set_progress(specs[1].run_id, 1000, "running")
    with pytest.raises(UsageError, match=r"not finished .* \(1 of 2 runs are\)"):
        sweep_file_episodes(path, file)
    with Store(path) as store:
        store.set_progress(specs[1].run_id, 2000, "done")
    rows = sweep_file_episodes(path, file)
    assert [(r.label, r.study, r.seed, r.episode_return) for r in rows] == \
        [("SAC", "power-0.0022", 0, 90.0), ("SAC", "power-0.0022", 1, 91.0)]

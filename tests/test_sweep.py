"""Sweeps: file validation, the store (atomic, resumable, refuses foreign files), executors,
the scaling analysis on closed forms, and the results commands."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from lmclsvi import analysis
from lab.cli import main
from lab.store import SCHEMA_VERSION, StoreError
from lmclsvi.results import RunRecord, Store
from lmclsvi.sweep import pending_tasks, run_sweep
from lmclsvi.sweepfile import SweepFileError, load
from pets.results import Store as PetsStore

TINY = """
name = "tiny"
seeds = 2
episodes = 12
[[study]]
name = "T"
mdp = [{ family = "pl-bump", n_states = 3, feature_dim = 4, horizon = 2 }]
agents = [{ agent = "lmc-lsvi", lmc_steps = [3, 4, 5], ascent_steps = 3 }, { agent = "random" }]
"""


def test_grid_expands_lists_into_tasks_with_labels():
    sweep = load(TINY)
    assert len(sweep.tasks) == 4 and sweep.n_runs == 8
    assert [t.label for t in sweep.tasks][:3] == [f"T:lmc-lsvi[lmc_steps={j}]" for j in (3, 4, 5)]
    assert len({t.config_hash for t in sweep.tasks}) == 4
    assert sweep.tasks[0].mdp_params["seed"] == 0 and sweep.tasks[0].mdp_params["action_dim"] == 2


@pytest.mark.parametrize("text,match", [
    ("nme = 1\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"unknown key 'nme'"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain', lenght=3}]\nagents=[{agent='random'}]",
     r"study\[0\]\.mdp\[0\]: unknown key 'lenght'"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random', epsilonn=0.1}]",
     r"study\[0\]\.agents\[0\]: unknown key 'epsilonn'"),
    ("episodes=5\nseeds='x'\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"seeds must be a count >= 1 or a list"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain', n_states=0}]\nagents=[{agent='random'}]",
     r"study\[0\]\.mdp\[0\]: chain: n_states must be an integer in \[2, 200\], got 0"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='lmc-lsvi', lmc_steps=0}]",
     r"study\[0\]\.agents\[0\]: lmc_steps must be an integer >= 1"),
    ("episodes=0\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"study\[0\]\.episodes must be an integer >= 1"),
    ("episodes=5\n[[study]]\nmdp=[{family='nope'}]\nagents=[{agent='random'}]",
     r"study\[0\]\.mdp\[0\]\.family must be one of"),
    ("episodes=5", r"needs at least one \[\[study\]\] table"),
    ("episodes = [", r"not valid TOML"),
    # strict types: nothing coerced, nothing empty, nothing ambiguous
    ("episodes=5\n[[study]]\nmdp=[{family='chain', n_states='5'}]\nagents=[{agent='random'}]",
     r"n_states must be an integer in \[2, 200\], got '5'"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random', label=5}]",
     r"label must be a non-empty printable string"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain'}]\n"
     "agents=[{agent='lmc-lsvi', label=5, lmc_steps=[2, 3]}]", r"label must be a non-empty"),
    ("description={a=1}\nepisodes=5\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"description must be a str"),
    ("name=''\nepisodes=5\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"name must be a non-empty printable string"),
    ("name=\"a\\u0000b\"\nepisodes=5\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"name must be a non-empty printable string"),
    ("episodes=[]\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"episodes: an empty list expands to no runs"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain'}]\n"
     "agents=[{agent='random', label='x'}, {agent='eps-greedy', label='x'}]",
     r"two agents have the label 'x'"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='lmc-lsvi', mode='theory'}]",
     r"agent 'lmc-lsvi' on chain: mode='theory' needs Prop. C.3's t\*"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain', n_states=[[3]]}]\nagents=[{agent='random'}]",
     r"a grid is a flat list of values"),
    ("episodes=5\nseeds=[1.5]\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"seeds must be a count >= 1 or a list of distinct seeds"),
    ("episodes=5\nseeds=[4294967296]\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"seeds must be a count >= 1 or a list of distinct seeds in \[0, 4294967295\]"),
    ("episodes=5\nseeds=1000000000\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='random'}]",
     r"seeds must be a count in \[1, 1,000,000\]"),
    ("episodes=5\n[[study]]\nmdp=[{family='chain'}]\n"
     f"agents=[{{agent='random', epsilon={list(range(1000))}, ucb_scale={list(range(1, 1001))}}}]",
     r"the grid has 1,000,000 tasks and 1,000,000 runs, more than one sweep holds"),
])
def test_invalid_sweep_files_name_the_key(text, match):
    with pytest.raises(SweepFileError, match=match):
        load(text)


def test_a_sweep_file_that_is_not_utf8_is_one_line(tmp_path, capsys):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes("name = 'caf\u00e9'\n".encode("latin-1"))
    assert main(["sweep", str(bad), "--dry-run", "--store", str(tmp_path / "s.sqlite")]) == 2
    err = capsys.readouterr().err
    assert "is not UTF-8 text" in err and len(err.strip().splitlines()) == 1


def test_a_huge_grid_is_refused_with_its_size_at_once(tmp_path, capsys):
    huge = tmp_path / "huge.toml"
    huge.write_text("episodes=5\n[[study]]\nmdp=[{family='chain'}]\n"
                    f"agents=[{{agent='random', epsilon={[i / 1000 for i in range(1000)]}, "
                    f"ucb_scale={list(range(1, 1001))}}}]")
    start = time.perf_counter()
    assert main(["sweep", str(huge), "--dry-run", "--store", str(tmp_path / "s.sqlite")]) == 2
    assert time.perf_counter() - start < 5.0              # counted, not expanded
    assert "1,000,000 tasks" in capsys.readouterr().err


def test_address_without_the_ray_executor_is_refused(tmp_path, capsys):
    assert main(["sweep", "smoke", "--address", "1.2.3.4:6379", "--store",
                 str(tmp_path / "s.sqlite")]) == 2
    assert "address is for the ray executor only" in capsys.readouterr().err
    assert not (tmp_path / "s.sqlite").exists()


def test_store_refuses_foreign_files_and_never_touches_them(tmp_path):
    text = tmp_path / "notes.sqlite"
    text.write_text("my notes")
    with pytest.raises(StoreError, match="not a results store"):
        Store(text)
    assert text.read_text() == "my notes"
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as db:
        db.execute("CREATE TABLE things (x)")
    before = other.read_bytes()
    with pytest.raises(StoreError, match="SQLite file but not a results store"):
        Store(other)
    assert other.read_bytes() == before
    shared = tmp_path / "shared.sqlite"                 # the deep-RL side wrote first
    PetsStore(shared).db.close()
    Store(shared).close()
    lookalike = tmp_path / "lookalike.sqlite"           # another program's pets_* table
    with sqlite3.connect(lookalike) as db:
        db.execute("CREATE TABLE pets_runs (run_id TEXT)")
    before = lookalike.read_bytes()
    with pytest.raises(StoreError, match="no meta table"):
        Store(lookalike)
    assert lookalike.read_bytes() == before
    future = tmp_path / "future.sqlite"
    Store(future).close()
    with sqlite3.connect(future) as db:
        db.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION + 1),))
    with pytest.raises(StoreError, match=f"schema version {SCHEMA_VERSION + 1}"):
        Store(future)


def _arrays(path):
    with Store(path, readonly=True) as store:
        return {(r.config_hash, r.seed): (r.regret, r.diagnostics["lmc_steps"]) for r in store.runs()}


def test_rerun_skips_finished_runs_and_worker_processes_store_the_same(tmp_path):
    sweep = load(TINY)
    with Store(tmp_path / "pool.sqlite") as store:
        assert run_sweep(sweep, store, workers=2, progress=False) == 4
    with Store(tmp_path / "s.sqlite") as store:
        assert run_sweep(sweep, store, progress=False) == 4
        assert pending_tasks(sweep, store) == []
        assert run_sweep(sweep, store, progress=False) == 0
        assert len(store.runs()) == 8
    pool, serial = _arrays(tmp_path / "pool.sqlite"), _arrays(tmp_path / "s.sqlite")
    assert pool.keys() == serial.keys()
    assert all(np.array_equal(pool[k][0], serial[k][0]) for k in pool)


def test_kill_9_then_resume_equals_an_uninterrupted_sweep(tmp_path):
    sweep_file = tmp_path / "tiny.toml"
    sweep_file.write_text(TINY)
    killed, clean = tmp_path / "killed.sqlite", tmp_path / "clean.sqlite"
    cmd = [sys.executable, "-m", "lab.cli", "sweep", str(sweep_file), "--no-progress"]
    proc = subprocess.Popen(cmd + ["--store", str(killed)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    stored = 0
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
        if killed.exists():
            try:
                with sqlite3.connect(killed, timeout=1) as db:
                    stored = db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
            except sqlite3.OperationalError:
                continue
            if stored >= 2:
                break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert 2 <= stored < 8, f"kill landed after {stored} runs: the test needs a partial store"
    subprocess.run(cmd + ["--store", str(killed)], check=True, capture_output=True)
    subprocess.run(cmd + ["--store", str(clean)], check=True, capture_output=True)
    resumed, uninterrupted = _arrays(killed), _arrays(clean)
    assert resumed.keys() == uninterrupted.keys() and len(resumed) == 8
    for key in resumed:
        assert np.array_equal(resumed[key][0], uninterrupted[key][0])
        assert np.array_equal(resumed[key][1], uninterrupted[key][1])


def test_ray_executor_stores_what_the_local_executor_stores(tmp_path):
    pytest.importorskip("ray")
    sweep = load(TINY.replace("lmc_steps = [3, 4, 5]", "lmc_steps = 3"))
    with Store(tmp_path / "local.sqlite") as store:
        run_sweep(sweep, store, progress=False)
    with Store(tmp_path / "ray.sqlite") as store:
        run_sweep(sweep, store, executor="ray", workers=2, progress=False)
    local, ray_runs = _arrays(tmp_path / "local.sqlite"), _arrays(tmp_path / "ray.sqlite")
    assert local.keys() == ray_runs.keys() and len(local) == 4
    for key in local:
        assert np.array_equal(local[key][0], ray_runs[key][0])


# -- analysis: closed forms ----------------------------------------------------------------


def _record(label, regret, seed=0, d=8, H=5, family="pl-bump", extra=None):
    params = {"n_states": 20, "feature_dim": d, "horizon": H, "action_dim": 2, "seed": 0,
              **(extra or {})}
    agent = {"agent": "lmc-lsvi", "mode": "tuned"}
    from lmclsvi.results import config_hash
    return RunRecord(config_hash(family, params, agent, len(regret), label), seed, "syn", label,
                     family, params, agent, 20, d, 2, H, len(regret), 1.0, 0.0, 0.0, "t",
                     np.asarray(regret, float), {})


def _increments(cumulative):
    return np.diff(np.concatenate([[0.0], cumulative]))


def test_exponent_in_T_recovers_a_power_law_and_the_verdicts_follow():
    k = np.arange(1, 2001)
    sqrt_runs = [_record("T:a", _increments(c * np.sqrt(5 * k)), seed=s) for s, c in enumerate((1, 1.2, 0.9))]
    linear_runs = [_record("T:b", _increments(c * 5 * k), seed=s) for s, c in enumerate((1, 1.1))]
    rep = analysis.report(sqrt_runs + linear_runs)
    by_label = {r["label"]: r for r in rep["runs"]}
    assert by_label["T:a"]["exponent_T"] == pytest.approx(0.5, abs=1e-6)
    assert by_label["T:b"]["exponent_T"] == pytest.approx(1.0, abs=1e-6)
    assert "contradicts" in by_label["T:b"]["exponent_T_verdict"]
    assert "non-increasing" in by_label["T:a"]["ratio_verdict"]
    assert "INCREASING" in by_label["T:b"]["ratio_verdict"]
    lo, hi = by_label["T:a"]["final_regret_ci"]
    finals = [c * np.sqrt(5 * 2000) for c in (1, 1.2, 0.9)]
    assert min(finals) - 1e-9 <= lo <= np.mean(finals) <= hi <= max(finals) + 1e-9


def test_exponents_in_d_and_H_across_the_sweep():
    runs = []
    for d in (4, 8, 16):
        for s, c in enumerate((1.0, 1.1)):
            runs.append(_record("d:x", _increments(np.full(10, 0.0)) + np.r_[np.zeros(9), c * d ** 1.5], s, d=d))
    for H in (3, 5, 10):
        for s in range(2):
            runs.append(_record("H:x", np.r_[np.zeros(9), 2.0 * H ** 2], s, H=H))
    scaling = {s["variable"]: s for s in analysis.report(runs)["scaling"]}
    assert scaling["d"]["exponent"] == pytest.approx(1.5, abs=1e-9)
    assert scaling["H"]["exponent"] == pytest.approx(2.0, abs=1e-9)
    assert scaling["H"]["theorem"] == 2.0 and scaling["d"]["theorem"] == 1.5


# -- commands ------------------------------------------------------------------------------


def test_results_report_and_figures_commands(tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    with Store(store) as s:
        run_sweep(load(TINY), s, progress=False)
    assert main(["results", "ls", "--store", str(store)]) == 0
    assert "T:lmc-lsvi[lmc_steps=4]" in capsys.readouterr().out
    csv_path = tmp_path / "runs.csv"
    assert main(["results", "export", "--store", str(store), "--csv", str(csv_path)]) == 0
    lines = csv_path.read_text().splitlines()
    assert len(lines) == 1 + 8 * 12 and lines[0].startswith("sweep,label,config_hash,seed")
    capsys.readouterr()
    assert main(["report", "--store", str(store), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert {r["label"] for r in rep["runs"]} >= {"T:random"}
    assert main(["figures", "theory", "--store", str(store), "--out", str(tmp_path / "f")]) == 0
    assert (tmp_path / "f" / "regret_vs_T.png").stat().st_size > 1000


def test_commands_refuse_a_missing_store_with_one_line(tmp_path, capsys):
    assert main(["report", "--store", str(tmp_path / "none.sqlite")]) == 2
    err = capsys.readouterr().err
    assert "no results store at" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.toml"
    bad.write_text("episodes = 3\n[[study]]\nmdp=[{family='chain', n_states=1}]\nagents=[{agent='random'}]")
    assert main(["sweep", str(bad), "--store", str(tmp_path / "x.sqlite")]) == 2
    err = capsys.readouterr().err
    assert "n_states must be an integer in [2, 200], got 1" in err
    assert not (tmp_path / "x.sqlite").exists()


def test_dry_run_prints_the_grid_and_creates_nothing(tmp_path, capsys):
    store = tmp_path / "y.sqlite"
    assert main(["sweep", "quick", "--dry-run", "--store", str(store)]) == 0
    out = capsys.readouterr().out
    assert "26 tasks, 104 runs" in out and "tstar:lmc-lsvi[ascent_steps=30]" in out
    assert not store.exists()


def test_an_implicit_default_and_the_same_value_written_out_are_one_run():
    """The hash is of the resolved settings (``AgentConfig`` and the family's resolved
    parameters), not of the keys as written: two files that differ only in spelling out a
    default name the same runs (two loads: within one study the two would be a duplicate)."""
    from lmclsvi.config import AgentConfig
    import synthetic_mdps as sm
    implicit = load("episodes=5\n[[study]]\nmdp=[{family='chain'}]\nagents=[{agent='eps-greedy'}]")
    n_states = sm.make("chain").params["n_states"]
    explicit = load(f"episodes=5\n[[study]]\nmdp=[{{family='chain', n_states={n_states}}}]\n"
                    f"agents=[{{agent='eps-greedy', epsilon={AgentConfig.epsilon!r}, "
                    f"mode='tuned', n_chains=1}}]")
    assert implicit.tasks[0].config_hash == explicit.tasks[0].config_hash
    other = load("episodes=5\n[[study]]\nmdp=[{family='chain'}]\n"
                 "agents=[{agent='eps-greedy', epsilon=0.2}]")          # negative control
    assert other.tasks[0].config_hash != implicit.tasks[0].config_hash
    with pytest.raises(SweepFileError, match="the same run appears twice"):
        load("episodes=5\n[[study]]\nmdp=[{family='chain'}]\n"
             f"agents=[{{agent='eps-greedy'}}, {{agent='eps-greedy', label='b', "
             f"epsilon={AgentConfig.epsilon!r}}}]")


def test_program_jobs_deal_a_large_group_over_the_workers_once_each():
    from lmclsvi.presets import preset
    from lmclsvi.sweep import program_groups, program_jobs
    tasks = list(preset("assumptions-smoke").tasks)
    groups = program_groups(tasks)
    for workers in (1, 2, 3):
        jobs = program_jobs(tasks, workers)
        flat = [t for job in jobs for t in job]
        assert sorted(t.config_hash for t in flat) == sorted(t.config_hash for t in tasks)
        # each job runs one program; a group is split into min(workers, size) jobs
        assert len(jobs) == sum(min(workers, len(g)) for g in groups)
        for job in jobs:
            assert len({t.agent_config["ascent_starts"] for t in job}) == 1
    # round-robin: both halves of the t* grid hold every t* (cheap and costly mixed)
    first, second = program_jobs(tasks, 2)[:2]
    assert ({t.agent_config["ascent_steps"] for t in first}
            == {t.agent_config["ascent_steps"] for t in second})

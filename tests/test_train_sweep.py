"""lmclsvi train-sweep: deep-RL sweep files, presets, resume after kill -9 equal to an
uninterrupted sweep, Ray equal to local, dry runs that write nothing."""
import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("flax")
pytest.importorskip("gymnasium")

from lab.cli import main  # noqa: E402
from pets import checkpoint, cost as cost_model, sweep as runner  # noqa: E402
from pets.config import AGENTS  # noqa: E402
from pets.sweep_presets import PRESETS, preset  # noqa: E402
from pets.sweepfile import SweepFileError, load  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

# Two agents x one seed on InvertedPendulum: 240 steps, a checkpoint (one job) every 60.
TINY = """
name = "tiny"
seeds = 1
env = "InvertedPendulum-v5"
steps = 240
learning_starts = 80
eval_every = 120
eval_episodes = 1
log_every = 40
checkpoint_every = 60
hidden = [16, 16]
batch_size = 16
[[study]]
name = "T"
agents = [
  { agent = "sac" },
  { agent = "pets-sac", n_chains = 3, chains_per_step = 2, n_init = 3, n_grad_steps = 3, epsilon = 0.5 },
]
"""


# -- sweep files ---------------------------------------------------------------------------

def test_lists_expand_into_a_grid_with_labels_and_tuple_fields_stay_values():
    sweep = load("""
seeds = [3, 4]
steps = 300
learning_starts = 100
[[study]]
name = "S"
env = ["InvertedPendulum-v5", "Hopper-v5"]
hidden = [32, 32]
agents = [{ agent = "sac" }, { agent = "pets-sac", label = "P", n_chains = [2, 5] }]
""")
    assert sweep.n_runs == 2 * (1 + 2) * 2
    labels = sorted({r.label for r in sweep.runs})
    assert labels == ["S:P[env=Hopper-v5,n_chains=2]", "S:P[env=Hopper-v5,n_chains=5]",
                      "S:P[env=InvertedPendulum-v5,n_chains=2]",
                      "S:P[env=InvertedPendulum-v5,n_chains=5]",
                      "S:sac[env=Hopper-v5]", "S:sac[env=InvertedPendulum-v5]"]
    cfg = sweep.runs[0].config()
    assert cfg.sac.hidden == (32, 32) and cfg.steps == 300 and {r.seed for r in sweep.runs} == {3, 4}
    assert cfg.checkpoint_every == 10_000                  # a sweep checkpoints by default
    grid = load("steps=300\nlearning_starts=100\n[[study]]\nhidden=[[8, 8], [16, 16]]\n"
                "agents=[{agent='sac'}]")
    assert sorted(r.config().sac.hidden for r in grid.runs) == [(8, 8), (16, 16)]
    assert len({r.run_id for r in sweep.runs}) == sweep.n_runs


@pytest.mark.parametrize("text,match", [
    ("stepz=1\n[[study]]\nagents=[{agent='sac'}]", r"unknown key 'stepz'"),
    ("[[study]]\nagents=[{agent='sac', lrr=1}]", r"study\[0\]\.agents\[0\]: unknown key 'lrr'"),
    ("[[study]]\nagents=[{agent='no-such-agent'}]",
     r"agents\[0\]\.agent: 'no-such-agent' is not an agent of this installation \(agents: sac"),
    ("[[study]]\nagents=[{agent='sac', steps=0}]", r"TrainConfig\.steps must be an integer >= 1"),
    ("[[study]]\nstore='x.sqlite'\nagents=[{agent='sac'}]", r"'store' is set by the sweep"),
    ("[[study]]\nagents=[{agent='sac', seed=3}]", r"'seed' is set by the sweep"),
    ("[[study]]\nagents=[{agent='sac', checkpoint_every=0}]",
     r"checkpoint_every must be an integer >= 1 in a sweep"),
    ("steps=[1, 2]\n[[study]]\nagents=[{agent='sac'}]", r"a grid belongs in a study"),
    ("[[study]]\nagents=[{agent='sac', hidden=[[1], 2]}]", r"hidden: a tuple field takes"),
    ("[[study]]\nagents=[{agent='sac', env='Nope-v5'}]", r"TrainConfig\.env must be one of"),
    ("[[study]]\nagents=[{agent='sac', label='a'}, {agent='pets-sac', label='a'}]",
     r"two runs have the label 'T:a'|two runs have the label 'study0:a'"),
    ("[[study]]\nagents=[{agent='sac', steps=[6000, 7000]}]",
     r"are the same run .* but differ in steps \(6000 vs 7000\)"),
    ("seeds=0\n[[study]]\nagents=[{agent='sac'}]", r"seeds must be a count in \[1"),
    ("[[study]]\nagents=[]", r"agents must be a non-empty list of tables"),
    ("name='x'", r"needs at least one \[\[study\]\] table"),
    ("[[study]]\nagents=[{agent='sac', epsilon=" + str([i / 1e5 for i in range(20000)]) + "}]",
     r"more than 10,000 runs"),
])
def test_invalid_sweep_files_name_the_key_in_one_line(text, match):
    with pytest.raises(SweepFileError, match=match) as err:
        load(text)
    assert "\n" not in str(err.value)


def test_one_run_in_two_studies_is_trained_once():
    text = TINY + TINY[TINY.index("[[study]]"):].replace('name = "T"', 'name = "U"')
    sweep = load(text)
    assert sweep.n_runs == 4 and len(sweep.unique()) == 2


def test_presets_have_the_captions_seeds_and_tasks_or_refuse_missing_agents_in_one_line():
    import tomllib
    expect = {"fig1": (5, {"Hopper-v5", "HalfCheetah-v5", "AntTruncated-v5"}),
              "fig2": (5, {"Hopper-v5", "HalfCheetah-v5", "Ant-v5"}),
              "fig3": (8, {"Walker2d-v5", "AntTruncated-v5", "HumanoidTruncated-v5"}),
              "fig5a": (3, {"HalfCheetah-v5"}), "fig5b": (3, {"Hopper-v5"}),
              "fig6": (8, {"InvertedPendulum-v5", "Hopper-v5", "HalfCheetah-v5"})}
    for name in PRESETS:
        data = tomllib.loads(PRESETS[name])
        agents = {a["agent"] for s in data["study"] for a in s["agents"]}
        if not agents <= set(AGENTS):
            with pytest.raises(SweepFileError, match="is not an agent of this installation") as e:
                preset(name)
            assert "\n" not in str(e.value)
            continue
        sweep = preset(name)
        if name in expect:
            seeds, envs = expect[name]
            assert {r.seed for r in sweep.runs} == set(range(seeds)), name
            assert {r.config().env for r in sweep.runs} == envs, name
    fig5a = preset("fig5a")
    assert sorted({r.config().langevin.n_chains for r in fig5a.runs}) == [1, 10, 50]
    assert {r.config().steps for r in preset("fig1").runs} == {125_000, 400_000, 300_000}


# -- running: one writer, resume, kill -9, Ray ---------------------------------------------

def _rows(path):
    """Everything a sweep stored except wall-clock timings, by run id."""
    db = sqlite3.connect(path)
    runs = db.execute("SELECT run_id, status, steps_done FROM pets_runs ORDER BY run_id").fetchall()
    evals = db.execute("SELECT run_id, step, mean_return, returns_json FROM pets_evals "
                       "ORDER BY run_id, step").fetchall()
    metrics = db.execute("SELECT run_id, step, name, value FROM pets_metrics WHERE "
                         "name != 'steps_per_sec' ORDER BY run_id, step, name").fetchall()
    members = db.execute("SELECT sweep, label, seed, run_id, steps FROM pets_sweep_runs "
                         "ORDER BY label").fetchall()
    db.close()
    return runs, evals, metrics, members


def _final_params(store):
    """The networks of each run's last checkpoint, as bytes."""
    out = {}
    for path in sorted(runner.checkpoint_dir_for(store).glob("*.pkl")):
        ck = checkpoint.read(path)
        leaves = [ck["learner_state"], ck["ens_state"]]
        import jax
        out[path.stem] = (ck["step"], [hashlib.sha256(memoryview(x)).hexdigest()
                                       for x in jax.tree.leaves(leaves)])
    return out


def _cmd(sweep_file, store):
    # a fresh process: float32 whatever this pytest process has switched on
    return [sys.executable, "-m", "pets", "train-sweep", str(sweep_file), "--store", str(store),
            "--no-progress"]


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
            "JAX_PLATFORMS": "cpu"}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    root = tmp_path_factory.mktemp("clean")
    (root / "tiny.toml").write_text(TINY)
    subprocess.run(_cmd(root / "tiny.toml", root / "clean.sqlite"), check=True,
                   capture_output=True, env=_env(), cwd=root)
    return root


def test_an_uninterrupted_sweep_stores_every_run_done(uninterrupted):
    runs, evals, metrics, members = _rows(uninterrupted / "clean.sqlite")
    assert [(status, n) for _, status, n in runs] == [("done", 240), ("done", 240)]
    assert len(members) == 2 and {m[4] for m in members} == {240}
    assert {e[1] for e in evals} == {120, 240} and metrics
    steps = {step for step, _ in _final_params(uninterrupted / "clean.sqlite").values()}
    assert steps == {240}


def test_kill_9_loses_at_most_one_interval_and_the_resumed_sweep_is_bit_identical(
        uninterrupted, tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY)
    store = tmp_path / "killed.sqlite"
    proc = subprocess.Popen(_cmd(tmp_path / "tiny.toml", store), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=_env(), cwd=tmp_path)
    progress, deadline = [], time.time() + 400
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
        if not store.exists():         # connecting would create it (an empty file: refused)
            continue
        try:
            db = sqlite3.connect(f"{store.as_uri()}?mode=ro", uri=True, timeout=1)
            progress = db.execute("SELECT run_id, steps_done, status FROM pets_runs").fetchall()
            db.close()
        except sqlite3.OperationalError:
            continue
        # Mid-run, with a checkpoint file past the first metrics row (80): the sweep writes a
        # job's rows before its checkpoint, so the store alone can be one interval ahead.
        ckdir = runner.checkpoint_dir_for(store)
        if any(120 <= n < 240 and (checkpoint.header_step(ckdir / f"{rid}.pkl") or 0) >= 120
               for rid, n, _ in progress):
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    in_flight = [(rid, n) for rid, n, status in progress if status == "running" and n >= 120]
    assert in_flight, f"the kill must land mid-run (store said {progress})"
    # What the killed sweep left: each run's checkpoint is at most one interval behind what
    # it would have reached (its rows and its file agree on the step, or the file is ahead).
    ckpts = _final_params(store)
    with sqlite3.connect(store) as db:
        stored = dict(db.execute("SELECT run_id, steps_done FROM pets_runs").fetchall())
        before = db.execute("SELECT run_id, step, value FROM pets_metrics WHERE "
                            "name='steps_per_sec' ORDER BY run_id, step").fetchall()
    for rid, _ in in_flight:
        assert ckpts[rid][0] >= stored[rid] - 60 and ckpts[rid][0] % 60 == 0
    subprocess.run(_cmd(tmp_path / "tiny.toml", store), check=True, capture_output=True,
                   env=_env(), cwd=tmp_path)
    assert _rows(store) == _rows(uninterrupted / "clean.sqlite")
    assert _final_params(store) == _final_params(uninterrupted / "clean.sqlite")
    # The resumed sweep continued from the checkpoints: rows up to each checkpoint were not
    # recomputed (their wall-clock steps/s are the killed process's own values).
    with sqlite3.connect(store) as db:
        after = set(db.execute("SELECT run_id, step, value FROM pets_metrics WHERE "
                               "name='steps_per_sec'").fetchall())
    kept = [row for row in before if row[1] <= ckpts[row[0]][0]]
    assert kept and set(kept) <= after
    # A rerun of the finished sweep trains nothing.
    from pets.results import Store
    with_status = Store(store, readonly=True)
    the_plan = runner.plan(load(TINY), with_status.run_status())
    with_status.close()
    assert not the_plan.todo and len(the_plan.done) == 2


def test_ray_executor_stores_what_the_local_executor_stores(uninterrupted, tmp_path):
    pytest.importorskip("ray")
    store = tmp_path / "ray.sqlite"
    runner.run_sweep(load(TINY), store, executor="ray", workers=2, progress=False)
    assert _rows(store) == _rows(uninterrupted / "clean.sqlite")
    assert _final_params(store) == _final_params(uninterrupted / "clean.sqlite")


def test_the_generic_executor_runs_every_chain_to_its_end_on_each_executor():
    """Chains of follow-up jobs: job "d/n" -> basename "n" -> job "d/n+1" until 3 (a library
    function, so spawned processes and Ray workers can import it)."""
    import posixpath

    from lab.executor import execute
    kinds = [("local", 1), ("local", 2)]
    try:
        import ray  # noqa: F401
        kinds.append(("ray", 2))
    except ImportError:
        pass
    for executor, workers in kinds:
        seen = []

        def on_result(job, result):
            seen.append((job, result))
            n = int(result)
            return f"d/{n + 1}" if job.startswith("d/") and n < 3 else None
        for chain in (None, lambda job, r: f"d/{int(r) + 1}" if job.startswith("d/") and
                      int(r) < 3 else None):
            seen.clear()
            # chain (Ray: one task per chain) follows the same rule as on_result
            assert execute(["d/1", "e/5"], posixpath.basename, on_result, executor, workers,
                           chain=chain) == 4
            assert sorted(seen) == [("d/1", "1"), ("d/2", "2"), ("d/3", "3"), ("e/5", "5")], \
                executor
            assert [j for j, _ in seen if j.startswith("d/")] == ["d/1", "d/2", "d/3"]


# -- dry runs ---------------------------------------------------------------------------------

def _digests(root):
    return {p.relative_to(root): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_dry_run_prints_the_grid_and_cost_from_stored_speeds_and_writes_nothing(
        uninterrupted, tmp_path, capsys, monkeypatch):
    import shutil
    shutil.copy(uninterrupted / "clean.sqlite", tmp_path / "s.sqlite")
    longer = tmp_path / "longer.toml"
    longer.write_text(TINY.replace("steps = 240", "steps = 480"))
    monkeypatch.chdir(tmp_path)
    before = _digests(tmp_path)
    calls = []
    monkeypatch.setattr(cost_model, "calibrate", lambda spec, steps: calls.append(spec) or
                        cost_model.Calibration(step_s=0.01, compile_s=30.0, eval_s=2.0))
    assert main(["train-sweep", str(longer), "--store", "s.sqlite", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "0 done and 0 failed" in out and "2 to train" in out
    assert "240" in out and out.count("stored") >= 2 and not calls   # 480 - 240 left, stored speeds
    assert "projected:" in out and "with 1 worker(s)" in out
    # Settings the store never ran: no training unless --calibrate asks for it.
    assert main(["train-sweep", "fig2-reduced", "--store", "new.sqlite", "--dry-run",
                 "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert not calls and "unknown" in out and "--calibrate measures" in out
    assert main(["train-sweep", "fig2-reduced", "--store", "new.sqlite", "--dry-run",
                 "--workers", "2", "--calibrate"]) == 0
    out = capsys.readouterr().out
    assert "calibrated" in out and len(calls) == 2 and "with 2 worker(s)" in out
    assert _digests(tmp_path) == before and not (tmp_path / "new.sqlite").exists()


def test_a_dry_run_prices_a_setting_never_run_from_the_same_agent_and_task(
        uninterrupted, tmp_path, capsys, monkeypatch):
    """Another network size of a stored (agent, task): its speed is the stored runs' median
    ("similar"), in seconds, with no calibration run."""
    import shutil
    shutil.copy(uninterrupted / "clean.sqlite", tmp_path / "s.sqlite")
    wider = tmp_path / "wider.toml"
    wider.write_text(TINY.replace("hidden = [16, 16]", "hidden = [32, 32]"))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cost_model, "calibrate", lambda spec, steps: pytest.fail("calibrated"))
    assert main(["train-sweep", str(wider), "--store", "s.sqlite", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "2 to train" in out and out.count("similar") >= 2 and "unknown" not in out
    assert "projected:" in out and "without a known speed" not in out


def test_a_run_stored_with_other_evaluation_settings_is_refused_in_one_line(
        uninterrupted, tmp_path, capsys):
    import shutil
    shutil.copy(uninterrupted / "clean.sqlite", tmp_path / "s.sqlite")
    other = tmp_path / "other.toml"
    other.write_text(TINY.replace("eval_every = 120", "eval_every = 60"))
    before = (tmp_path / "s.sqlite").read_bytes()
    assert main(["train-sweep", str(other), "--store", str(tmp_path / "s.sqlite")]) == 2
    err = capsys.readouterr().err
    assert "is in the store with eval_every=120, this sweep asks eval_every=60" in err
    assert len(err.strip().splitlines()) == 1
    assert (tmp_path / "s.sqlite").read_bytes() == before


# -- reading a sweep back: figures deep, results export -------------------------------------

def _files(root):
    """Every file under ``root`` (the store, its checkpoints, any -wal/-shm) with its digest."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_figures_deep_and_export_read_the_sweep_and_change_no_file(uninterrupted, tmp_path,
                                                                   capsys):
    import csv
    store = uninterrupted / "clean.sqlite"
    db = sqlite3.connect(f"{store.as_uri()}?immutable=1", uri=True)   # writes nothing
    stored = db.execute(
        "SELECT s.sweep, s.study, r.env, s.label, e.run_id, s.seed, e.step, e.mean_return "
        "FROM pets_evals e JOIN pets_sweep_runs s USING (run_id) JOIN pets_runs r "
        "USING (run_id) ORDER BY s.label, e.step").fetchall()
    db.close()
    before = _files(uninterrupted)
    assert main(["figures", "deep", "--sweep", "tiny", "--store", str(store),
                 "--out", str(tmp_path / "figs")]) == 0
    out = capsys.readouterr().out
    for ext in ("png", "pdf"):
        assert (tmp_path / "figs" / f"tiny_T_InvertedPendulum-v5.{ext}").stat().st_size > 1000
    # one curve per agent label of the sweep file (not run ids), with its final IQM row
    assert "| sac | 1 | 240 |" in out and "| pets-sac | 1 | 240 |" in out
    assert "pets-sac-InvertedPendulum" not in out.split("\n", 1)[1]
    assert main(["results", "export", "--train-sweep", "tiny", "--store", str(store),
                 "--csv", str(tmp_path / "c.csv")]) == 0
    assert "wrote 4 evaluations of 2 runs" in capsys.readouterr().out
    rows = list(csv.reader(open(tmp_path / "c.csv")))
    assert rows[0] == ["sweep", "study", "env", "label", "run_id", "seed", "step", "mean_return"]
    assert len(stored) == 4 and sorted(rows[1:]) == sorted(
        [sw, st, env, label.split(":", 1)[1], rid, str(seed), str(step), repr(ret)]
        for sw, st, env, label, rid, seed, step, ret in stored)
    assert main(["results", "export", "--train-sweep", "tiny", "--label", "sac", "--store",
                 str(store), "--csv", str(tmp_path / "sac.csv")]) == 0
    assert [r[3] for r in csv.reader(open(tmp_path / "sac.csv"))][1:] == ["sac", "sac"]
    assert _files(uninterrupted) == before           # byte for byte, and no -wal / -shm


def test_figures_deep_and_export_refuse_bad_input_in_one_line(uninterrupted, tmp_path, capsys):
    from pets.results import Store
    store = str(uninterrupted / "clean.sqlite")
    empty = tmp_path / "started.sqlite"          # a sweep listed and started, nothing evaluated
    s = Store(empty)
    s.add_to_sweep([("fresh", "T:sac", 0, "T", "sac-x", 240)])
    s.start_run("sac-x", "h", "sac", "InvertedPendulum-v5", 0, {})
    s.close()
    (tmp_path / "notes.txt").write_text("not a store\n")
    before = _files(uninterrupted)
    cases = [
        (["figures", "deep", "--sweep", "nope", "--store", store],
         "no train-sweep 'nope' in .* \\(train-sweeps there: tiny\\)"),
        (["figures", "deep", "--sweep", "tiny", "--store", str(tmp_path / "missing.sqlite")],
         "no results store at"),
        (["figures", "deep", "--sweep", "tiny", "--store", str(tmp_path / "notes.txt")],
         "not a results store"),
        (["figures", "deep", "--sweep", "fresh", "--store", str(empty)],
         "train-sweep 'fresh' .* has no finished evaluation yet \\(1 runs listed, 1 started\\)"),
        (["figures", "deep", "--store", store], "--sweep"),
        (["results", "export", "--train-sweep", "nope", "--store", store], "no train-sweep"),
        (["results", "export", "--train-sweep", "fresh", "--store", str(empty)],
         "no finished evaluation"),
        (["results", "export", "--train-sweep", "tiny", "--sweep", "x", "--store", store],
         "--sweep names a theory sweep, --train-sweep a deep-RL one"),
        (["results", "export", "--train-sweep", "tiny", "--label", "SAC", "--store", store],
         "--label: no curve 'SAC' .* \\(curves: pets-sac; sac\\)"),
    ]
    import re
    for argv, pattern in cases:
        if argv[0] == "results":
            argv = argv + ["--csv", str(tmp_path / "never.csv")]
        else:
            argv = argv + ["--out", str(tmp_path / "never")]
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and re.search(pattern, err[0]), (argv, err)
    assert not (tmp_path / "never.csv").exists() and not (tmp_path / "never").exists()
    assert _files(uninterrupted) == before


# -- what a sweep costs: the dry run's projection --------------------------------------------

def test_run_cost_counts_the_steps_evaluations_and_refits_left():
    from pets.config import make_config
    cal = cost_model.Calibration(step_s=0.01, compile_s=5.0, eval_s=2.0, fit_s=1e-5,
                                 epochs=10, rollout_s=0.1)
    cfg = make_config(agent="mbpo", env="InvertedPendulum-v5", steps=2500, learning_starts=500,
                      eval_every=500, model_train_freq=250, rollout_schedule=(1, 15, 1, 1),
                      buffer_size=10_000, store=os.devnull)
    # 2000 learning steps; evaluations at 500, ..., 2500; refits at 500, 750, ..., 2500
    # (N = step, 80% of it trains: 10,800 rows in all) each with 1 x rollout_s (k = 1).
    cost = cost_model.run_cost(cfg, 0, cal)
    assert cost.train == pytest.approx(20.0) and cost.evals == pytest.approx(10.0)
    assert cost.model == pytest.approx(10_800 * 10 * 1e-5 + 9 * 0.1)
    # resumed at 1000: 1500 steps, evaluations 1500 / 2000 / 2500, refits 1250 ... 2500
    left = cost_model.run_cost(cfg, 1000, cal)
    assert (left.train, left.evals) == (pytest.approx(15.0), pytest.approx(6.0))
    assert left.model == pytest.approx(9000 * 10 * 1e-5 + 6 * 0.1)
    # the final evaluation counts where the budget is no multiple of eval_every; SAC: no model
    sac = make_config(agent="sac", env="InvertedPendulum-v5", steps=2500, learning_starts=500,
                      eval_every=1000, store=os.devnull)
    assert cost_model.run_cost(sac, 0, cal) == (pytest.approx(20.0), pytest.approx(6.0), 0.0)
    assert cost_model.run_cost(sac, 2500, cal).total == 0.0


def test_calibration_times_compilation_evaluations_and_model_rounds_apart():
    """A tiny MBPO: every part measured and finite; the first window's compilation is most of
    the calibration's wall time, and it is what the old projection left out."""
    sweep = load(TINY.replace('agents = [', 'agents = [{ agent = "mbpo", rollout_batch_size = '
                              '200, model_hidden = [16, 16], weight_decays = [0.0, 0.0, 0.0], '
                              'ensemble_size = 3, elites = 2 },'))
    spec = next(r for r in sweep.runs if r.config().agent == "mbpo")
    start = time.perf_counter()
    cal = cost_model.calibrate(spec, 40)
    wall = time.perf_counter() - start
    assert all(x > 0 for x in (cal.step_s, cal.eval_s, cal.fit_s, cal.rollout_s, cal.epochs))
    steady = (40 * cal.step_s
              + sum(cal.fit_s * 0.8 * n * cal.epochs + cal.rollout_s for n in (80, 100, 120)))
    assert 0 < cal.compile_s <= wall and cal.compile_s > steady
    cost = cost_model.run_cost(spec.config(), 0, cal)
    assert cost.model > 0 and cost.evals == pytest.approx(2 * cal.eval_s)


def test_on_ray_a_chain_is_one_task_that_makes_its_own_next_jobs():
    """With ``chain``, the Ray executor runs a chain in one task: the worker makes the next
    job (marked 'w' here), and every result still reaches on_result, in order."""
    pytest.importorskip("ray")
    import posixpath

    from lab.executor import execute
    seen = []

    def on_result(job, result):          # the driver's view of the chain
        seen.append((job, result))
        n = int(result.rstrip("w"))
        return f"d/{n + 1}" if job.startswith("d/") and n < 3 else None

    def chain(job, result):              # the worker's
        n = int(result.rstrip("w"))
        return f"d/{n + 1}w" if job.startswith("d/") and n < 3 else None
    assert execute(["d/1", "e/5"], posixpath.basename, on_result, "ray", 2, chain=chain) == 4
    assert sorted(seen) == [("d/1", "1"), ("d/2", "2w"), ("d/3", "3w"), ("e/5", "5")]

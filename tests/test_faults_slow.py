"""Faults beyond kill -9, end to end through the command lines (slow: ``pytest -m slow
tests/test_faults_slow.py``). Each fault is injected at three points of a run (early, mid,
late); what was committed before it must be intact, the process must say so in one line, and
a rerun must give what an uninterrupted run gives, bit for bit.

* a Ray worker killed (SIGKILL) mid-task, theory sweep and deep study (local Ray on
  127.0.0.1);
* a disk that fills: ``RLIMIT_FSIZE`` (EFBIG) for ``lmclsvi sweep``, ``lmclsvi train`` and
  ``lmclsvi train-sweep``, and a real full tmpfs (ENOSPC) where one can be mounted;
* a checkpoint cut short or with bytes changed under ``lmclsvi train --resume``;
* readers (``results export``, ``report``, ``figures theory``) while a sweep writes;
* SIGINT and SIGTERM during a sweep and during training, and a second Ctrl-C.
"""
import os
import resource
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from lmclsvi.results import Store
from test_faults import N_TASKS, SWEEP, _integrity, _stored_runs, signal_sweep

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
            "JAX_PLATFORMS": "cpu"}


def _theory(path) -> dict:
    """(config hash, seed) -> (regret, lmc_steps) bytes of every stored run."""
    with Store(path, readonly=True) as store:
        return {(r.config_hash, r.seed): (r.regret.tobytes(), r.diagnostics["lmc_steps"].tobytes())
                for r in store.runs()}


def _sweep_cmd(sweep_file, store, *extra):
    return [sys.executable, "-m", "lab.cli", "sweep", str(sweep_file), "--store", str(store),
            "--no-progress", *extra]


@pytest.fixture(scope="module")
def theory_clean(tmp_path_factory):
    root = tmp_path_factory.mktemp("theory-clean")
    (root / "s.toml").write_text(SWEEP)
    subprocess.run(_sweep_cmd(root / "s.toml", root / "clean.sqlite"), check=True,
                   capture_output=True, env=_env())
    runs = _theory(root / "clean.sqlite")
    assert len(runs) == 2 * N_TASKS
    return runs


def _limited(n_bytes):
    def apply():
        resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, resource.RLIM_INFINITY))
    return apply


def _last_line(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


# -- a disk that fills -----------------------------------------------------------------------

# Limits for SWEEP's store and WAL (2 seeds x 300 episodes per task, ~50 KB of WAL each),
# measured: the first fails as the new store is first opened (its -shm file cannot be sized),
# the second at the claims, the next three after 0, 1 and 2 committed tasks.
THEORY_LIMITS = {"create": 30_000, "claim": 40_000, "early": 60_000, "mid": 130_000,
                 "late": 215_000}


@pytest.mark.parametrize("point", list(THEORY_LIMITS))
def test_sweep_on_a_file_size_limit_stops_in_one_line_and_resumes_identically(
        tmp_path, theory_clean, point):
    (tmp_path / "s.toml").write_text(SWEEP)
    store = tmp_path / "s.sqlite"
    done = subprocess.run(_sweep_cmd(tmp_path / "s.toml", store), capture_output=True,
                          text=True, env=_env(), preexec_fn=_limited(THEORY_LIMITS[point]))
    assert done.returncode == 1, done.stderr
    line = _last_line(done.stderr)
    assert line.startswith(f"error: cannot write {store}: the file-size limit (ulimit -f, ")
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) <= 3
    if point == "create":                        # made (empty, whole), then unreadable
        assert line.endswith("(SQLITE_IOERR_SHMSIZE); nothing in it was changed")
        assert _integrity(store) == "ok" and _theory(store) == {}
    else:
        assert line.endswith("left); free space and rerun the same command to resume")
        assert _integrity(store) == "ok"
        kept = _theory(store)
        assert len(kept) < 2 * N_TASKS and len(kept) % 2 == 0        # whole tasks only
        assert all(theory_clean[k] == v for k, v in kept.items())
    again = subprocess.run(_sweep_cmd(tmp_path / "s.toml", store), capture_output=True,
                           text=True, env=_env())
    assert again.returncode == 0, again.stderr
    assert _theory(store) == theory_clean


def _mount(folder: Path, size: str) -> bool:
    if os.geteuid() != 0:
        return False
    folder.mkdir(exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                          capture_output=True).returncode == 0


@pytest.mark.parametrize("size, stored", [("96k", None), ("160k", 1), ("288k", 2)])
def test_sweep_on_a_full_tmpfs_stops_in_one_line_and_resumes_after_space_is_freed(
        tmp_path, theory_clean, size, stored):
    """96k: refused up front (the curves alone need more than is free), nothing created;
    160k and 288k: the disk fills after 1 and 2 committed tasks."""
    disk = tmp_path / "disk"
    if not _mount(disk, size):
        pytest.skip("cannot mount a tmpfs here (needs root); the file-size-limit tests cover it")
    try:
        (tmp_path / "s.toml").write_text(SWEEP)
        store = disk / "s.sqlite"
        done = subprocess.run(_sweep_cmd(tmp_path / "s.toml", store), capture_output=True,
                              text=True, env=_env())
        line = _last_line(done.stderr)
        assert "Traceback" not in done.stderr
        if stored is None:
            assert done.returncode == 2 and not store.exists(), done.stderr
            assert line.startswith("error: the 3 tasks to run store ") and "free at" in line
        else:
            assert done.returncode == 1, done.stderr
            assert line.startswith(f"error: cannot write {store}: the disk is full (ENOSPC); "
                                   f"every task committed before it is kept ({stored} tasks "
                                   f"stored this time")
            assert _integrity(store) == "ok"
            kept = _theory(store)
            assert len(kept) == 2 * stored and all(theory_clean[k] == v for k, v in kept.items())
        subprocess.run(["mount", "-o", "remount,size=16m", str(disk)], check=True)  # freed
        again = subprocess.run(_sweep_cmd(tmp_path / "s.toml", store), capture_output=True,
                               text=True, env=_env())
        assert again.returncode == 0, again.stderr
        assert _theory(store) == theory_clean
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


# -- deep side: training, checkpoints, train-sweep ---------------------------------------------

pytest.importorskip("flax")
pytest.importorskip("gymnasium")

from pets import checkpoint as ck  # noqa: E402
from test_train_sweep import TINY as DEEP, _final_params, _rows  # noqa: E402
from test_train_sweep import uninterrupted  # noqa: E402,F401  (the fixture deep_clean reads)

TRAIN = ["--agent", "sac", "--env", "InvertedPendulum-v5", "--learning-starts", "80",
         "--eval-every", "120", "--eval-episodes", "1", "--log-every", "40", "--hidden", "16,16",
         "--batch-size", "16", "--checkpoint-every", "60", "--no-progress"]


def _train(tmp_path, name, steps, *extra, **kw):
    cmd = [sys.executable, "-m", "lab.cli", "train", *TRAIN, "--steps", str(steps),
           "--store", str(tmp_path / f"{name}.sqlite"), "--checkpoint-dir",
           str(tmp_path / f"ck-{name}"), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, env=_env(), **kw)


def _train_rows(store):
    db = sqlite3.connect(store)
    try:
        evals = db.execute("SELECT step, mean_return, returns_json FROM pets_evals "
                           "ORDER BY step").fetchall()
        metrics = db.execute("SELECT step, name, value FROM pets_metrics WHERE name != "
                             "'steps_per_sec' ORDER BY step, name").fetchall()
        status = db.execute("SELECT status, steps_done FROM pets_runs").fetchall()
    finally:
        db.close()
    return evals, metrics, status


def _params(folder: Path):
    (path,) = sorted(folder.glob("*.pkl"))
    raw = ck.read(path)
    import jax
    return raw["step"], [np.asarray(x).tobytes() for x in jax.tree.leaves(raw["learner_state"])]


@pytest.fixture(scope="module")
def train_clean(tmp_path_factory):
    root = tmp_path_factory.mktemp("train-clean")
    done = _train(root, "clean", 240)
    assert done.returncode == 0, done.stderr
    sizes = sorted(p.stat().st_size for p in (root / "ck-clean").iterdir())
    return _train_rows(root / "clean.sqlite"), _params(root / "ck-clean"), sizes[-1]


@pytest.mark.parametrize("fraction", [0.35, 0.65, 0.95])           # early, mid, late
def test_train_on_a_file_size_limit_keeps_the_last_good_checkpoint_and_resumes_identically(
        tmp_path, train_clean, fraction):
    rows, params, final_size = train_clean
    done = _train(tmp_path, "t", 240, preexec_fn=_limited(int(fraction * final_size)))
    assert done.returncode == 1, done.stderr
    line = _last_line(done.stderr)
    assert line.startswith("error: cannot write ") and "the file-size limit" in line, line
    assert "Traceback" not in done.stderr
    folder = tmp_path / "ck-t"
    for path in folder.glob("*.pkl"):                 # what is there passes its check
        ck.read(path)
    assert not list(folder.glob(".*.tmp"))            # no temporary left behind
    again = _train(tmp_path, "t", 240, "--resume")
    assert again.returncode == 0, again.stderr
    assert _train_rows(tmp_path / "t.sqlite") == rows and _params(folder) == params


@pytest.mark.parametrize("harm", ["cut-early", "cut-mid", "cut-late", "flip-mid"])
def test_resume_refuses_a_harmed_checkpoint_and_continues_from_the_previous_one(
        tmp_path, train_clean, harm):
    rows, params, _ = train_clean
    assert _train(tmp_path, "t", 180).returncode == 0       # checkpoints at 60, 120, 180
    (path,) = (tmp_path / "ck-t").glob("*.pkl")
    blob = path.read_bytes()
    cut = {"cut-early": 20, "cut-mid": len(blob) // 2, "cut-late": len(blob) - 1}
    if harm in cut:
        path.write_bytes(blob[:cut[harm]])
    else:
        mid = len(blob) // 2
        path.write_bytes(blob[:mid] + bytes([blob[mid] ^ 0x10]) + blob[mid + 1:])
    done = _train(tmp_path, "t", 240, "--resume")
    assert done.returncode == 0, done.stderr
    notice = [ln for ln in done.stderr.splitlines() if ln.startswith("refused: ")]
    assert len(notice) == 1 and f"checkpoint {path}" in notice[0]
    assert notice[0].endswith("(step 120)")
    assert _train_rows(tmp_path / "t.sqlite") == rows and _params(tmp_path / "ck-t") == params


def test_resume_with_no_good_checkpoint_says_how_to_start_over(tmp_path):
    every = ("--checkpoint-every", "120")
    assert _train(tmp_path, "t", 120, *every).returncode == 0   # one checkpoint, no .prev
    (path,) = (tmp_path / "ck-t").glob("*.pkl")
    path.write_bytes(path.read_bytes()[:-100])
    done = _train(tmp_path, "t", 240, *every, "--resume")
    assert done.returncode == 2
    line = _last_line(done.stderr)
    assert line.startswith(f"error: checkpoint {path} is cut short")
    assert line.endswith(f"rerun without --resume to start run {path.stem} over (or delete "
                         f"{path})")


def _wait_for(predicate, proc, timeout=400):
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def _checkpoint_step(folder: Path) -> int:
    paths = list(folder.glob("*.pkl"))
    if not paths:
        return 0
    try:
        return ck.step_of(paths[0].read_bytes(), paths[0])
    except (ck.CheckpointError, OSError):
        return 0


@pytest.mark.parametrize("sig, after", [(signal.SIGTERM, 0), (signal.SIGINT, 60), (signal.SIGINT, 120),
                                        (signal.SIGTERM, 180)])     # early, mid, late
def test_train_interrupted_says_what_was_kept_and_resumes_identically(
        tmp_path, train_clean, sig, after):
    rows, params, _ = train_clean
    cmd = [sys.executable, "-m", "lab.cli", "train", *TRAIN, "--steps", "240",
           "--store", str(tmp_path / "t.sqlite"), "--checkpoint-dir", str(tmp_path / "ck-t")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env())
    folder = tmp_path / "ck-t"
    if after:
        assert _wait_for(lambda: _checkpoint_step(folder) >= after, proc), "ended too early"
    else:
        assert _wait_for(lambda: (tmp_path / "t.sqlite").exists(), proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal arrived")
    assert proc.returncode == 128 + sig, err
    line = _last_line(err)
    assert line.startswith("interrupted: ") and "Traceback" not in err, err
    step = _checkpoint_step(folder)
    if step:
        assert f"its checkpoint of step {step} is kept at" in line
        assert "rerun with --resume to continue from it" in line
    again = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, env=_env())
    assert again.returncode == 0, again.stderr
    assert _train_rows(tmp_path / "t.sqlite") == rows and _params(folder) == params


@pytest.fixture(scope="module")
def deep_clean(uninterrupted):
    """(rows, final networks, largest file) of test_train_sweep's uninterrupted sweep."""
    store = uninterrupted / "clean.sqlite"
    largest = max(p.stat().st_size for p in uninterrupted.rglob("*") if p.is_file())
    return _rows(store), _final_params(store), largest


def _deep_cmd(sweep_file, store, *extra):
    return [sys.executable, "-m", "pets", "train-sweep", str(sweep_file), "--store", str(store),
            "--no-progress", *extra]


@pytest.mark.parametrize("fraction", [0.15, 0.5, 0.9])              # early, mid, late
def test_train_sweep_on_a_file_size_limit_resumes_identically(tmp_path, deep_clean, fraction):
    """The limit: a fraction of the largest file of an uninterrupted sweep (a checkpoint)."""
    limit = int(fraction * deep_clean[2])
    (tmp_path / "tiny.toml").write_text(DEEP)
    store = tmp_path / "s.sqlite"
    done = subprocess.run(_deep_cmd(tmp_path / "tiny.toml", store), capture_output=True,
                          text=True, env=_env(), cwd=tmp_path, preexec_fn=_limited(limit))
    if done.returncode == 0:
        pytest.skip(f"the sweep fit in {limit} bytes per file")
    assert done.returncode == 1, done.stderr
    line = _last_line(done.stderr)
    assert line.startswith("error: cannot write ") and "the file-size limit" in line, line
    assert line.endswith("free space and rerun the same command to resume")
    assert "Traceback" not in done.stderr and _integrity(store) == "ok"
    again = subprocess.run(_deep_cmd(tmp_path / "tiny.toml", store), capture_output=True,
                           text=True, env=_env(), cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert (_rows(store), _final_params(store)) == deep_clean[:2]


# -- interrupts of a sweep -------------------------------------------------------------------

@pytest.mark.parametrize("sig, after_runs", [(signal.SIGINT, 0), (signal.SIGTERM, 2),
                                             (signal.SIGINT, 4)])    # early, mid, late
def test_sweep_interrupted_at_three_points_resumes_identically(tmp_path, theory_clean, sig,
                                                               after_runs):
    done, store, _ = signal_sweep(tmp_path, [sig], after_runs=after_runs)
    assert done.returncode == 128 + sig, done.stderr
    n = _stored_runs(store) // 2
    assert _last_line(done.stderr) == (f"interrupted: {n} tasks stored this time, "
                                       f"{N_TASKS - n} left; rerun the same command to resume")
    assert _integrity(store) == "ok"
    again = subprocess.run(_sweep_cmd(tmp_path / "s.toml", store), capture_output=True,
                           text=True, env=_env())
    assert again.returncode == 0 and _theory(store) == theory_clean


def test_a_second_ctrl_c_exits_at_once(tmp_path):
    done, store, seconds = signal_sweep(tmp_path, [signal.SIGINT, signal.SIGINT], after_runs=2,
                                        gap=0.0, extra=("--workers", "2"))
    assert done.returncode == 130, done.stderr
    assert seconds < 5, f"took {seconds:.1f} s after the second Ctrl-C"
    assert _integrity(store) == "ok"


@pytest.mark.parametrize("sig, group", [(signal.SIGTERM, False), (signal.SIGINT, True)])
def test_an_interrupt_with_worker_processes_exits_without_waiting_for_them(tmp_path, sig,
                                                                           group):
    """SIGTERM to the sweep process alone (a scheduler), or Ctrl-C to its whole process group
    (a terminal): one line, no worker's traceback, and no wait for the workers' tasks."""
    done, store, seconds = signal_sweep(tmp_path, [sig], after_runs=2,
                                        extra=("--workers", "2"), group=group)
    assert done.returncode == 128 + sig, done.stderr
    assert done.stderr.strip().startswith("interrupted: ") and "\n" not in done.stderr.strip()
    assert seconds < 10, f"took {seconds:.1f} s to exit"
    assert _integrity(store) == "ok"


# -- readers during a write ------------------------------------------------------------------

def test_readers_during_a_real_sweep_read_whole_tasks_and_change_nothing(tmp_path):
    """``results export``, ``report`` and ``figures theory`` in a loop while a twelve-task sweep
    writes: every export holds whole tasks (both seeds, every episode), each run's curve as
    the finished store holds it, and the readers never fail or change the sweep's result."""
    import csv

    from lab.cli import main
    # Twelve tasks: with a warm compilation cache six were over before three reads had run.
    (tmp_path / "s.toml").write_text(SWEEP.replace("[3, 4, 5]", str(list(range(3, 15)))))
    store = tmp_path / "s.sqlite"
    proc = subprocess.Popen(_sweep_cmd(tmp_path / "s.toml", store), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=_env())
    reads, during = [], 0
    try:
        while proc.poll() is None:
            if _stored_runs(store) == 0:
                time.sleep(0.05)
                continue
            out = tmp_path / f"r{len(reads)}"
            out.mkdir()
            assert main(["results", "export", "--store", str(store), "--csv",
                         str(out / "x.csv")]) == 0
            assert main(["report", "--store", str(store)]) == 0
            if len(reads) % 3 == 0:                        # the slowest reader, now and then
                assert main(["figures", "theory", "--store", str(store), "--out", str(out)]) == 0
            per_run: dict = {}
            with open(out / "x.csv") as fh:
                for r in csv.DictReader(fh):
                    per_run.setdefault((r["config_hash"], int(r["seed"])), []).append(
                        (int(r["episode"]), float(r["regret"])))
            reads.append(per_run)
            during += proc.poll() is None
    finally:
        proc.wait(timeout=600)
    assert proc.returncode == 0, proc.stderr.read()
    final = {k: np.frombuffer(v[0]).tolist() for k, v in _theory(store).items()}
    counts = []
    for per_run in reads:
        hashes = {h for h, _ in per_run}
        assert all(sum(h == t for h, _ in per_run) == 2 for t in hashes)    # whole tasks
        for key, episodes in per_run.items():
            assert [e for e, _ in episodes] == list(range(1, len(final[key]) + 1))
            assert [v for _, v in episodes] == final[key]
        counts.append(len(hashes))
    assert during >= 3 and len(set(counts)) >= 2, counts     # reads at several points
    assert _integrity(store) == "ok"
    print(f"{len(reads)} reads ({during} during the sweep) saw {counts} tasks")


# -- a Ray worker killed mid-task ----------------------------------------------------------------

def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (from /proc)."""
    parent = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parent[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parent.items() if pp in frontier} - out
        out |= frontier
    return out


def _workers_running(task: str) -> list[int]:
    """Our Ray workers now executing ``task`` (their process title is ray::TASK)."""
    found = []
    for pid in _children(os.getpid()):
        try:
            title = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0]
        except OSError:
            continue
        if title == f"ray::{task}".encode():
            found.append(pid)
    return found


class WorkerKiller(threading.Thread):
    """Kill -9 one worker running ``task`` once ``ready()`` holds."""

    def __init__(self, task: str, ready):
        super().__init__(daemon=True)
        self.task, self.ready, self.killed = task, ready, []

    def run(self):
        deadline = time.time() + 600
        while time.time() < deadline and not self.killed:
            if self.ready():
                running = self._running()
                if running:
                    os.kill(running[0], signal.SIGKILL)
                    self.killed.append(running[0])
                    return
            time.sleep(0.05)

    def _running(self):
        return _workers_running(self.task)


@pytest.fixture
def local_ray():
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             _node_ip_address="127.0.0.1")
    yield ray
    ray.shutdown()


@pytest.mark.parametrize("after_runs", [0, 2, 4])                   # early, mid, late
def test_a_ray_worker_killed_mid_task_costs_only_that_task(tmp_path, local_ray, theory_clean,
                                                           after_runs):
    from lmclsvi.sweep import run_sweep
    from lmclsvi.sweepfile import load
    store = tmp_path / "ray.sqlite"
    killer = WorkerKiller("_chain_task", lambda: _stored_runs(store) >= after_runs)
    killer.start()
    with Store(store) as s:
        run_sweep(load(SWEEP), s, executor="ray", workers=2, progress=False)
    killer.join(timeout=1)
    assert killer.killed, "no worker was killed mid-task"
    db = sqlite3.connect(store)
    n, distinct = db.execute("SELECT COUNT(*), COUNT(DISTINCT config_hash || seed) "
                             "FROM runs").fetchone()
    db.close()
    assert n == distinct == 2 * N_TASKS                               # each run once
    assert _theory(store) == theory_clean                              # = a local run


@pytest.mark.parametrize("at_step", [60, 120, 180])                 # early, mid, late
def test_a_ray_worker_killed_mid_interval_redoes_only_that_interval(tmp_path, local_ray,
                                                                    deep_clean, at_step):
    from pets import sweep as runner
    from pets.sweepfile import load
    store = tmp_path / "ray.sqlite"
    received = []

    def progress():
        if not store.exists():
            return False
        try:
            db = sqlite3.connect(f"{store.as_uri()}?mode=ro", uri=True, timeout=1)
            try:
                return any(n >= at_step for (n,) in db.execute(
                    "SELECT steps_done FROM pets_runs WHERE status = 'running'"))
            finally:
                db.close()
        except sqlite3.OperationalError:
            return False
    killer = WorkerKiller("_run_chain", progress)
    killer.start()
    runner.run_sweep(load(DEEP), store, executor="ray", workers=2, progress=False,
                     on_result=lambda job, result: received.append((result.run_id, result.steps)))
    killer.join(timeout=1)
    assert killer.killed, "no worker was killed mid-interval"
    assert len(received) == len(set(received))                   # no interval applied twice
    assert sorted(received) == sorted((rid, s) for rid in {r for r, _ in received}
                                      for s in (60, 120, 180, 240))
    assert (_rows(store), _final_params(store)) == deep_clean[:2]

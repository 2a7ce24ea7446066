"""Faults beyond kill -9 on the theory side (lab.faults, lab.store, lmclsvi.results, lmclsvi.sweep):
a disk that fills during a write, a reader during a write, SIGTERM and a second Ctrl-C, and
budgets the machine cannot hold. Each fault is injected at several points; what was
committed before it must be intact and a rerun must complete it bit for bit.

Disk-full injection, two ways: ``RLIMIT_FSIZE`` (works unprivileged anywhere; the write fails
with EFBIG, which SQLite reports as SQLITE_IOERR_WRITE) and, where this process may mount one,
a small tmpfs filled to the brim (a real ENOSPC, SQLITE_FULL). The slow end-to-end versions
through the command line are in tests/test_faults_slow.py.
"""
import contextlib
import errno
import os
import resource
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lab import faults
from lab.cli import main
from lmclsvi.results import RunRecord, Store, config_hash

K = 1500                                   # episodes per record: ~12 KB of regret per seed


def _task(i: int, seeds=(0, 1)) -> list[RunRecord]:
    """One task's records (its seeds), its curves a function of (task, seed) only."""
    params = {"n_states": 3, "feature_dim": 4, "horizon": 2, "action_dim": 2, "seed": i}
    agent = {"agent": "lmc-lsvi", "mode": "tuned"}
    h = config_hash("pl-bump", params, agent, K, "T")
    out = []
    for s in seeds:
        rng = np.random.default_rng([i, s])
        out.append(RunRecord(h, s, "faults", f"T:{i}", "pl-bump", params, agent, 3, 4, 2, 2, K,
                             1.0, 0.0, 0.0, "t", rng.random(K),
                             {"lmc_steps": rng.integers(0, 9, (K, 2))}))
    return out


TASKS = [_task(i) for i in range(6)]


def _contents(path) -> dict:
    """(config hash, seed) -> (regret bytes, diagnostics bytes): what a store holds."""
    with Store(path, readonly=True) as store:
        return {(r.config_hash, r.seed): (r.regret.tobytes(), r.diagnostics["lmc_steps"].tobytes())
                for r in store.runs()}


def _integrity(path) -> str:
    db = sqlite3.connect(path)
    try:
        return db.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        db.close()


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> dict:
    path = tmp_path_factory.mktemp("clean") / "s.sqlite"
    with Store(path) as store:
        for task in TASKS:
            store.add_task(task)
    return _contents(path)


@contextlib.contextmanager
def file_size_limit(n_bytes: int):
    """This process's writes past ``n_bytes`` in any file fail with EFBIG (SIGXFSZ ignored,
    as ``lab.faults.trap_signals`` does in the command lines)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old)


def _check_after_fault(path, n_before: int, clean: dict, message: str) -> None:
    """The fault's one line; the store intact with exactly the tasks committed before it;
    the rest added once the space is back equals an uninterrupted store bit for bit."""
    assert "\n" not in message and f"cannot write {path}:" in message
    assert "every task committed before it is kept" in message
    assert _integrity(path) == "ok"
    held = _contents(path)
    want = {k: v for k, v in clean.items() if k[0] in {t[0].config_hash for t in TASKS[:n_before]}}
    assert held == want                                  # whole tasks, bit for bit
    with Store(path) as store:                           # "rerun": add what is missing
        for task in TASKS[n_before:]:
            store.add_task(task)
    assert _contents(path) == clean and _integrity(path) == "ok"


def _can_mount() -> bool:
    if os.geteuid() != 0 or not Path("/proc/filesystems").exists():
        return False
    return "tmpfs" in Path("/proc/filesystems").read_text()


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MB tmpfs at tmp_path/disk (root only; skipped where it cannot be mounted)."""
    if not _can_mount():
        pytest.skip("mounting a tmpfs needs root; the file-size-limit tests cover the rest")
    disk = tmp_path / "disk"
    disk.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)],
                          capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def _fill(disk: Path) -> Path:
    """Fill ``disk`` to the last byte; the filler file (remove it to free the space)."""
    filler = disk / "filler"
    with open(filler, "wb", buffering=0) as f:
        try:
            while True:
                f.write(b"\0" * 512)
        except OSError as err:
            assert err.errno == errno.ENOSPC
    return filler


@pytest.mark.parametrize("n_before", [0, 3, 5])          # early, mid, late
@pytest.mark.parametrize("fault", ["file-size limit", "full disk"])
def test_a_disk_that_fills_mid_sweep_keeps_every_committed_task(request, tmp_path, clean, fault,
                                                                n_before):
    """EFBIG from a file-size limit just above the files' current size (the WAL only grows
    here: no checkpoint below 1000 pages), or ENOSPC from a tmpfs filled to the brim."""
    folder = tmp_path if fault == "file-size limit" else request.getfixturevalue("small_disk")
    path = folder / "s.sqlite"
    with Store(path) as store:
        for task in TASKS[:n_before]:
            store.add_task(task)
        if fault == "file-size limit":
            now = max(p.stat().st_size for p in folder.iterdir())
            refused = file_size_limit(now + 4096)
        else:
            filler = _fill(folder)
            refused = contextlib.nullcontext()
        with refused, pytest.raises(faults.WriteFailed) as err:
            store.add_task(TASKS[n_before])
    if fault == "file-size limit":
        assert "the file-size limit (ulimit -f" in str(err.value)
        assert "(SQLITE_IOERR" in str(err.value)
    else:
        assert "the disk is full (ENOSPC)" in str(err.value)
        filler.unlink()                                   # the space is freed
    _check_after_fault(path, n_before, clean, str(err.value))


def test_write_failure_names_only_what_the_machine_refused():
    """Negative control: an ordinary error is left as it was (None), not called a full disk."""
    assert faults.write_failure("x", sqlite3.IntegrityError("UNIQUE constraint failed"), "") is None
    assert faults.write_failure("x", FileNotFoundError(errno.ENOENT, "no such file"), "") is None
    full = faults.write_failure("x", OSError(errno.ENOSPC, "No space left on device"), "k")
    assert str(full) == "cannot write x: the disk is full (ENOSPC); k"


# -- readers during a write ----------------------------------------------------------------

def _snapshot(folder: Path) -> dict:
    """The bytes of the store and its WAL (the -shm file is SQLite's shared-memory index,
    which every WAL reader takes read marks in; it holds no data)."""
    import hashlib
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())
            if p.is_file() and not p.name.endswith("-shm")}


def test_readers_during_a_write_see_whole_tasks_and_change_nothing(tmp_path, capsys):
    folder, out = tmp_path / "store", tmp_path / "out"
    folder.mkdir()
    out.mkdir()
    path = folder / "s.sqlite"
    writer = Store(path)
    for task in TASKS[:2]:
        writer.add_task(task)
    # A write in progress: half of a task's rows inserted, not committed.
    db = writer.db
    db.execute("BEGIN IMMEDIATE")
    db.executemany("INSERT INTO runs (config_hash, seed, sweep, label, family, mdp_params, "
                   "agent_config, agent, mode, n_states, feature_dim, action_dim, horizon, "
                   "n_episodes, v_star, gap_bound, final_regret, seconds, package_version, "
                   "finished_at, regret, diagnostics) VALUES "
                   "(?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                   [Store._row(TASKS[2][0])])
    before = _snapshot(folder)
    assert any(name.endswith("-wal") for name in before)          # a writer is active
    commands = [["results", "export", "--store", str(path), "--csv", str(out / "x.csv")],
                ["report", "--store", str(path)],
                ["figures", "theory", "--store", str(path), "--out", str(out / "fig")]]
    for argv in commands:
        assert main(argv) == 0, argv
        assert _snapshot(folder) == before, argv
    import csv
    with open(out / "x.csv") as fh:
        rows = list(csv.DictReader(fh))
    per_run: dict = {}
    for r in rows:
        per_run.setdefault((r["config_hash"], r["seed"]), []).append(int(r["episode"]))
    whole = {t[0].config_hash for t in TASKS[:2]}
    assert {h for h, _ in per_run} == whole and len(per_run) == 4           # no half task
    assert all(sorted(e) == list(range(1, K + 1)) for e in per_run.values())
    db.execute("ROLLBACK")
    writer.close()


def test_a_reader_keeps_one_snapshot_while_tasks_are_committed(tmp_path):
    path = tmp_path / "s.sqlite"
    with Store(path) as writer:
        writer.add_task(TASKS[0])
        reader = Store(path, readonly=True)
        try:
            assert len(reader.runs()) == 2
            writer.add_task(TASKS[1])                    # committed between two reads
            assert len(reader.runs()) == 2 and reader.summary()[0][4] == 2
            assert len(reader.finished()) == 2
        finally:
            reader.close()
        with Store(path, readonly=True) as fresh:         # negative control: a new reader
            assert len(fresh.runs()) == 4                # sees the new task


# -- interrupts ----------------------------------------------------------------------------

# Three tasks of three compiled programs (one job each: the local executor stores a job's
# tasks together), so an interrupt can land between two stored tasks.
SWEEP = """
name = "faults"
seeds = 2
episodes = 300
[[study]]
name = "T"
mdp = [{ family = "pl-bump", n_states = [3, 4, 5], feature_dim = 4, horizon = 2 }]
agents = [{ agent = "lmc-lsvi", ascent_steps = 3 }]
"""
N_TASKS = 3


def _stored_runs(path: Path) -> int:
    if not path.exists():
        return 0
    try:
        db = sqlite3.connect(f"{path.as_uri()}?mode=ro", uri=True, timeout=1)
        try:
            return db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        finally:
            db.close()
    except sqlite3.OperationalError:
        return 0


def signal_sweep(tmp_path: Path, signals: list, after_runs: int, gap: float = 0.0,
                 extra=(), group: bool = False) -> tuple[subprocess.CompletedProcess, Path, float]:
    """Start ``lmclsvi sweep`` on SWEEP, send ``signals`` (``gap`` s apart) once it has
    made its store and stored ``after_runs`` runs; (finished process, store, seconds from the first signal).
    ``group``: signal its whole process group, as a terminal's Ctrl-C does."""
    (tmp_path / "s.toml").write_text(SWEEP)
    store = tmp_path / "s.sqlite"
    proc = subprocess.Popen([sys.executable, "-m", "lab.cli", "sweep", str(tmp_path / "s.toml"),
                             "--store", str(store), "--no-progress", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=group)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and (
            not store.exists() or _stored_runs(store) < after_runs):   # the store: started
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before the signal"
    t0 = time.time()
    for i, sig in enumerate(signals):
        if i:
            time.sleep(gap)
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), store, time.time() - t0


def test_sigterm_says_what_was_kept_like_ctrl_c_and_exits_143(tmp_path):
    done, store, _ = signal_sweep(tmp_path, [signal.SIGTERM], after_runs=2)
    assert done.returncode == 143, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    n = _stored_runs(store) // 2
    assert last == (f"interrupted: {n} tasks stored this time, {N_TASKS - n} left; rerun the "
                    f"same command to resume")
    assert 1 <= n < N_TASKS and _integrity(store) == "ok"
    assert "Traceback" not in done.stderr


def test_a_signal_a_finalizer_swallows_is_raised_again_between_units_of_work(capfd):
    """A signal that lands in a finalizer (as in JAX's gc callback) has its handler's exception
    swallowed; raise_pending raises it again, and no "Exception ignored" report is printed."""
    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10_000):          # the handler runs at one of these bytecodes
                pass

    with faults.trap_signals():
        Finalized()                          # deleted at once; its __del__ swallows Interrupted
        reached = True
        with pytest.raises(faults.Interrupted) as err:
            faults.raise_pending()
    assert reached and err.value.signum == signal.SIGTERM
    assert "Exception ignored" not in capfd.readouterr().err
    faults.raise_pending()                   # leaving trap_signals forgets the signal


def test_exit_status_is_128_plus_the_signal():
    assert faults.exit_status(KeyboardInterrupt()) == 130
    assert faults.exit_status(faults.Interrupted(signal.SIGTERM)) == 143
    assert isinstance(faults.Interrupted(signal.SIGINT), KeyboardInterrupt)


# -- budgets the machine cannot hold -------------------------------------------------------

HUGE = """
name = "huge"
seeds = 2
episodes = {K}
[[study]]
name = "S"
mdp = [{{ family = "pl-bump", horizon = 5 }}]
agents = [{{ agent = "lmc-lsvi" }}]
"""


@pytest.mark.parametrize("K, match", [
    (9223372036854775807, r"K=9,223,372,036,854,775,807 episodes x 2 seeds needs .* of memory .* "
                          r"more than this machine's .*; at most K=[\d,]+ episodes fit"),
    (2_000_000_000, r"needs .* of memory"),
])
def test_a_budget_beyond_memory_is_refused_up_front_even_in_a_dry_run(tmp_path, capsys, K, match):
    sweep = tmp_path / "huge.toml"
    sweep.write_text(HUGE.format(K=K))
    store = tmp_path / "s.sqlite"
    for extra in (["--dry-run"], []):
        assert main(["sweep", str(sweep), "--store", str(store), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith("error: sweep task S:lmc-lsvi on pl-bump: ")
        import re
        assert re.search(match, err), err
        assert not store.exists()                            # refused before the store


def test_a_run_too_long_for_one_sqlite_value_or_the_free_disk_is_refused(tmp_path, monkeypatch):
    from lmclsvi import runner, sweep as sweeps
    from lmclsvi.sweepfile import load
    from lab.validation import ConfigError
    monkeypatch.setattr(runner, "machine_memory", lambda: 10**15)      # memory is not the limit
    # 8 + 33 H bytes per episode at H=5: 173; 10^9 / 173 = 5,780,346 episodes fit one value.
    fits, too_long = load(HUGE.format(K=5_780_346)), load(HUGE.format(K=5_780_347))
    sweeps.check_budget(list(fits.tasks), tmp_path / "s.sqlite")
    with pytest.raises(ConfigError, match=r"more than the 1 GB SQLite stores in one value; at "
                                          r"most K=5,780,346 episodes per run fit"):
        sweeps.check_budget(list(too_long.tasks), tmp_path / "s.sqlite")
    import shutil
    import types
    monkeypatch.setattr(shutil, "disk_usage", lambda p: types.SimpleNamespace(free=10**6))
    with pytest.raises(ConfigError, match=r"store 2 GB of per-episode curves, more than the "
                                          r"1 MB free at .*; free space, or split the sweep"):
        sweeps.check_budget(list(fits.tasks), tmp_path / "s.sqlite")


def test_lmclsvi_run_refuses_a_budget_beyond_memory_before_running(capsys):
    assert main(["run", "--family", "pl-bump", "--episodes", "9223372036854775807",
                 "--seeds", "2", "--no-plot", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("error: episodes: K=9,223,372,036,854,775,807 "
                                              "episodes x 2 seeds needs ")

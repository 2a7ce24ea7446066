"""Store files: a read command never creates or changes a file; a write command refuses every
file that is not new or our store. Each refusal is one line, exit 2, and the file's bytes and
its folder's listing are the same afterwards (no -wal / -shm, no schema written)."""

import hashlib
import os
import sqlite3
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from lab.cli import main
from lab.store import SCHEMA_VERSION, StoreError, open_for_writing
from lmclsvi.results import RunRecord, Store, config_hash
from pets.results import Store as PetsStore


def _text(p):
    p.write_text("my notes\n")


def _zero(p):
    p.write_bytes(b"")


def _sql(p, *statements):
    db = sqlite3.connect(p)
    for statement in statements:
        db.execute(statement)
    db.commit()
    db.close()                  # closed: a live connection would checkpoint under the test


def _foreign(p):
    _sql(p, "CREATE TABLE things (x)")


def _foreign_wal(p):            # another program's WAL database
    _sql(p, "PRAGMA journal_mode=WAL", "CREATE TABLE things (x)")


def _lookalike(p):              # its only table happens to be named pets_...
    _sql(p, "CREATE TABLE pets_runs (run_id TEXT)")


def _future(p):
    Store(p).close()
    _sql(p, f"UPDATE meta SET value = '{SCHEMA_VERSION + 1}' WHERE key = 'schema_version'")


def _corrupt(p):
    p.write_bytes(b"SQLite format 3\x00" + bytes(range(256)) * 8)


FOREIGN = {"text": (_text, "not an SQLite file"), "zero-byte": (_zero, "empty file"),
           "foreign-sqlite": (_foreign, "no meta table"),
           "foreign-wal": (_foreign_wal, "no meta table"),
           "pets-lookalike": (_lookalike, "no meta table"),
           "future-schema": (_future, f"schema version {SCHEMA_VERSION + 1}"),
           "corrupt": (_corrupt, "")}


def _snapshot(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.iterdir()) if p.is_file()}


def _commands(store, out):
    read = [["results", "ls"], ["results", "show"], ["results", "export", "--csv", str(out / "x.csv")],
            ["report"], ["figures", "theory", "--out", str(out / "fig")]]
    write = [["sweep", "smoke", "--no-progress"], ["sweep", "smoke", "--dry-run"],
             ["demo", "--out", str(out / "demo")]]
    return [c + ["--store", str(store)] for c in read + write]


@pytest.mark.parametrize("kind", sorted(FOREIGN))
def test_every_command_refuses_a_file_that_is_not_a_store_and_leaves_it_alone(
        kind, tmp_path, capsys):
    folder, out = tmp_path / "store", tmp_path / "out"
    folder.mkdir()
    out.mkdir()
    store = folder / "s.sqlite"
    make, needle = FOREIGN[kind]
    make(store)
    before = _snapshot(folder)
    for argv in _commands(store, out):
        assert main(argv) == 2, argv
        captured = capsys.readouterr()
        assert captured.out == "", (argv, captured.out)   # nothing printed before the refusal
        err = captured.err
        assert len(err.strip().splitlines()) == 1 and err.startswith("error: "), (argv, err)
        assert needle in err, (argv, err)
        assert _snapshot(folder) == before, argv
    assert list(out.iterdir()) == []                      # no csv, no figure folder


def test_train_refuses_a_file_that_is_not_a_store(tmp_path, capsys):
    for kind in ("text", "pets-lookalike"):
        store = tmp_path / f"{kind}.sqlite"
        FOREIGN[kind][0](store)
        before = store.read_bytes()
        argv = ["train", "--env", "InvertedPendulum-v5", "--steps", "10", "--learning-starts",
                "5", "--no-progress", "--store", str(store),
                "--checkpoint-dir", str(tmp_path / "ck")]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and FOREIGN[kind][1] in err, err
        assert store.read_bytes() == before


def _record(seed, label="T:a"):
    params = {"n_states": 3, "feature_dim": 4, "horizon": 2, "action_dim": 2, "seed": 0}
    agent = {"agent": "lmc-lsvi", "mode": "tuned"}
    regret = np.linspace(1.0, 0.1, 12)
    return RunRecord(config_hash("pl-bump", params, agent, 12, "T"), seed, "tiny", label,
                     "pl-bump", params, agent, 3, 4, 2, 2, 12, 1.0, 0.0, 0.1, "t", regret,
                     {"lmc_steps": np.arange(12)})


def test_read_commands_change_no_byte_of_a_store_and_create_no_file(tmp_path, capsys):
    folder, out = tmp_path / "store", tmp_path / "out"
    folder.mkdir()
    out.mkdir()
    store = folder / "s.sqlite"
    with Store(store) as s:
        s.add_task([_record(0), _record(1)])
    before = _snapshot(folder)
    assert list(before) == ["s.sqlite"]                    # the writer left no -wal behind
    for argv in _commands(store, out)[:5]:
        assert main(argv) == 0, argv
        assert _snapshot(folder) == before, argv
    assert "tiny" in capsys.readouterr().out


def test_a_missing_store_is_not_created_by_a_read_command(tmp_path, capsys):
    store = tmp_path / "none" / "s.sqlite"
    for argv in _commands(store, tmp_path)[:5] + [["sweep", "smoke", "--dry-run", "--store",
                                                   str(store)]]:
        code = main(argv)
        assert code == (0 if "--dry-run" in argv else 2), argv
        assert not store.parent.exists(), argv
    assert "no results store at" in capsys.readouterr().err


def test_the_deep_rl_side_and_the_sweeps_share_one_file(tmp_path):
    path = tmp_path / "s.sqlite"
    PetsStore(path).db.close()                             # the deep-RL side wrote first
    with Store(path) as s:
        s.add_task([_record(0)])
    with Store(path, readonly=True) as s:
        assert len(s.runs()) == 1
    PetsStore(path).db.close()                             # and back


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder")
def test_a_folder_that_cannot_be_written_is_named_as_such(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        assert main(["sweep", "smoke", "--store", str(folder / "s.sqlite")]) == 2
        assert "is not writable" in capsys.readouterr().err
    finally:
        folder.chmod(0o755)


def test_a_claim_of_a_live_process_is_left_to_it_and_a_dead_ones_is_taken_over(tmp_path):
    import socket

    from lmclsvi.sweep import run_sweep
    from lmclsvi.sweepfile import load
    sweep = load("name='c'\nseeds=1\nepisodes=3\n[[study]]\nname='T'\n"
                 "mdp=[{family='pl-bump', n_states=3, feature_dim=4, horizon=2}]\n"
                 "agents=[{agent='random', label='a'}, {agent='random', label='b', epsilon=0.5}]")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    live, stale = sweep.tasks
    with Store(tmp_path / "s.sqlite") as store:
        store.db.executemany("INSERT INTO claims VALUES (?, ?, ?, ?)",
                              [(live.config_hash, socket.gethostname(), os.getppid(), time.time()),
                               (stale.config_hash, socket.gethostname(), dead.pid, time.time())])
        assert run_sweep(sweep, store, progress=False) == 1
        assert {h for h, _ in store.finished()} == {stale.config_hash}
        claims = store.db.execute("SELECT config_hash FROM claims").fetchall()
    assert claims == [(live.config_hash,)]                # ours released, the live one kept


def test_writers_racing_to_create_one_store_all_open_it(tmp_path):
    # Two sweeps started together on a new store: sqlite3.connect makes a zero-byte file and
    # writes the header and meta later, so without atomic creation the slower opener finds an
    # empty file (or one with no meta table) and is refused. Before the fix every trial had a
    # refusal; threads release the GIL inside sqlite3, which makes the window easy to hit.
    for trial in range(5):
        path = tmp_path / f"s{trial}.sqlite"
        barrier, refusals = threading.Barrier(8), []

        def open_it():
            barrier.wait()
            try:
                open_for_writing(path).close()
            except StoreError as err:
                refusals.append(str(err))

        threads = [threading.Thread(target=open_it) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert refusals == []
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(f".s{trial}")) == []
        with Store(path, readonly=True) as store:            # one well-formed store, no runs
            assert store.runs() == []


def test_two_sweep_processes_on_one_store_run_every_task_once(tmp_path):
    sweep_file = tmp_path / "two.toml"
    sweep_file.write_text("name='two'\nseeds=2\nepisodes=6\n[[study]]\nname='T'\n"
                          "mdp=[{family='pl-bump', n_states=3, feature_dim=4, horizon=2}]\n"
                          "agents=[{agent='lmc-lsvi', lmc_steps=[2, 3], ascent_steps=2}, "
                          "{agent='random'}, {agent='eps-greedy', ascent_steps=2}]\n")
    store = tmp_path / "s.sqlite"
    cmd = [sys.executable, "-m", "lmclsvi", "sweep", str(sweep_file), "--no-progress",
           "--store", str(store)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    ran = [int(o.split("done: ")[1].split(" tasks run")[0]) for o, _ in outs]
    assert sum(ran) == 4, outs                            # each task computed by one process
    with Store(store, readonly=True) as s:
        keys = [(r.config_hash, r.seed) for r in s.runs()]
        assert len(keys) == len(set(keys)) == 8
        assert s.db.execute("SELECT COUNT(*) FROM claims").fetchone()[0] == 0

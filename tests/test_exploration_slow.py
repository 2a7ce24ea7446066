"""The exploration-smoke preset end to end (slow): every exploration agent on both exploration
tasks trains into a store, the figures command draws them with their CSVs, and a second
invocation trains nothing (resume skips finished runs)."""
import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
pytest.importorskip("gymnasium")

ROOT = Path(__file__).resolve().parent.parent


def _lmclsvi(*args, cwd):
    env = {**os.environ, "JAX_PLATFORMS": "cpu",
           "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "lmclsvi", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=900)


def test_exploration_smoke_trains_every_agent_on_both_tasks_and_draws_them(tmp_path):
    store = tmp_path / "s.sqlite"
    run = _lmclsvi("train-sweep", "exploration-smoke", "--store", str(store), "--workers", "2",
                   "--no-progress", cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    again = _lmclsvi("train-sweep", "exploration-smoke", "--store", str(store), "--no-progress",
                     cwd=tmp_path)
    assert again.returncode == 0 and "0 to train" in again.stdout + again.stderr
    fig = _lmclsvi("figures", "deep", "--sweep", "exploration-smoke", "--store", str(store),
                   "--out", str(tmp_path / "fig"), "--solved-at", "90", cwd=tmp_path)
    assert fig.returncode == 0, fig.stderr[-2000:]
    for env in ("MountainCarContinuous-v0", "SparseReacher-v5"):
        stem = tmp_path / "fig" / f"exploration-smoke_tasks_{env}"
        assert stem.with_suffix(".png").stat().st_size > 0
        rows = list(csv.DictReader(open(stem.with_suffix(".csv"))))
        labels = {r["label"] for r in rows}
        assert labels == {"SAC", "eps-uniform SAC", "PETS-SAC (Adam)", "PETS-SAC (DBAS)"}
        assert {int(r["step"]) for r in rows} == {500, 1000, 1500}
    assert "per-seed range" in fig.stdout and "| solved |" in fig.stdout


def test_exploration_power_smoke_trains_every_arm_and_its_outcomes_are_drawn(tmp_path, capsys):
    """Every arm of the exploration-power study trains on a weaker engine, and the outcome
    tables (first hits from the stored training episodes) and the survival figure are
    written from the store, then redrawn from the episodes CSV alone, the same figure."""
    from paper_figures.exploration_outcomes import main

    store = tmp_path / "s.sqlite"
    run = _lmclsvi("train-sweep", "exploration-power-smoke", "--store", str(store), "--workers",
                   "2", "--no-progress", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert main(["--store", str(store), "--sweep", "exploration-power-smoke", "--out",
                 str(tmp_path / "fig"), "--csv-dir", str(tmp_path / "csv")]) == 0
    tables = capsys.readouterr().out
    assert sum(line.startswith("| power-0.0022 |") for line in tables.splitlines()) == 8 + 6
    episodes = tmp_path / "csv" / "exploration-power-smoke_episodes.csv"
    rows = list(csv.DictReader(open(episodes)))
    assert rows and all((float(e["episode_return"]) > 0) == (e["hit"] == "1") for e in rows)
    assert {r["label"] for r in rows} >= {"SAC", "PETS-SAC (Adam)"}
    png = tmp_path / "fig" / "exploration-power-smoke_first_hit.png"
    assert png.is_file()
    assert main(["--csv", str(episodes), "--out", str(tmp_path / "again")]) == 0
    # The heading differs (train-sweep against sweep file); the panels are the CSV's.
    assert (tmp_path / "again" / "exploration-power-smoke_first_hit.png").is_file()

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


def test_exploration_power_smoke_trains_every_arm_and_its_outcomes_are_drawn(tmp_path):
    """Every arm of the exploration-power study trains on a weaker engine, and the outcome
    tables (first hits from the stored training episodes) and the survival figure are
    written from the store."""
    from paper_figures.exploration_outcomes import draw

    store = tmp_path / "s.sqlite"
    run = _lmclsvi("train-sweep", "exploration-power-smoke", "--store", str(store), "--workers",
                   "2", "--no-progress", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    paths = draw(store, "exploration-power-smoke", tmp_path / "fig", tmp_path / "csv")
    assert all(p.exists() for p in paths)
    rows = list(csv.DictReader(open(tmp_path / "csv" / "exploration-power-smoke_outcomes.csv")))
    assert len(rows) == 8 and all(r["seeds"] == "1" and r["episodes"] == "1" for r in rows)
    episodes = list(csv.DictReader(open(tmp_path / "csv" / "exploration-power-smoke_episodes.csv")))
    assert episodes and all((float(e["episode_return"]) > 0) == (e["hit"] == "1") for e in episodes)

"""Sweep speed: a preset's wall time before and after a change, in one run; the store overhead.

    .venv/bin/python benchmarks/sweep_speed.py [--preset quick] [--workers 2] [--before REV]
                                               [--rounds N]

"before" is the code of git revision ``REV`` (default ``HEAD``: the last commit, so that an
uncommitted change is measured against it; the JSON records the commit it resolved to),
extracted with ``git archive`` into a temporary directory; "after" is this checkout. Each runs ``run_sweep`` of this checkout's preset (the same TOML for both) into a
fresh store with ``--workers`` workers, in its own process, one after
the other, so both see the same machine; "after" runs first with no persistent compilation
cache (``LMCLSVI_JAX_CACHE=off``, as "before"), then with an empty one (a fresh directory:
nothing is reused from earlier runs, but the workers share what they compile), and once more
with that cache warm; ``--rounds N`` alternates "before" and "after (no persistent cache)" N
times and reports medians, so a drift in the machine's load hits both. Each row gives the wall
time and the CPU time of the whole process tree (the sweep and its workers), the latter being
the number to compare on a shared machine. The number of distinct compiled programs of the preset
(``runner.program_key``) is printed first. The store overhead is the time to write one task's
rows (``Store.add_task``) and to read them back (``Store.runs``), against the run time recorded
in the rows.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

import harness
from lmclsvi.presets import PRESETS

ROOT = harness.ROOT
BEFORE = "HEAD"

SWEEP = r"""
import sys, time
from pathlib import Path
from lmclsvi.sweepfile import load
from lmclsvi.results import Store
from lmclsvi.sweep import run_sweep
sweep = load(Path(sys.argv[1]).read_text())
start = time.perf_counter()
with Store(sys.argv[2]) as store:
    run_sweep(sweep, store, workers=int(sys.argv[3]), progress=False)
print(len(sweep.tasks), sweep.n_runs, time.perf_counter() - start)
"""


def timed_sweep(code_root: Path, sweep_file: Path, store: Path, workers: int, cache: str) -> tuple:
    """(tasks, runs, wall seconds of the sweep, CPU seconds of the whole process tree)."""
    env = dict(os.environ, PYTHONPATH=str(code_root), LMCLSVI_JAX_CACHE=cache)
    store.unlink(missing_ok=True)
    with harness.Timer() as timer:    # the children's CPU: the sweep process and its workers
        out = subprocess.run([sys.executable, "-c", SWEEP, str(sweep_file), str(store),
                              str(workers)], env=env, check=True, capture_output=True, text=True,
                             cwd=code_root)
    tasks, runs, seconds = out.stdout.split()[-3:]
    return int(tasks), int(runs), float(seconds), timer.children_cpu_s


def store_overhead(path: Path) -> dict:
    from lmclsvi.results import Store
    with Store(path) as store:
        runs = store.runs()
    run_seconds = sum(r.seconds for r in runs)
    copy = path.with_name("copy.sqlite")
    with Store(copy) as store:
        start = time.perf_counter()
        by_hash = {}
        for r in runs:
            by_hash.setdefault(r.config_hash, []).append(r)
        for records in by_hash.values():
            store.add_task(records)
        write = time.perf_counter() - start
        start = time.perf_counter()
        read = store.runs()
        read_s = time.perf_counter() - start
    assert len(read) == len(runs)
    out = dict(write_ms_per_run=1e3 * write / len(runs), read_ms_per_run=1e3 * read_s / len(runs),
               run_s_per_run=run_seconds / len(runs), overhead=(write + read_s) / run_seconds)
    print(f"store: write {out['write_ms_per_run']:.2f} ms/run, read {out['read_ms_per_run']:.2f}"
          f" ms/run, against {out['run_s_per_run']:.2f} s/run of computation: overhead "
          f"{out['overhead']:.2e} of the run time")
    return out


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--preset", default="quick")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--before", default=BEFORE, help=f"git revision (default {BEFORE})")
    parser.add_argument("--rounds", type=int, default=1,
                        help="alternate before / after (no cache) this many times (default 1)")
    args = parser.parse_args()
    with harness.Run("sweep_speed", args) as run:
        run.results["before_commit"] = harness.git_revision(ROOT, args.before)
        compare(args, run)


def compare(args, run: harness.Run) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        archive = subprocess.run(["git", "archive", args.before], cwd=ROOT, check=True,
                                 capture_output=True).stdout
        with tarfile.open(fileobj=BytesIO(archive)) as tar:
            tar.extractall(tmp / "before", filter="data")
        cache = tmp / "jax-cache"
        sweep_file = tmp / f"{args.preset}.toml"       # this checkout's preset, for both
        sweep_file.write_text(PRESETS[args.preset])
        from lmclsvi.sweep import program_groups
        from lmclsvi.sweepfile import load
        tasks = load(sweep_file.read_text()).tasks
        print(f"preset {args.preset}: {len(tasks)} tasks, {len(program_groups(list(tasks)))} "
              f"distinct compiled programs", flush=True)
        # "before" and "after (no persistent cache)" alternate --rounds times, so a change in the
        # machine's load during the benchmark hits both; each reports its median.
        rows: dict[str, list] = {}
        plan = [("before", tmp / "before", "off"), ("after (no persistent cache)", ROOT, "off")]
        plan = plan * args.rounds + [("after (cold cache)", ROOT, str(cache)),
                                     ("after (warm cache)", ROOT, str(cache))]
        for name, root, cache_dir in plan:
            store = tmp / (name.split()[0] + ".sqlite")
            tasks, runs, seconds, cpu = timed_sweep(root, sweep_file, store, args.workers,
                                                    cache_dir)
            rows.setdefault(name, []).append((seconds, cpu))
            run.row("sweeps", name=name, tasks=tasks, runs=runs, workers=args.workers,
                    wall_s=seconds, cpu_s=cpu)
            print(f"preset {args.preset} ({tasks} tasks, {runs} runs, {args.workers} workers), "
                  f"{name}: {seconds:.1f} s wall, {cpu:.1f} s CPU", flush=True)
        median = {name: (statistics.median(r[0] for r in runs),
                         statistics.median(r[1] for r in runs)) for name, runs in rows.items()}
        before = median["before"]
        for name in ("after (no persistent cache)", "after (cold cache)", "after (warm cache)"):
            wall, cpu = median[name]
            run.row("speedups", name=name, wall=before[0] / wall, cpu=before[1] / cpu)
            print(f"{name}: {before[0] / wall:.2f}x faster than before ({args.before}) in wall "
                  f"time, {before[1] / cpu:.2f}x in CPU time")
        run.results["store"] = store_overhead(tmp / "after.sqlite")
        run.results["rows"] = [table_row(args, median)]


def table_row(args, median: dict) -> dict:
    """The row of docs/benchmarks.md's Algorithm 3 table: CPU time before vs after."""
    cpu = {name.split("(")[-1].rstrip(")"): c for name, (_, c) in median.items()}
    before = cpu["before"]
    warm_wall = median["before"][0] / median["after (warm cache)"][0]
    speed = {k: before / cpu[k] for k in ("no persistent cache", "cold cache", "warm cache")}
    return {"what": f"`lmclsvi sweep {args.preset} --workers {args.workers}` "
                    f"(`benchmarks/sweep_speed.py --before {args.before} --rounds {args.rounds}`, "
                    f"CPU time of the sweep and its workers): before ({args.before}) vs after",
            "measured": f"{before:.0f} s vs {cpu['no persistent cache']:.0f} s with no persistent "
                        f"cache (**{speed['no persistent cache']:.2f}x**), "
                        f"{cpu['cold cache']:.0f} s with an empty one "
                        f"(**{speed['cold cache']:.2f}x**), {cpu['warm cache']:.0f} s with it "
                        f"warm (**{speed['warm cache']:.2f}x**; wall {warm_wall:.1f}x)",
            "goal": ">= 2.5x"}


if __name__ == "__main__":
    main()

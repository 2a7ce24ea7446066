"""What every speed benchmark shares: its timing, the machine's load, the code's revision, and
one JSON file per run, from which ``benchmarks/render.py`` writes docs/benchmarks.md.

A benchmark script does::

    parser = harness.parser(__doc__)           # adds --json PATH and --no-json
    parser.add_argument(...)
    args = parser.parse_args()
    with harness.Run("plan_time", args) as run:
        ...
        run.row("planning", family=..., plan_s=...)     # one row of a named table
        run.results["ratio"] = 1.7                       # or any JSON value
    # on exit: docs/benchmarks/plan_time.json (or --json PATH), unless --no-json

The file holds::

    script, command, arguments          what ran, with which arguments
    provenance                          "measured" (a run of the script); a file written by
                                        hand from an older table says where its numbers come from
    revision, dirty                     ``git rev-parse HEAD`` and whether the tree had changes
    date                                UTC, ISO 8601, when the run ended
    machine                             CPU count, platform, Python, JAX and NumPy versions
    load_average                        os.getloadavg() at the start and the end
    timing                              wall_s; cpu_s (this process, every thread) and
                                        children_cpu_s (reaped child processes: workers)
    results                             the measured numbers, by table

Nothing here imports JAX at import time (``render.py`` and the doc test import this module).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
OUT_DIR = ROOT / "docs" / "benchmarks"


def parser(doc: str | None) -> argparse.ArgumentParser:
    """An ArgumentParser showing ``doc`` with the harness's ``--json`` / ``--no-json``."""
    p = argparse.ArgumentParser(description=doc,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", default=None, metavar="PATH",
                   help="write the run's JSON here (default docs/benchmarks/<script>.json)")
    p.add_argument("--no-json", action="store_true", help="print only; write no JSON")
    return p


def cpu_seconds() -> tuple[float, float]:
    """(this process's CPU seconds, its reaped children's), user + system."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, kids.ru_utime + kids.ru_stime


def git_revision(root: Path = ROOT, rev: str = "HEAD") -> str | None:
    """The full hash of ``rev`` in the repository at ``root``, or None outside a git tree."""
    try:
        out = subprocess.run(["git", "rev-parse", "--verify", f"{rev}^{{commit}}"], cwd=root,
                             capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.stdout.strip()


def git_dirty(root: Path = ROOT) -> bool | None:
    """Whether tracked files differ from HEAD (None outside a git tree)."""
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                             capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return bool(out.stdout.strip())


def machine() -> dict:
    """CPU count, platform and the versions that decide the numbers."""
    info = {"cpus": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version()}
    for name in ("jax", "numpy"):
        module = sys.modules.get(name)
        if module is not None:
            info[name] = getattr(module, "__version__", None)
    return info


def command() -> str:
    """This process's command line as run from the repository root, without ``--json PATH``
    (where the record went is not part of what was measured)."""
    words, skip = ["benchmarks/" + Path(sys.argv[0]).name], False
    for word in sys.argv[1:]:
        if skip or word == "--no-json" or word.startswith("--json="):
            skip = False
            continue
        if word == "--json":
            skip = True
            continue
        words.append(word)
    return " ".join(words)


class Timer:
    """Wall and CPU seconds (this process and its reaped children) of a ``with`` block."""

    def __enter__(self) -> "Timer":
        self._wall, (self._cpu, self._kids) = time.perf_counter(), cpu_seconds()
        return self

    def __exit__(self, *exc) -> None:
        cpu, kids = cpu_seconds()
        self.wall_s = time.perf_counter() - self._wall
        self.cpu_s, self.children_cpu_s = cpu - self._cpu, kids - self._kids


class Run:
    """One run of a benchmark script: collects ``results`` and writes the JSON on exit.

    Args:
      script: the script's name (the JSON's file name, without ``.json``).
      args: the parsed arguments (an ``argparse.Namespace`` from ``parser``, or a dict).
    """

    def __init__(self, script: str, args: Any):
        values = dict(vars(args)) if isinstance(args, argparse.Namespace) else dict(args or {})
        self.script = script
        self.path = values.pop("json", None)
        self.write = not values.pop("no_json", False)
        self.arguments = values
        self.results: dict[str, Any] = {}

    def row(self, table: str, **fields) -> dict:
        """Append one row (a dict of numbers and strings) to the table ``table``."""
        self.results.setdefault(table, []).append(fields)
        return fields

    def __enter__(self) -> "Run":
        self._load = list(os.getloadavg())
        self._timer = Timer().__enter__()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._timer.__exit__()
        if exc_type is not None or not self.write:
            return
        path = Path(self.path) if self.path else OUT_DIR / f"{self.script}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.record(), indent=1, sort_keys=False) + "\n")
        print(f"wrote {path}", flush=True)

    def record(self) -> dict:
        """The JSON document of this run (module docstring)."""
        t = self._timer
        return {
            "script": self.script,
            "command": command(),
            "arguments": self.arguments,
            "provenance": "measured",
            "revision": git_revision(), "dirty": git_dirty(),
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "machine": machine(),
            "load_average": {"start": self._load, "end": list(os.getloadavg())},
            "timing": {"wall_s": round(t.wall_s, 3), "cpu_s": round(t.cpu_s, 3),
                       "children_cpu_s": round(t.children_cpu_s, 3)},
            "results": self.results,
        }

"""The sweep-file skeleton both sides share: a TOML table of ``[[study]]`` tables, each a grid
of runs times seeds, parsed in two passes.

    name = "my-study"          # the sweep's name in the store (default: the file's stem)
    description = "..."
    seeds = 4                  # a count (seeds 0..n-1) or a list of distinct seeds
    [[study]]                  # one or more
    name = "..."               # default study0, study1, ...
    seeds = [0, 3]             # overrides the top-level seeds
    ...                        # the rest is the kind's

``parse`` does what every sweep file has: the name, description, seeds and study tables, the
first pass (keys, types and sizes, nothing expanded, so a 10^9-run grid is refused at once),
then the second (every value expanded and checked). A *kind* (``SweepKind``: the theory
side's ``lmclsvi.sweepfile``, the deep side's ``pets.sweepfile``) says what its keys are, how
big a study's grid is, and what a study expands into. Every refusal is one ``SweepFileError``
line naming where the value sits in the file.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, NamedTuple, Protocol

from lab.grid import SweepFileError, name, read_toml, read_toml_path, seed_count, seeds, typed

__all__ = ["SweepKind", "StudyPlan", "parse", "load", "load_path", "grid_label"]


class StudyPlan(NamedTuple):
    """One study after the first pass: where it is, its table, its name, where its seeds come
    from (for messages) and what the kind kept of its first pass."""

    here: str              # "FILE: study[i]"
    study: dict
    name: str
    seeds_where: str
    kept: Any


class SweepKind(Protocol):
    """What one side's sweep files add to the skeleton (``parse`` calls these in order)."""

    def check_top(self, data: dict, where: str) -> Any:
        """Check the top-level table's own keys before anything else; return what the
        studies need of it (defaults they inherit)."""

    def check_study(self, study: dict, here: str, top: Any) -> Any:
        """Check a study table's keys (first, before its name and seeds); return its fields."""

    def count(self, study: dict, here: str, fields: Any, top: Any,
              n_seeds: int) -> tuple[int, int, Any]:
        """First pass over one study: ``(tasks, runs, kept)``, nothing expanded."""

    def refuse_size(self, n_tasks: int, n_runs: int, where: str, complete: bool) -> None:
        """Refuse a grid too large; called after each study (``complete`` False, the totals
        so far) and once after the last (``complete`` True)."""

    def expand(self, plan: StudyPlan, study_seeds: tuple[int, ...], top: Any,
               sweep_name: str) -> list:
        """Second pass over one study: its units of work, every value checked."""

    def build(self, sweep_name: str, items: list, description: str, where: str) -> Any:
        """The sweep of ``items`` (after the checks across studies)."""


def parse(data: dict, sweep_name: str | None, where: str, kind: SweepKind):
    """Validate every key and value of ``data`` (a sweep file's table), count the grid before
    expanding it, then expand it: ``kind.build``'s sweep."""
    top = kind.check_top(data, where)
    swept = name(data.get("name", sweep_name or "sweep"), f"{where}: name")
    description = typed(data.get("description", ""), str, f"{where}: description")
    top_seeds = data.get("seeds", 1)
    studies = data.get("study")
    if not isinstance(studies, list) or not studies:
        raise SweepFileError(f"{where}: needs at least one [[study]] table")
    # Pass 1: keys, types, sizes; nothing expanded, so a 10^9-run grid is refused at once.
    plans, n_tasks, n_runs = [], 0, 0
    for i, study in enumerate(studies):
        here = f"{where}: study[{i}]"
        if not isinstance(study, dict):
            raise SweepFileError(f"{here} must be a table")
        fields = kind.check_study(study, here, top)
        study_name = name(study.get("name", f"study{i}"), f"{here}.name")
        seeds_where = f"{here}.seeds" if "seeds" in study else f"{where}: seeds"
        n_seeds = seed_count(study.get("seeds", top_seeds), seeds_where)
        tasks, runs, kept = kind.count(study, here, fields, top, n_seeds)
        n_tasks, n_runs = n_tasks + tasks, n_runs + runs
        kind.refuse_size(n_tasks, n_runs, where, complete=False)
        plans.append(StudyPlan(here, study, study_name, seeds_where, kept))
    kind.refuse_size(n_tasks, n_runs, where, complete=True)
    # Pass 2: expand, every value checked by the kind's own checks.
    items: list = []
    for plan in plans:
        study_seeds = seeds(plan.study.get("seeds", top_seeds), plan.seeds_where)
        items.extend(kind.expand(plan, study_seeds, top, swept))
    return kind.build(swept, items, description, where)


def load(source: str, kind: SweepKind, sweep_name: str | None = None,
         where: str = "sweep file"):
    """Parse and validate TOML text ``source`` into ``kind``'s sweep."""
    return parse(read_toml(source, where), sweep_name, where, kind)


def load_path(path: str | Path, kind: SweepKind):
    """Parse and validate the sweep file at ``path`` (its stem the default name)."""
    data, stem, where = read_toml_path(path)
    return parse(data, stem, where, kind)


def grid_label(base: str, grid: dict, show: Callable[[Any], str] = str) -> str:
    """``base`` and the grid values that tell its runs apart: ``"a[k1=v1,k2=v2]"`` (keys
    sorted), or ``base`` alone for no grid key."""
    if not grid:
        return base
    return base + "[" + ",".join(f"{k}={show(grid[k])}" for k in sorted(grid)) + "]"

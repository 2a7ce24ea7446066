"""Deep-RL studies as data: a TOML file (or a preset, ``pets.sweep_presets``) naming a grid of
training runs.

    name = "my-study"            # the sweep's name in the store (default: the file's stem)
    seeds = 5                    # a count (seeds 0..n-1) or a list of distinct seeds
    checkpoint_every = 10000     # any TrainConfig field (or sub-config field) as a default

    [[study]]                    # one or more; each is the grid of its list values x seeds
    name = "Hopper"
    env = "Hopper-v5"            # a list expands into a grid, like any other field
    steps = 125000
    preset = "paper"
    agents = [{ agent = "mbpo" }, { agent = "pets-mbpo", label = "PETS-MBPO", n_chains = [5, 10] }]

Every key but ``name``, ``description``, ``seeds``, ``study`` (top level) and ``name``, ``seeds``,
``agents`` (study) or ``label`` (agent entry) is a field of ``pets.config.make_config``: a
``TrainConfig`` field or a field of one of its sub-configs (SAC, Langevin, Thompson, MBPO,
dynamics), at the top level (for every study), in a study (for its agents) or in an agent
entry; the innermost wins. A list value expands into a grid over that key, except for the
tuple fields (``hidden``, ``rollout_schedule``, ...), where a list of numbers is one value
and a list of lists the grid. Fields the sweep sets itself are refused: ``store`` and
``checkpoint_dir`` (``--store``), ``seed`` (``seeds``), ``progress`` and ``tensorboard``.
``checkpoint_every`` (default 10,000) is also the length of one job of a run.

The skeleton (name, seeds, studies, the two passes) is ``lab.sweepfile``'s; this module is
its deep kind. Agents are the rows of ``pets.agents.DEEP_AGENTS`` (the table ``lmclsvi train``
uses), so new ones are available here as soon as they are registered there. A run is
identified by its run id (``pets.config.run_id_of``: agent, env, seed and a hash of every
field that changes its numbers), so the same run in two studies or two sweeps is trained once; two entries that
would be the same run with different budgets or evaluation settings are refused.
Invalid files raise ``SweepFileError`` with one line naming the key.
"""
from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path
from typing import NamedTuple

from lab import sweepfile
from lab.grid import MAX_RUNS, MAX_TASKS, SweepFileError
from lab.grid import check_keys, entries, grid_size, name, product
from lab.sweepfile import grid_label
from lab.validation import ConfigError

__all__ = ["RunSpec", "DeepSweep", "load", "load_path", "from_dict", "SweepFileError",
           "TOP_KEYS", "STUDY_KEYS", "SWEEP_SET", "DEFAULT_CHECKPOINT_EVERY", "field_kinds"]

TOP_KEYS = {"name", "description", "seeds", "study"}
STUDY_KEYS = {"name", "seeds", "agents"}
# Fields the sweep sets itself, never a file: where things go, and the seed.
SWEEP_SET = ("store", "checkpoint_dir", "seed", "progress", "tensorboard")
DEFAULT_CHECKPOINT_EVERY = 10_000


def field_kinds() -> dict[str, bool]:
    """Every field ``make_config`` takes -> whether it is a tuple field."""
    from .config import SUB_CONFIGS, TrainConfig
    kinds = {}
    for cls in (TrainConfig,) + tuple(c for _, c in SUB_CONFIGS):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(f.default):
                continue
            base = hints[f.name]
            args = [a for a in typing.get_args(base) if a is not type(None)]
            kinds[f.name] = (typing.get_origin(args[0]) or args[0] if args else base) is tuple
    return kinds


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One training run of a sweep: its place (study, label, seed) and its fields.

    ``fields`` are ``make_config``'s flat fields without the ones the sweep sets
    (``SWEEP_SET``); ``config(store, checkpoint_dir)`` is the run's ``TrainConfig``.
    """

    sweep: str
    study: str
    label: str
    seed: int
    fields: tuple          # sorted (name, value) pairs, hashable

    def config(self, store: str = "results/lmclsvi.sqlite",
               checkpoint_dir: str = "results/checkpoints"):
        from .config import make_config
        return make_config(**dict(self.fields), seed=self.seed, store=store,
                           checkpoint_dir=checkpoint_dir, progress=False)

    @property
    def run_id(self) -> str:
        from .config import run_id_of
        return run_id_of(self.config())


@dataclasses.dataclass(frozen=True)
class DeepSweep:
    """A parsed deep sweep: its name in the store, one ``RunSpec`` per (label, seed) in file
    order (a run listed twice is trained once: ``unique``), and the file's description."""

    name: str
    runs: tuple[RunSpec, ...]
    description: str = ""

    @property
    def n_runs(self) -> int:
        return len(self.runs)

    def unique(self) -> dict[str, RunSpec]:
        """run_id -> its first spec (a run listed twice is trained once)."""
        out: dict[str, RunSpec] = {}
        for spec in self.runs:
            out.setdefault(spec.run_id, spec)
        return out


def load(source: str, name_: str | None = None, where: str = "sweep file") -> DeepSweep:
    """Parse and validate TOML text ``source`` into a ``DeepSweep``."""
    return sweepfile.load(source, KIND, name_, where)


def load_path(path: str | Path) -> DeepSweep:
    return sweepfile.load_path(path, KIND)


def _as_values(table: dict, kinds: dict[str, bool], where: str) -> dict:
    """Tuple fields' lists of numbers become tuples (one value), lists of lists a grid of them."""
    out = {}
    for k, v in table.items():
        if kinds.get(k) and isinstance(v, list):
            if v and all(isinstance(x, list) for x in v):
                v = [tuple(x) for x in v]
            elif not any(isinstance(x, (list, dict)) for x in v):
                v = tuple(v)
            else:
                raise SweepFileError(f"{where}.{k}: a tuple field takes a list of numbers or a "
                                     f"list of such lists (a grid), got {v!r}")
        out[k] = v
    return out


def _fields(table: dict, kinds: dict[str, bool], where: str, own: set) -> dict:
    """The config fields of a table (its keys other than ``own``), checked by name."""
    refused = sorted(set(table) & set(SWEEP_SET))
    if refused:
        raise SweepFileError(f"{where}: {refused[0]!r} is set by the sweep (store and checkpoints "
                             f"by --store, seeds by 'seeds'), not by the file")
    check_keys(table, set(kinds) | own, where)
    return _as_values({k: v for k, v in table.items() if k not in own}, kinds, where)


def from_dict(data: dict, sweep_name: str | None, where: str) -> DeepSweep:
    """Validate every key and value, count the grid (refusing more than ``MAX_TASKS`` runs
    before expanding it), then expand it into runs, each checked by ``make_config``."""
    return sweepfile.parse(data, sweep_name, where, KIND)


class _Top(NamedTuple):
    """The top-level table's config fields (defaults of every run) and every field's kind."""
    fields: dict
    kinds: dict


class _DeepKind:
    """The deep side's sweep files (``lab.sweepfile.SweepKind``): a study is the grid of its
    fields' and agent entries' list values, each setting one ``RunSpec`` per seed."""

    def check_top(self, data, where):
        kinds = field_kinds()
        if not isinstance(data, dict):
            raise SweepFileError(f"{where} must be a table")
        top = _fields(data, kinds, where, TOP_KEYS)
        for k, v in top.items():
            if isinstance(v, list):
                raise SweepFileError(f"{where}: {k}: a grid belongs in a study or an agent "
                                     f"entry, not at the top level")
        return _Top(top, kinds)

    def check_study(self, study, here, top):
        return _fields(study, top.kinds, here, STUDY_KEYS)

    def count(self, study, here, fields, top, n_seeds):
        agents = entries(study.get("agents"), f"{here}.agents")
        tables = [_fields(a, top.kinds, f"{here}.agents[{j}]", {"label"})
                  for j, a in enumerate(agents)]
        size = grid_size(fields, here, {}) * sum(
            grid_size(t, f"{here}.agents[{j}]", {}) for j, t in enumerate(tables))
        return size * n_seeds, size * n_seeds, (fields, agents, tables)

    def refuse_size(self, n_tasks, n_runs, where, complete):
        if not complete and n_runs > MAX_TASKS:
            raise SweepFileError(f"{where}: the grid has more than {MAX_TASKS:,} runs (at least "
                                 f"{n_runs:,}); split it into several sweeps")
        assert MAX_TASKS <= MAX_RUNS

    def expand(self, plan, study_seeds, top, sweep_name):
        fields, agents, tables = plan.kept
        study_grid = sorted(k for k, v in fields.items() if isinstance(v, list))
        labels: dict[str, str] = {}
        runs: list[RunSpec] = []
        _refuse_shared_unread(fields, tables, top.fields, plan.here)
        for j, (entry, table) in enumerate(zip(agents, tables)):
            at = f"{plan.here}.agents[{j}]"
            base = name(entry["label"], f"{at}.label") if "label" in entry else None
            agent_grid = sorted(k for k, v in table.items() if isinstance(v, list))
            for outer in product(fields, plan.here):
                for inner in product(table, at):
                    merged = _merged(top.fields, outer, inner, at)
                    grid = {**{k: outer[k] for k in study_grid},
                            **{k: inner[k] for k in agent_grid}}
                    label = f"{plan.name}:{grid_label(base or merged.get('agent', 'sac'), grid, _show)}"
                    if label in labels:
                        raise SweepFileError(f"{at}: two runs have the label {label!r}; give each "
                                             f"agent entry a distinct label")
                    labels[label] = at
                    runs.extend(_specs(sweep_name, plan.name, label, study_seeds, merged, at))
        return runs

    def build(self, sweep_name, runs, description, where):
        _one_budget_per_run(runs, where)
        return DeepSweep(sweep_name, tuple(runs), description)


KIND = _DeepKind()


def _merged(top: dict, outer: dict, inner: dict, at: str) -> dict:
    """One grid point's fields (innermost wins), its agent and ``checkpoint_every`` checked."""
    from .config import DEEP_AGENTS
    agent = {**top, **outer, **inner}.get("agent", "sac")
    # Shared defaults (top level, study) go to the agents that read them; an agent entry's
    # own settings must be read by its agent (make_config refuses the others).
    merged = {**_read_by(agent, top), **_read_by(agent, outer), **inner}
    merged.setdefault("checkpoint_every", DEFAULT_CHECKPOINT_EVERY)
    agent = merged.get("agent", "sac")
    if agent not in DEEP_AGENTS:
        raise SweepFileError(f"{at}.agent: {agent!r} is not an agent of this "
                             f"installation (agents: {', '.join(DEEP_AGENTS)})")
    every = merged["checkpoint_every"]
    if isinstance(every, int) and not isinstance(every, bool) and every < 1:
        raise SweepFileError(f"{at}: checkpoint_every must be an integer >= 1 "
                             f"in a sweep (every run is checkpointed), got {every!r}")
    return merged


def _read_by(agent: str, table: dict) -> dict:
    from .config import read_by
    return read_by(agent, table)


def _refuse_shared_unread(fields: dict, tables: list, top: dict, here: str) -> None:
    """A study-level setting that no agent of the study reads: one line naming it."""
    agents: set[str] = set()
    for t in tables:                # an "agent" value may itself be a grid (a list)
        a = t.get("agent", fields.get("agent", top.get("agent", "sac")))
        agents.update(map(str, a if isinstance(a, list) else [a]))
    for k in sorted(fields):
        if all(k not in _read_by(a, {k: None}) for a in agents):
            raise SweepFileError(f"{here}.{k}: no agent of this study reads it "
                                 f"(agents: {', '.join(sorted(map(str, agents)))})")


def _specs(sweep: str, study: str, label: str, study_seeds, merged: dict, at: str) -> list:
    """One ``RunSpec`` per seed, each checked by ``make_config``."""
    out = []
    for s in study_seeds:
        spec = RunSpec(sweep, study, label, s, tuple(sorted(merged.items())))
        try:
            spec.config()
        except (ConfigError, ValueError) as err:
            raise SweepFileError(f"{at}: {' '.join(str(err).split())}") from None
        out.append(spec)
    return out


def _show(value) -> str:
    return ",".join(map(str, value)) if isinstance(value, tuple) else str(value)


def _one_budget_per_run(runs: list[RunSpec], where: str) -> None:
    """Two specs that are one run must ask for the same run (budget, evaluation, logging)."""
    seen: dict[str, RunSpec] = {}
    for spec in runs:
        rid = spec.run_id
        first = seen.setdefault(rid, spec)
        if first is not spec and _settings(first) != _settings(spec):
            a, b = _settings(first), _settings(spec)
            key = next(k for k in sorted(a) if a[k] != b.get(k))
            raise SweepFileError(f"{where}: {first.label!r} and {spec.label!r} (seed {spec.seed}) "
                                 f"are the same run {rid} but differ in {key} ({a[key]!r} vs "
                                 f"{b[key]!r}), which does not identify a run; make them equal "
                                 f"or change a setting that does")


def _settings(spec: RunSpec) -> dict:
    from .config import jsonable
    d = jsonable(spec.config())
    return json.loads(json.dumps(d, sort_keys=True))

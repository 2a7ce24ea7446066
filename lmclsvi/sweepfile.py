"""Sweeps are data: a TOML file (or a built-in preset) naming a grid of runs.

    name = "my-study"          # the sweep's name in the store (default: the file's stem)
    seeds = 4                  # a count (seeds 0..n-1) or a list of distinct seeds
    episodes = 1000            # K; may be overridden per study
    mdp_seed = 0               # the instance seed of every MDP; may be overridden
                               # a list [0, 3, 5] or a range { range = [0, 8] } (0..7): the
                               # instances of one setting, run in one compiled program

    [[study]]                  # one or more; each is the product mdp x agents x episodes
    name = "scaling-d"
    episodes = 500
    mdp = [{ family = "pl-bump", feature_dim = [4, 8, 16], horizon = 5 }]
    agents = [{ agent = "lmc-lsvi", lmc_steps = 20 }, { agent = "random", label = "uniform" }]

Inside ``mdp`` entries every key but ``family``, ``mdp_seed`` and ``reward_noise`` (every
family's observation noise, ``synthetic_mdps.noise``) is a family parameter;
inside ``agents`` every key but ``label`` is an ``AgentConfig`` field. A list value expands
into a grid (cartesian product) over that key. Invalid files raise ``SweepFileError`` with one
line naming the key: unknown key, wrong type, or out-of-range value (the family's and
``AgentConfig``'s own checks, prefixed with where the value sits in the file).

The skeleton (name, seeds, studies, the two passes) is ``lab.sweepfile``'s; this module is
its theory kind. Instances. ``mdp_seed`` as a list or a range is NOT a grid key: each setting becomes one task
holding all its instances, and the task runs them and its seeds in one compiled program
(``runner.run_instances``). A run's last bits depend on the batch it ran in, so the rows of
such a task are stored under hashes that include the batch's instance seeds.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path
from typing import NamedTuple

import synthetic_mdps as sm

from lab import sweepfile
from lab.grid import MAX_RUNS, MAX_TASKS, SweepFileError
from lab.grid import check_keys as _keys
from lab.grid import entries as _entries
from lab.grid import grid_size as _grid_size
from lab.grid import name as _name
from lab.grid import product as _product
from lab.grid import values as _values
from lab.sweepfile import grid_label
from lab.validation import SEED_MAX, ConfigError

from .config import AgentConfig, check_theory_applies
from .results import config_hash

__all__ = ["Sweep", "Task", "SweepFileError", "load", "load_path", "from_dict", "MAX_TASKS",
           "MAX_RUNS", "TOP_KEYS", "STUDY_KEYS"]

TOP_KEYS = {"name", "seeds", "episodes", "mdp_seed", "study", "description"}
STUDY_KEYS = {"name", "episodes", "mdp_seed", "seeds", "mdp", "agents"}


@dataclasses.dataclass(frozen=True)
class Task:
    """One unit of work: one (MDP, agent config, K) with all its seeds, vmapped together.

    ``label`` is "study:agent label"; ``config_hash`` identifies it in the store (the seed
    is a separate column). ``mdp_params`` are those of the first instance (its ``seed``
    included); ``batch``, when not empty, lists the instance seeds run together (the first is
    ``mdp_params["seed"]``), one stored row per (instance, seed) under ``config_hashes``.
    """

    sweep: str
    study: str
    label: str
    family: str
    mdp_params: dict
    agent_config: dict
    n_episodes: int
    seeds: tuple[int, ...]
    batch: tuple[int, ...] = ()

    @property
    def instance_seeds(self) -> tuple[int, ...]:
        return self.batch or (self.mdp_params["seed"],)

    def instance_params(self) -> list[dict]:
        """The recorded parameters of every instance, in ``instance_seeds`` order."""
        return [{**self.mdp_params, "seed": s} for s in self.instance_seeds]

    @property
    def config_hashes(self) -> tuple[str, ...]:
        """One store hash per instance (``store.config_hash`` with the batch)."""
        return tuple(config_hash(self.family, p, self.agent_config, self.n_episodes,
                                 self.study, self.batch) for p in self.instance_params())

    @property
    def config_hash(self) -> str:
        """The task's identity (claims, duplicates): its first instance's hash."""
        return self.config_hashes[0]

    @property
    def n_runs(self) -> int:
        return len(self.seeds) * len(self.instance_seeds)

    def make_mdps(self) -> list:
        def make(params):
            params = dict(params)
            return sm.make(self.family, seed=params.pop("seed"), **params)
        return [make(p) for p in self.instance_params()]

    def make_mdp(self):
        """The first instance (all of a batch share its structure, so its program)."""
        params = dict(self.mdp_params)
        return sm.make(self.family, seed=params.pop("seed"), **params)

    def make_config(self) -> AgentConfig:
        return AgentConfig(**self.agent_config)


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A parsed theory sweep: its name in the store, its tasks in file order (each with all
    its seeds), and the file's description."""

    name: str
    tasks: tuple[Task, ...]
    description: str = ""

    @property
    def n_runs(self) -> int:
        return sum(t.n_runs for t in self.tasks)


def load(source: str, name: str | None = None, where: str = "sweep file") -> Sweep:
    """Parse and validate TOML text ``source`` into a ``Sweep``."""
    return sweepfile.load(source, KIND, name, where)


def load_path(path: str | Path) -> Sweep:
    return sweepfile.load_path(path, KIND)


def from_dict(data: dict, name: str | None, where: str) -> Sweep:
    """Validate every key and value, count the grid (refusing one larger than ``MAX_TASKS``
    tasks or ``MAX_RUNS`` runs before expanding it), then expand it into tasks."""
    return sweepfile.parse(data, name, where, KIND)


class _Defaults(NamedTuple):
    """What a study inherits from the top level."""
    episodes: object
    mdp_seed: object


class _TheoryKind:
    """The theory side's sweep files (``lab.sweepfile.SweepKind``): a study is the product
    mdp x agents x episodes, each setting one ``Task`` with all its seeds."""

    def check_top(self, data, where):
        _keys(data, TOP_KEYS, where)
        return _Defaults(data.get("episodes"), data.get("mdp_seed", 0))

    def check_study(self, study, here, top):
        _keys(study, STUDY_KEYS, here)

    def count(self, study, here, fields, top, n_seeds):
        K_values = _values(study.get("episodes", top.episodes), f"{here}.episodes")
        for K in K_values:
            if isinstance(K, bool) or not isinstance(K, int) or K < 1:
                raise SweepFileError(f"{here}.episodes must be an integer >= 1 (or a list of them), "
                                     f"got {K!r}")
        mdps, agents = _entries(study.get("mdp"), f"{here}.mdp"), _entries(study.get("agents"),
                                                                             f"{here}.agents")
        study_mdp_seed = study.get("mdp_seed", top.mdp_seed)
        mdp_sizes = [(_grid_size(e, f"{here}.mdp[{j}]", {}, keep=("mdp_seed",)),
                      len(_instance_seeds(e.get("mdp_seed", study_mdp_seed), f"{here}.mdp[{j}]")
                          or (0,)))
                     for j, e in enumerate(mdps)]
        n_agents = sum(_grid_size(e, f"{here}.agents[{j}]", {}, keep=("label",))
                       for j, e in enumerate(agents)) * len(K_values)
        return (sum(size for size, _ in mdp_sizes) * n_agents,
                sum(size * count for size, count in mdp_sizes) * n_agents * n_seeds, K_values)

    def refuse_size(self, n_tasks, n_runs, where, complete):
        if complete and (n_tasks > MAX_TASKS or n_runs > MAX_RUNS):
            raise SweepFileError(f"{where}: the grid has {n_tasks:,} tasks and {n_runs:,} runs, more "
                                 f"than one sweep holds (at most {MAX_TASKS:,} tasks, {MAX_RUNS:,} "
                                 f"runs); split it into several sweeps")

    def expand(self, plan, study_seeds, top, sweep_name):
        here, study, K_values = plan.here, plan.study, plan.kept
        mdps = _mdp_grid(study.get("mdp"), study.get("mdp_seed", top.mdp_seed), f"{here}.mdp")
        agents = _agent_grid(study.get("agents"), f"{here}.agents")
        labels = [label for label, _, _ in agents]
        twice = sorted({lb for lb in labels if labels.count(lb) > 1})
        if twice:
            raise SweepFileError(f"{here}.agents: two agents have the label {twice[0]!r}; give "
                                 f"each a distinct label (their rows would be indistinguishable)")
        tasks = []
        for (family, params, mdp, batch), (label, agent, cfg), K in itertools.product(
                mdps, agents, K_values):
            try:
                check_theory_applies(mdp, cfg)
            except ConfigError as err:
                raise SweepFileError(f"{here}: agent {label!r} on {family}: {err}") from None
            tasks.append(Task(sweep_name, plan.name, f"{plan.name}:{label}", family, params,
                              agent, int(K), study_seeds, batch))
        return tasks

    def build(self, sweep_name, tasks, description, where):
        hashes = [t.config_hash for t in tasks]
        if len(set(hashes)) != len(hashes):
            raise SweepFileError(f"{where}: the same run appears twice in one study")
        return Sweep(sweep_name, tuple(tasks), description)


KIND = _TheoryKind()


def _instance_seeds(value, where) -> tuple[int, ...]:
    """``mdp_seed`` as a batch of instance seeds: () for one seed (an integer), the seeds of a
    list or of ``{ range = [start, stop] }`` (start..stop-1) otherwise; one line on bad input."""
    shown = f"{where}.mdp_seed"
    allowed = (f"an integer in [0, {SEED_MAX}], a list of distinct ones or "
               f"{{ range = [start, stop] }} with 0 <= start < stop <= {SEED_MAX + 1}")
    if isinstance(value, dict):
        bounds = value.get("range")
        if set(value) != {"range"} or not isinstance(bounds, list) or len(bounds) != 2 or \
                not all(isinstance(b, int) and not isinstance(b, bool) for b in bounds) or \
                not 0 <= bounds[0] < bounds[1] <= SEED_MAX + 1:
            raise SweepFileError(f"{shown} must be {allowed}, got {value!r}")
        if bounds[1] - bounds[0] > MAX_RUNS:
            raise SweepFileError(f"{shown}: a range of {bounds[1] - bounds[0]:,} instances is more "
                                 f"than a sweep holds ({MAX_RUNS:,} runs)")
        return tuple(range(bounds[0], bounds[1]))
    if isinstance(value, list):
        if not value or len(set(map(repr, value))) != len(value) or not all(
                isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= SEED_MAX
                for s in value):
            raise SweepFileError(f"{shown} must be {allowed}, got {value!r}")
        return tuple(value)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= SEED_MAX:
        raise SweepFileError(f"{shown} must be {allowed}, got {value!r}")
    return ()


def _mdp_grid(entries, mdp_seed, where) -> list[tuple[str, dict, object, tuple[int, ...]]]:
    """(family, the first instance's recorded params, that MDP, the batch's instance seeds or
    ()) per setting of the ``mdp`` entries; every instance is built (and so checked) here."""
    out = []
    for j, entry in enumerate(_entries(entries, where)):
        here = f"{where}[{j}]"
        families = entry.get("family")
        for family in families if isinstance(families, list) else [families]:
            if not isinstance(family, str) or family not in sm.FAMILIES:
                raise SweepFileError(f"{here}.family must be one of {', '.join(sm.FAMILIES)}, "
                                     f"got {family!r}")
            _keys(entry, set(sm.family_params(family)) | {"family", "mdp_seed"}
                  | set(sm.COMMON_OPTIONS), here)
            seed_value = entry.get("mdp_seed", mdp_seed)
            batch = _instance_seeds(seed_value, here)
            seeds = batch or (seed_value,)
            params = {k: v for k, v in entry.items() if k not in ("family", "mdp_seed")}
            for combo in _product(params, here):
                try:
                    mdps = [sm.make(family, seed=seed, **combo) for seed in seeds]
                except sm.InvalidMDPError as err:
                    raise SweepFileError(f"{here}: {err}") from None
                out.append((family, dict(mdps[0].params), mdps[0], batch))
    return out


def _agent_grid(entries, where) -> list[tuple[str, dict, AgentConfig]]:
    fields = {f.name for f in dataclasses.fields(AgentConfig)}
    out = []
    for j, entry in enumerate(_entries(entries, where)):
        here = f"{where}[{j}]"
        _keys(entry, fields | {"label"}, here)
        base_label = _name(entry["label"], f"{here}.label") if "label" in entry else None
        grid_keys = sorted(k for k, v in entry.items() if isinstance(v, list))
        for combo in _product({k: v for k, v in entry.items() if k != "label"}, here):
            try:
                cfg = AgentConfig(**combo)
            except ConfigError as err:
                raise SweepFileError(f"{here}: {err}") from None
            label = grid_label(base_label or cfg.agent, {k: combo[k] for k in grid_keys})
            out.append((label, dataclasses.asdict(cfg), cfg))
    return out

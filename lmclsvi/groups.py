"""Stored runs gathered for the report: a ``Group`` is the seeds of one setting on one instance,
a ``Setting`` the instances of one setting of a batch (``mdp_seed`` a list or range in the sweep
file). ``lmclsvi.exponents`` estimates on these, ``lmclsvi.analysis`` assembles the report."""

from __future__ import annotations

import dataclasses
import json
from collections import defaultdict

import numpy as np

from .results import RunRecord


@dataclasses.dataclass
class Group:
    """The seeds of one setting: cumulative regret (n_seeds, K) and what defines it."""

    sweep: str
    label: str
    family: str
    mdp_params: dict
    agent_config: dict
    horizon: int
    feature_dim: int
    cumulative: np.ndarray

    @property
    def study(self) -> str:
        return self.label.split(":", 1)[0]

    @property
    def n_episodes(self) -> int:
        return self.cumulative.shape[1]


def group_runs(runs: list[RunRecord]) -> list[Group]:
    """Gather runs by config hash (one group per setting, seeds stacked in seed order)."""
    by_hash: dict[str, list[RunRecord]] = defaultdict(list)
    for r in runs:
        by_hash[r.config_hash].append(r)
    groups = []
    for records in by_hash.values():
        records.sort(key=lambda r: r.seed)
        r = records[0]
        groups.append(Group(r.sweep, r.label, r.family, r.mdp_params, r.agent_config,
                            r.horizon, r.feature_dim,
                            np.stack([np.cumsum(x.regret) for x in records])))
    return groups


@dataclasses.dataclass
class Setting:
    """The instances of one setting (a batch of mdp seeds): one ``Group`` of seeds each,
    sorted by instance seed, all with the same seeds and K."""

    sweep: str
    label: str
    family: str
    mdp_params: dict            # without the instance seed
    agent_config: dict
    horizon: int
    feature_dim: int
    instances: list

    @property
    def study(self) -> str:
        return self.label.split(":", 1)[0]

    @property
    def n_episodes(self) -> int:
        return self.instances[0].n_episodes

    @property
    def mdp_seeds(self) -> list[int]:
        return [g.mdp_params["seed"] for g in self.instances]

    def at(self, episodes: np.ndarray) -> np.ndarray:
        """Cumulative regret at the 1-based ``episodes``: (instances, seeds, len(episodes))."""
        return np.stack([g.cumulative[:, np.asarray(episodes) - 1] for g in self.instances])

    def mean_curve(self) -> np.ndarray:
        """The instance-mean of the seed-mean cumulative regret: (K,)."""
        return np.mean([g.cumulative.mean(axis=0) for g in self.instances], axis=0)


def group_settings(groups: list[Group]) -> list[Setting]:
    """Gather groups that differ only in their instance seed (one setting of a batch)."""
    by_key: dict[tuple, list[Group]] = defaultdict(list)
    for g in groups:
        params = {k: v for k, v in g.mdp_params.items() if k != "seed"}
        key = (g.sweep, g.label, g.family, json.dumps(params, sort_keys=True),
               json.dumps(g.agent_config, sort_keys=True), g.n_episodes)
        by_key[key].append(g)
    out = []
    for (sweep, label, family, params, _, _), members in by_key.items():
        members.sort(key=lambda g: g.mdp_params["seed"])
        first = members[0]
        out.append(Setting(sweep, label, family, json.loads(params), first.agent_config,
                           first.horizon, first.feature_dim, members))
    return out

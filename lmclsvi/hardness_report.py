"""The hardness diagnostics of the instances a report covers (``synthetic_mdps.hardness``),
printed beside their results so a reader sees what not learning would have cost there.

Each distinct instance (family, parameters, instance seed) is planned and diagnosed once. A
family the diagnostics cannot handle (``hardness`` refuses it in one line, e.g. action_dim > 3)
gets that line instead of numbers.
"""

from __future__ import annotations

import json

import synthetic_mdps as sm
from synthetic_mdps.hardness import hardness

SHOWN = ("always_centre", "best_fixed", "best_per_step", "myopic", "uniform", "eps_floor")


def instance_hardness(family: str, params: dict, seed: int, cache: dict) -> dict:
    """``hardness(...).as_dict()`` of one instance, or {"not_computed": reason}."""
    key = (family, json.dumps(params, sort_keys=True), seed)
    if key not in cache:
        try:
            cache[key] = hardness(sm.make(family, seed=seed, **params)).as_dict()
        except sm.InvalidMDPError as err:
            cache[key] = {"not_computed": str(err)}
    return cache[key]


def setting_hardness(family: str, params: dict, seeds: list[int], cache: dict) -> dict:
    """Per instance of a setting, and the range over them of each fraction of V*_1."""
    per = {seed: instance_hardness(family, params, seed, cache) for seed in seeds}
    failed = [d["not_computed"] for d in per.values() if "not_computed" in d]
    if failed:
        return {"not_computed": failed[0]}
    ranges = {name: (min(d[name]["fraction"] for d in per.values()),
                     max(d[name]["fraction"] for d in per.values())) for name in SHOWN}
    ranges["spread_min"] = (min(d["spread_min"] for d in per.values()),
                            max(d["spread_min"] for d in per.values()))
    ranges["positive_fraction"] = (min(d["positive_fraction"] for d in per.values()),
                                   max(d["positive_fraction"] for d in per.values()))
    return {"ranges": ranges, "per_instance": {str(k): v for k, v in per.items()}}


def format_hardness(family: str, diag: dict) -> str:
    """One line: the range over instances of each loss, in % of V*_1."""
    if "not_computed" in diag:
        return f"  {family}: hardness not computed: {diag['not_computed']}"
    r = diag["ranges"]
    parts = [f"{name.replace('_', ' ')} {100 * r[name][0]:.1f}-{100 * r[name][1]:.1f}%"
             for name in SHOWN]
    return (f"  {family}: " + ", ".join(parts)
            + f"; spread of a* {r['spread_min'][0]:.2f}-{r['spread_min'][1]:.2f}"
            + f"; a* > 0 on {100 * r['positive_fraction'][0]:.0f}-"
              f"{100 * r['positive_fraction'][1]:.0f}%")


__all__ = ["instance_hardness", "setting_hardness", "format_hardness"]


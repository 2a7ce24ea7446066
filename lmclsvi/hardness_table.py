"""``python -m lmclsvi.hardness_table SWEEP... --csv PATH``: the hardness diagnostics
(``synthetic_mdps.hardness``) of every instance of the sweeps' T studies, one CSV row each, so
the test beds' diagnostics are committed files that one command regenerates."""

from __future__ import annotations

import json

from .cli_sweep import load_sweep
from .hardness_report import SHOWN, instance_hardness


CSV_COLUMNS = ("sweep", "study", "family", "mdp_seed", "v_star", *(f"{n}_fraction" for n in SHOWN),
               "best_fixed_lower_fraction", "best_per_step_lower_fraction", "spread_min",
               "spread_max", "positive_fraction", "trapped_from_centre")


def sweep_hardness_rows(sweep_name: str, study: str) -> list[dict]:
    """One row per distinct instance of a sweep's ``study`` (the sweep a preset's name or a
    sweep file): its hardness diagnostics as fractions of V*_1."""
    sweep = load_sweep(sweep_name)
    cache: dict = {}
    rows, seen = [], set()
    for task in (t for t in sweep.tasks if t.study == study):
        params = {k: v for k, v in task.mdp_params.items() if k != "seed"}
        for seed in task.batch or (task.mdp_params.get("seed", 0),):
            key = (task.study, task.family, json.dumps(params, sort_keys=True), seed)
            if key in seen:
                continue
            seen.add(key)
            d = instance_hardness(task.family, params, seed, cache)
            if "not_computed" in d:
                continue
            row = {"sweep": task.sweep, "study": task.study, "family": task.family,
                   "mdp_seed": seed, "v_star": d["v_star"],
                   **{f"{n}_fraction": d[n]["fraction"] for n in SHOWN},
                   "best_fixed_lower_fraction": d["best_fixed"]["lower_fraction"],
                   "best_per_step_lower_fraction": d["best_per_step"]["lower_fraction"],
                   "spread_min": d["spread_min"], "spread_max": d["spread_max"],
                   "positive_fraction": d["positive_fraction"],
                   "trapped_from_centre": d.get("trapped_from_centre", float("nan"))}
            rows.append(row)
    return rows


def main(argv=None) -> int:
    """``python -m lmclsvi.hardness_report SWEEP... --csv PATH``: the hardness diagnostics of
    every instance of the sweeps' T studies, as one CSV."""
    import argparse
    import csv
    parser = argparse.ArgumentParser(prog="python -m lmclsvi.hardness_report",
                                     description=main.__doc__)
    parser.add_argument("sweeps", nargs="+", help="preset names or sweep files")
    parser.add_argument("--study", default="T", help="which study's instances (default T)")
    parser.add_argument("--csv", required=True, help="where to write the table")
    args = parser.parse_args(argv)
    rows = [r for s in args.sweeps for r in sweep_hardness_rows(s, args.study)]
    with open(args.csv, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    print(f"wrote {args.csv}: {len(rows)} instances")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The exploration calibration's figure: each arm's per-episode flag rate against MountainCar's
engine power, without learning (``pets.calibration``), from its CSV; reads only.

    python -m paper_figures.exploration_calibration [--csv docs/results/exploration_calibration.csv]

Writes OUT/exploration_calibration.png and .pdf: one line per arm, the fraction of its
episodes (one per seed) that reached the flag at each power, with 95% Wilson intervals; the
title states the episodes per point and the seeds. Prints the table (arm x power: k/n).
"""
from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

from pets.outcomes import wilson

__all__ = ["rates", "summary", "draw", "main"]


def rates(path) -> dict[str, dict[float, tuple[int, int]]]:
    """``{arm: {power: (flags, episodes)}}`` from the calibration CSV (in file order)."""
    lines = [ln for ln in Path(path).read_text().splitlines() if not ln.startswith("#")]
    out: dict = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for row in csv.DictReader(lines):
        cell = out[row["arm"]][float(row["power"])]
        cell[0] += int(row["flag"])
        cell[1] += 1
    return {a: {p: tuple(c) for p, c in sorted(v.items())} for a, v in out.items()}


def summary(path) -> list[str]:
    """Markdown rows: per arm, its flags of its episodes at each power (``doc_tables``'
    ``calibration`` kind)."""
    table = rates(path)
    powers = sorted({p for cells in table.values() for p in cells})
    rows = ["| arm | " + " | ".join(f"{p:.4f}" for p in powers) + " |",
            "|---|" + "---|" * len(powers)]
    for arm, cells in table.items():
        rows.append(f"| {arm} | " + " | ".join(
            f"{cells[p][0]} / {cells[p][1]}" if p in cells else "" for p in powers) + " |")
    return rows


def draw(path, out) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .common import save

    table = rates(path)
    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    for i, (arm, cells) in enumerate(table.items()):
        powers = list(cells)
        frac = [k / n for k, n in cells.values()]
        lo, hi = zip(*(wilson(k, n) for k, n in cells.values()))
        x = [p * 1e3 + (i - len(table) / 2) * 0.006 for p in powers]  # dodge the error bars
        ax.errorbar(x, frac, yerr=[[max(f - a, 0.0) for f, a in zip(frac, lo)],
                                   [max(b - f, 0.0) for f, b in zip(frac, hi)]],
                    marker="o", ms=3, capsize=2, label=arm)
    ns = sorted({n for cells in table.values() for _, n in cells.values()})
    ax.set_xlabel("engine power (x 1e-3; 1.5 is Gymnasium's)")
    ax.set_ylabel("episodes reaching the flag")
    ax.set_ylim(-0.03, 1.03)
    ax.legend(fontsize=6.5, loc="upper left")
    ax.set_title(f"Exploration without learning: untrained networks + each arm's process, "
                 f"{'/'.join(map(str, ns))} episodes (seeds 0-{ns[-1] - 1}) per point, "
                 f"95% Wilson", fontsize=8)
    fig.tight_layout()
    return save(fig, out, "exploration_calibration")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_figures.exploration_calibration",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--csv", default="docs/results/exploration_calibration.csv")
    parser.add_argument("--out", default="docs/figures")
    args = parser.parse_args(argv)
    if not Path(args.csv).is_file():
        print(f"error: --csv: {args.csv} does not exist (run python -m pets.calibration)",
              file=sys.stderr)
        return 2
    for arm, cells in rates(args.csv).items():
        print(f"{arm:48s} " + "  ".join(f"{p:.4f}: {k}/{n}" for p, (k, n) in cells.items()))
    for p in draw(args.csv, args.out):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())

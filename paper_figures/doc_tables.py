"""The deep-RL tables of the docs, computed from the committed CSVs, so no printed number can
drift from its data.

A table in a Markdown file is a block between two comments; the first names its source::

    <!-- table: learning docs/results/pets_fig2_reduced_InvertedPendulum-v5.csv -->
    | curve | seeds | step | IQM [interval] | ... |
    <!-- end table -->

Kinds: ``learning`` (``pets_learning_curves.summary``: final IQM with its interval, mean,
per-seed finals, and with ``solved-at=RETURN`` the fraction of seeds that solve) of a CSV with
one figure's evaluation rows (``env=ENV`` picks one env of a CSV with several); ``solved``
(``solved_summary``, with ``solved-at=RETURN``: the seeds that solve at the end and at any
evaluation, and the best evaluation) of the same CSVs; ``diversity``
(``pets_action_diversity.summary``) of an action-diversity CSV; ``calibration``
(``exploration_calibration.summary``: flags of episodes per arm and engine power) of the
exploration calibration's CSV; ``exact-regret`` (``testbed_deep.summary``, with
``episodes=E1,E2,...``: each curve's exact regret at those evaluation episodes) of the RL test
bed's deep regret CSV; ``first-hit`` and ``first-hit-differences``
(``exploration_outcomes.outcome_table`` and ``comparison_table``: per arm its seeds with a flag
hit and its episodes before one, and each PETS-SAC arm minus its controls) of an exploration
study's episodes CSV.

    python -m paper_figures.doc_tables README.md docs/deep-rl.md           # check: exit 1 if stale
    python -m paper_figures.doc_tables --write README.md docs/deep-rl.md   # rewrite the blocks

``tests/test_doc_tables.py`` runs the check on the README and docs/deep-rl.md.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

__all__ = ["BLOCK", "table", "solved_summary", "render", "main"]

BLOCK = re.compile(r"(<!-- table: (?P<spec>[^>]*?) -->\n)(?P<body>.*?)(<!-- end table -->)",
                   re.S)


def _options(words: list[str]) -> dict[str, str]:
    opts = {}
    for w in words:
        key, sep, value = w.partition("=")
        if not sep:
            raise ValueError(f"table option {w!r} is not KEY=VALUE")
        opts[key] = value
    return opts


def table(spec: str, root: Path) -> list[str]:
    """The Markdown rows of one block's ``spec`` (``KIND CSV [KEY=VALUE ...]``), its CSV read
    relative to ``root``."""
    kind, csv_path, *rest = spec.split()
    opts = _options(rest)
    path = root / csv_path
    if kind == "diversity":
        from . import pets_action_diversity as div

        return div.summary(div.curves(div.load_csv(path)))
    if kind == "calibration":
        from .exploration_calibration import summary as calibration

        return calibration(path)
    if kind == "exact-regret":
        from .testbed_deep import summary as exact_regret

        return exact_regret(path, [int(e) for e in opts["episodes"].split(",")])
    if kind in ("first-hit", "first-hit-differences"):
        from . import exploration_outcomes as eo

        groups = eo.arms(eo.read_csv(path))
        return eo.outcome_table(groups) if kind == "first-hit" else eo.comparison_table(groups)
    if kind not in ("learning", "solved"):
        raise ValueError(f"table kind must be learning, solved, diversity, calibration, "
                         f"exact-regret, first-hit or first-hit-differences, got {kind!r}")
    from .pets_learning_curves import group_curves, summary
    from .train_sweep import read_csv

    rows = [r for r in read_csv(path) if opts.get("env") in (None, r["env"])]
    figures = group_curves(((r.get("study"), r["env"]), r["label"], r["run_id"],
                            int(r["step"]), float(r["mean_return"])) for r in rows)
    if len(figures) != 1:
        raise ValueError(f"{csv_path} holds {len(figures)} figures; pick one with env=ENV")
    solved = float(opts["solved-at"]) if "solved-at" in opts else None
    if kind == "solved":
        if solved is None:
            raise ValueError("a solved table needs solved-at=RETURN")
        return solved_summary(next(iter(figures.values())), solved)
    return summary(next(iter(figures.values())), solved)


def solved_summary(curves: dict, solved_at: float) -> list[str]:
    """Markdown rows: per curve, how many seeds end at or above ``solved_at``, how many reach
    it at any evaluation, and the best evaluation of any seed: what a task that no agent
    solves says at a glance (a table of its near-zero returns does not)."""
    rows = [f"| curve | seeds | solved at the end (>= {solved_at:g}) | solved at any evaluation "
            f"| best evaluation of any seed |", "|---|---|---|---|---|"]
    for label, (steps, returns) in sorted(curves.items()):
        returns = np.asarray(returns, dtype=np.float64)
        end = int(np.sum(returns[:, -1] >= solved_at))
        ever = int(np.sum(np.any(returns >= solved_at, axis=1)))
        rows.append(f"| {label} | {len(returns)} | {end} of {len(returns)} | {ever} of "
                    f"{len(returns)} | {returns.max():.1f} |")
    return rows


def render(text: str, root: Path) -> str:
    """``text`` with every table block's body recomputed from its CSV."""
    return BLOCK.sub(lambda m: m.group(1) + "\n".join(table(m.group("spec"), root)) + "\n"
                     + m.group(4), text)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", nargs="+", type=Path)
    p.add_argument("--write", action="store_true", help="rewrite stale blocks in place")
    p.add_argument("--root", type=Path, default=Path("."),
                   help="where the blocks' CSV paths start (default: the current directory)")
    args = p.parse_args(argv)
    stale = []
    for f in args.files:
        text = f.read_text()
        new = render(text, args.root)
        if new != text:
            stale.append(f)
            if args.write:
                f.write_text(new)
    for f in stale:
        print(f"{f}: {'rewritten' if args.write else 'stale (rerun with --write)'}")
    return 0 if args.write or not stale else 1


if __name__ == "__main__":
    sys.exit(main())

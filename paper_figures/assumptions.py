"""The assumption study's figures, drawn from its committed report and curves
(``lmclsvi.assumptions`` writes both from a store of the ``assumptions`` preset):

    python -m paper_figures.assumptions --report docs/results/assumptions_report.json \\
        --curves docs/results/assumptions_curves.csv --out docs/figures

* ``assumptions_tstar``: Algorithm 3's T-exponent, final regret and the ascent's exact
  optimisation gap against t* (Prop. C.3's t* at the right), from the previous action and from
  the box centre, beside the certified argmax;
* ``assumptions_trap``: cumulative regret on far-trap of the gradient agents and the certified
  ones (instance mean, band: min-max over instances);
* ``assumptions_theory``: theory mode under each reading of beta_K (when the study is stored);
* ``assumptions_d``: on lower-bound with headroom, each agent's final regret over the exact
  always-centre regret against d at both budgets, and Algorithm 3's over exact-posterior TS's.

Every figure's title gives its instances, seeds per instance and K; legends sit outside the data.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from lab.cli import refuse_extra, run_program
from lab.validation import InputError

from .common import save

T_STAR_ORDER = (1, 2, 5, 20, 100, "prop-c3")
STYLE = {"previous": dict(color="tab:blue", marker="o"), "centre": dict(color="tab:orange",
                                                                      marker="s")}


def _budget(rows: list[dict]) -> str:
    r = rows[0]
    return f"{r['instances']} instances x {r['seeds_per_instance']} seeds, K = {r['K']:,}"


def tstar_figure(rows: list[dict], out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    alg = [r for r in rows if r["agent"] == "lmc-lsvi"]
    ref = next((r for r in rows if r["agent"] == "lmc-lsvi-exact"), None)
    xs = np.arange(len(T_STAR_ORDER))
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    panels = (("exponent_T_curve", "exponent_T_curve_ci", "T-exponent (mean curve)"),
              ("final_regret", "final_regret_ci", "final cumulative regret"),
              ("gap_last_eighth", "gap_last_eighth_ci", "optimisation gap, last K/8 (mean)"))
    for ax, (key, ci_key, title) in zip(axes, panels):
        for init, style in STYLE.items():
            mine = {r["ascent_steps"]: r for r in alg if r["ascent_init"] == init}
            pos = [x for x, t in zip(xs, T_STAR_ORDER) if t in mine]
            vals = np.array([mine[t][key] for t in T_STAR_ORDER if t in mine])
            cis = np.array([mine[t][ci_key] for t in T_STAR_ORDER if t in mine])
            if key == "gap_last_eighth":
                vals, cis = np.maximum(vals, 1e-18), np.maximum(cis, 1e-18)
            ax.errorbar(np.asarray(pos) + (0.08 if init == "centre" else -0.08), vals,
                        yerr=[vals - cis[:, 0], cis[:, 1] - vals], capsize=3, lw=1.2,
                        label=f"Alg. 3, ascent from the {init}" +
                              (" action" if init == "previous" else ""), **style)
        if ref is not None and key in ref:
            lo, hi = ref[ci_key]
            ax.axhspan(lo, hi, color="0.8", alpha=0.6, label="certified argmax (J = 20), 95% CI")
        if key == "exponent_T_curve":
            ax.axhline(0.5, color="k", ls=":", lw=1, label="Theorem C.10: 0.5")
        if key == "gap_last_eighth":
            ax.set_yscale("log")
        ax.set_xticks(xs, [str(t) if t != "prop-c3" else "Prop. C.3" for t in T_STAR_ORDER])
        ax.set_xlabel("ascent steps t*")
        ax.set_title(title, fontsize=10)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, frameon=False, fontsize=9)
    fig.suptitle(f"t* and the start rule on the RL test bed (pl-rotated): {_budget(alg)}; "
                 f"bars: hierarchical 95% CIs", fontsize=11)
    fig.tight_layout(rect=(0, 0.1, 1, 0.95))
    paths = save(fig, out, "assumptions_tstar")
    plt.close(fig)
    return paths


def curves_figure(rows: list[dict], curves: dict, out: Path, name: str, title: str) -> list[Path]:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.6))
    for r in rows[:6]:
        c = curves[r["label"]]
        k = np.array([p["episode"] for p in c])
        mean = np.array([p["regret_mean"] for p in c])
        line, = ax.plot(k, mean, lw=1.5, label=r["label"].split(":", 1)[1] +
                        f" (exponent {r['exponent_T_curve']:.2f})")
        ax.fill_between(k, [p["regret_min"] for p in c], [p["regret_max"] for p in c],
                        color=line.get_color(), alpha=0.15, lw=0)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("episode k")
    ax.set_ylabel("cumulative regret")
    ax.set_title(f"{title}: {_budget(rows)}\nline: instance mean of seed means; band: min-max "
                 f"over instances", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8)
    fig.tight_layout()
    paths = save(fig, out, name)
    plt.close(fig)
    return paths


def d_figure(rows: list[dict], relative: list[dict], out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.4), gridspec_kw={"width_ratios": [3, 2]})
    budgets = sorted({r["K"] for r in rows})
    colours = dict(zip(sorted({r["agent"] for r in rows}), ("tab:green", "tab:blue", "tab:red")))
    dash = {K: ("--" if i < len(budgets) - 1 else "-") for i, K in enumerate(budgets)}
    for r in rows:
        d = np.array([p["d"] for p in r["per_d"]])
        v = np.array([p["ratio_to_centre"] for p in r["per_d"]])
        ci = np.array([p["ratio_to_centre_ci"] for p in r["per_d"]])
        exponent = (f", ratio exponent {r['exponent_d_ratio_to_centre']:.2f}"
                    if "exponent_d_ratio_to_centre" in r else "")
        ax.errorbar(d * (1.02 if dash[r["K"]] == "-" else 0.98), v,
                    yerr=[v - ci[:, 0], ci[:, 1] - v], capsize=3, ls=dash[r["K"]], marker="o",
                    color=colours[r["agent"]], label=f"{r['label'].split(':', 1)[1]}, "
                                                      f"K = {r['K']:,}{exponent}")
    ax.axhline(0.3, color="0.5", ls=":", lw=1)
    ax.set_xscale("log")
    ticks = sorted({p["d"] for r in rows for p in r["per_d"]})
    ax.set_xticks(ticks, [str(t) for t in ticks])
    ax.minorticks_off()
    ax.set_xlabel("feature dimension d")
    ax.set_ylabel("final regret / exact always-centre regret")
    ax.set_title("flat: the lower bound's d^1; rising like d^0.5: the theorem's d^1.5",
                 fontsize=9)
    for r in relative:
        d = np.array([p["d"] for p in r["per_d"]])
        v = np.array([p["ratio"] for p in r["per_d"]])
        ci = np.array([p["ratio_ci"] for p in r["per_d"]])
        exponent = f", exponent {r['exponent_d']:.2f}" if "exponent_d" in r else ""
        bx.errorbar(d, v, yerr=[v - ci[:, 0], ci[:, 1] - v], capsize=3, marker="o", color="k",
                    ls=dash[r["K"]], label=f"K = {r['K']:,}{exponent}")
    bx.axhline(1.0, color="0.5", ls=":", lw=1)
    bx.set_xscale("log")
    bx.set_xticks(ticks, [str(t) for t in ticks])
    bx.minorticks_off()
    bx.set_xlabel("feature dimension d")
    bx.set_ylabel("Alg. 3 final regret / exact-posterior TS's")
    bx.set_title("what Algorithm 3's approximations cost, against d", fontsize=9)
    cell = rows[0]["per_d"][0]
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = bx.get_legend_handles_labels()
    fig.legend(h1 + h2, l1 + [f"Alg. 3 / exact TS, {x}" for x in l2], loc="lower center",
               ncol=3, frameon=False, fontsize=8)
    fig.suptitle(f"d with headroom on lower-bound (c = {rows[0]['gap_scale']:g}, H = "
                 f"{rows[0]['H']}): {cell['instances']} instances x "
                 f"{cell['seeds_per_instance']} seeds, K = "
                 f"{' and '.join(f'{K:,}' for K in budgets)}; bars: hierarchical 95% CIs",
                 fontsize=11)
    fig.tight_layout(rect=(0, 0.17, 1, 0.95))
    paths = save(fig, out, "assumptions_d")
    plt.close(fig)
    return paths


def read_curves(path: Path) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = defaultdict(list)
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            out[row["label"]].append({"episode": int(row["episode"]),
                                      **{k: float(row[k]) for k in
                                         ("regret_mean", "regret_min", "regret_max")}})
    return out


def draw(report_path: Path, curves_path: Path, out: Path) -> list[Path]:
    rep = json.loads(Path(report_path).read_text())
    curves = read_curves(curves_path)
    written = []
    if rep["tstar"]:
        written += tstar_figure(rep["tstar"], out)
    if rep["trap"]:
        written += curves_figure(rep["trap"], curves, out, "assumptions_trap",
                                 "PL against a trap (far-trap, Bernoulli rewards)")
    if rep["theory"]:
        written += curves_figure(rep["theory"], curves, out, "assumptions_theory",
                                 "theory mode on the RL test bed, per reading of beta_K")
    if rep.get("d_headroom"):
        written += d_figure(rep["d_headroom"], rep["d_headroom_alg3_over_exact_ts"], out)
    return written


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m paper_figures.assumptions",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--report", default="docs/results/assumptions_report.json")
    parser.add_argument("--curves", default="docs/results/assumptions_curves.csv")
    parser.add_argument("--out", default="docs/figures")
    parser.set_defaults(run=_run)
    return parser


def _run(args, extra) -> int:
    refuse_extra(extra)
    for name in ("report", "curves"):
        if not Path(getattr(args, name)).is_file():
            raise InputError(f"--{name}: no such file {getattr(args, name)} (write it with "
                             f"python -m lmclsvi.assumptions)")
    for path in draw(Path(args.report), Path(args.curves), Path(args.out)):
        print(path)
    return 0


def main(argv=None) -> int:
    return run_program(_parser, argv)


if __name__ == "__main__":
    sys.exit(main())

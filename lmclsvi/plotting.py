"""Figures of runs already made: cumulative regret against episodes (PNG and PDF).

Plotting only reads ``RunResult``s; it computes nothing that a table or a store would need
(metrics live in ``runner`` / the CLI table). Figures are drawn on matplotlib's Agg canvas
directly (``Figure`` + ``FigureCanvasAgg``), so importing this module never changes the
process-wide backend and works without a display.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .runner import RunResult

FORMATS = ("png", "pdf")


def reference_scale(results: Mapping[str, RunResult]) -> float:
    """The factor c that makes c d^{3/2}H^{3/2}sqrt(KH) end at the first run's final mean.

    The bound of Theorem C.10 hides constants and logs, so only its shape is comparable;
    the first run given (the agent of interest) fixes where the dashed curve ends.
    """
    first = next(iter(results.values()))
    end = float(first.cumulative_regret[:, -1].mean())
    bound = float(first.bound_scale()[-1])
    return end / bound if end > 0 else 1.0 / bound


def plot_cumulative_regret(results: Mapping[str, RunResult], path_without_ext: str | Path,
                           title: str) -> list[Path]:
    """Cumulative regret vs episode for each run; write ``path_without_ext``.png and .pdf.

    results: label -> RunResult, all on the same MDP (same H and d). Each run is drawn as its
    mean over seeds (line) and its min-max over seeds (band). The dashed curve is
    c d^{3/2} H^{3/2} sqrt(T), T = kH, with c from ``reference_scale`` (stated in the legend).
    Left panel: linear axes. Right panel: log-log, where sqrt(T) growth is a slope of 1/2 and
    linear regret a slope of 1.

    Returns the written paths, PNG first.
    """
    if not results:
        raise ValueError("plot_cumulative_regret needs at least one result")
    path = Path(path_without_ext)
    path.parent.mkdir(parents=True, exist_ok=True)
    first_label = next(iter(results))
    first = results[first_label]
    c = reference_scale(results)

    fig = Figure(figsize=(11, 4.4), layout="constrained")
    FigureCanvasAgg(fig)
    ax_lin, ax_log = fig.subplots(1, 2)
    n_seeds = {len(r.seeds) for r in results.values()}
    seeds_text = f"{n_seeds.pop()} seeds" if len(n_seeds) == 1 else "seeds per run"
    for i, (label, res) in enumerate(results.items()):
        cum = res.cumulative_regret                     # (n_seeds, K)
        k = np.arange(1, res.n_episodes + 1)
        mean, lo, hi = cum.mean(axis=0), cum.min(axis=0), cum.max(axis=0)
        color = f"C{i}"
        for ax in (ax_lin, ax_log):
            ax.fill_between(k, lo, hi, color=color, alpha=0.2, linewidth=0)
            ax.plot(k, mean, color=color, linewidth=1.8,
                    label=f"{label}: mean, band min–max over {len(res.seeds)} seeds")
    k = np.arange(1, first.n_episodes + 1)
    ref = c * first.bound_scale()
    ref_label = (r"$c\,d^{3/2}H^{3/2}\sqrt{T}$ at $T=kH$, " + f"c = {c:.3g} "
                 f"(scaled to end at {first_label}'s mean; Thm. C.10's rate)")
    for ax in (ax_lin, ax_log):
        ax.plot(k, ref, color="0.3", linestyle="--", linewidth=1.2, label=ref_label)
        ax.set_xlabel("episode k")
        ax.grid(True, alpha=0.3)
    ax_lin.set_ylabel(r"cumulative regret $\sum_{j\leq k} V^*_1 - V^{\pi_j}_1$")
    ax_lin.set_ylim(bottom=0)
    ax_lin.set_title("linear axes")
    ax_log.set_xscale("log")
    ax_log.set_yscale("log")
    positive = [r.cumulative_regret.mean(axis=0) for r in results.values()] + [ref]
    floor = min(float(np.min(p[p > 0])) for p in positive if np.any(p > 0))
    ax_log.set_ylim(bottom=floor / 2)
    ax_log.set_title("log–log (√T growth = slope 1/2, linear = slope 1)")
    handles, labels = ax_lin.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(f"{title}  ({seeds_text}; exact expected regret)")
    written = []
    for ext in FORMATS:
        out = path.with_name(f"{path.name}.{ext}")
        # no creation date in the PDF: the same figure is the same bytes
        fig.savefig(out, dpi=130, metadata={"CreationDate": None} if ext == "pdf" else None)
        written.append(out)
    return written

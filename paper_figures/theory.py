"""The theory figures, drawn only from the results store (they never run an experiment).

    python -m paper_figures.theory --store results/lmclsvi.sqlite [--sweep quick] [--out DIR]

1. ``regret_vs_T``: cumulative regret against T = kH on log-log axes, one panel per family,
   Algorithm 3 and the baselines of study "T" (mean line, min-max band over seeds), with the
   bound's slope 1/2 drawn through Algorithm 3's last point.
2. ``exponents``: fitted exponents in T (per agent), d and H (per scaling study) with 95%
   bootstrap CIs, against the theorem's 0.5, 1.5 and 2.0 (``lmclsvi.analysis``).
3. ``tstar_ablation``: final regret against the number of ascent steps t* (study "tstar"),
   the certified-argmax agent as a horizontal line, and Prop. C.3's t* for that instance.
4. ``chains``: n parallel chains (``lmc-lsvi-optimistic``) against one chain whose LMC
   burn-in is n times longer (study "chains"; the linear analogue of the paper's Fig. 5b).
5. ``pl_vs_multimodal``: final regret of every agent of study "T" on the PL family and on the
   multimodal family (what happens when the assumption fails).
6. ``regret_per_episode``: mean regret per episode against k on log-log axes (study "T"), the
   offset-free view of the exponent in T: slope -1/2 for sqrt(T) regret, 0 for linear.
7. ``testbed_regret`` (``paper_figures.testbed``): study "T" run on several instances
   (``mdp_seed`` a range), the instance-mean regret with its hierarchical band, in two panels.
   Figures 1 and 6 leave such batched settings to it.

Each figure is written as PNG and PDF; a figure whose study is absent from the store is
skipped with a note (never an empty plot).
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from lmclsvi import analysis
from lab.store import DEFAULT_PATH
from lmclsvi.results import Store

from .common import save as _save
from .testbed import testbed_regret, testbed_stem as _testbed_stem
from .theory_common import ALG3
from .theory_common import agent_label as _agent_label
from .theory_common import figure as _figure
from .theory_common import study as _study



def _family_panels(groups):
    """One panel per family, side by side: (figure, [(axes, family, its groups)]), Algorithm 3
    first in each panel and the rest by label, so colours match across the figures."""
    families = sorted({g.family for g in groups})
    fig = _figure(5.2 * len(families), 4.6)
    axes = np.atleast_1d(fig.subplots(1, len(families), squeeze=False)[0])
    panels = [(ax, family, sorted((g for g in groups if g.family == family),
                                  key=lambda g: (g.agent_config["agent"] != ALG3, _agent_label(g))))
              for ax, family in zip(axes, families)]
    return fig, panels


def _unbatched(groups):
    """The groups that are not one instance of a batch (those are drawn by figure 7)."""
    batched = {id(g) for st in analysis.group_settings(groups) if len(st.instances) > 1
               for g in st.instances}
    return [g for g in groups if id(g) not in batched]


def regret_vs_T(groups, out: Path) -> list[Path]:
    groups = _unbatched(groups)
    study = _study(groups, "T") + _study(groups, "T-theory")
    if not study:
        return []
    fig, panels = _family_panels(study)
    for ax, family, members in panels:
        for i, g in enumerate(members):
            T = g.horizon * np.arange(1, g.n_episodes + 1)
            c = g.cumulative
            ax.fill_between(T, np.maximum(c.min(0), 1e-12), c.max(0), color=f"C{i}", alpha=0.18,
                            linewidth=0)
            ax.plot(T, c.mean(0), color=f"C{i}", lw=1.6, label=f"{_agent_label(g)} ({len(c)} seeds)")
        alg3 = next((g for g in members if g.agent_config["agent"] == ALG3), members[0])
        T = alg3.horizon * np.arange(1, alg3.n_episodes + 1)
        end = alg3.cumulative.mean(0)[-1]
        ax.plot(T, end * np.sqrt(T / T[-1]), "k--", lw=1, label=r"slope 1/2 ($\sqrt{T}$, Thm. C.10)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("T = kH (steps)")
        ax.set_title(f"{family}: d={alg3.feature_dim}, H={alg3.horizon}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    panels[0][0].set_ylabel("cumulative exact regret (mean, min–max band)")
    fig.suptitle("Regret against T: Algorithm 3 and baselines")
    return _save(fig, out, "regret_vs_T")


def exponents(groups, runs, out: Path) -> list[Path]:
    """Fitted exponents with 95% CIs: in T both the seed-mean curve's slope (circle) and the
    offset-free per-episode estimate (square); in d and H the fixed-K slope. Red: Theorem C.10;
    grey: the minimax lower bound Omega(d H sqrt(T)) (``analysis``)."""
    rep = analysis.report(runs)
    entries = []
    for r in [r for r in rep["runs"] if not r.get("one_of_a_batch")] + rep.get("settings", []):
        if r["label"].split(":")[0] in ("T", "T-theory") and np.isfinite(r["exponent_T_curve"]):
            entries.append((f"T: {r['label'].split(':', 1)[1]} ({r['family']})",
                            [(r["exponent_T_curve"], r["exponent_T_curve_ci"], "o"),
                             (r["exponent_T_increments"], r["exponent_T_increments_ci"], "s")],
                            0.5, analysis.LOWER_BOUND_EXPONENT["T"]))
    for sc in rep["scaling"]:
        entries.append((f"{sc['variable']} ({sc['label']}, {sc['family']}, K={sc['K']})", [(sc["exponent"], sc["ci"], "o")], sc["theorem"],
                        sc["lower_bound"]))
    if not entries:
        return []
    fig = _figure(8.5, 0.36 * len(entries) + 1.8)
    ax = fig.subplots()
    y = np.arange(len(entries))
    for i, (name, points, theorem, lower) in enumerate(entries):
        for j, (value, (lo, hi), marker) in enumerate(points):
            if not np.isfinite(value):
                continue
            offset = 0.15 * (j - (len(points) - 1) / 2)
            ax.errorbar(value, i + offset, xerr=[[max(value - lo, 0)], [max(hi - value, 0)]],
                        fmt=marker, color=f"C{j}", capsize=3, ms=4)
        ax.plot([theorem, theorem], [i - 0.4, i + 0.4], color="C3", lw=2)
        ax.plot([lower, lower], [i - 0.4, i + 0.4], color="0.5", lw=2)
    ax.set_yticks(y, [e[0] for e in entries], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("fitted exponent, 95% bootstrap CI over seeds (hierarchical: instances, then "
                  "seeds, for settings run on several instances)\n"
                  "T: o slope of the mean regret over [K/16, K], s from its per-episode increments\n"
                  "red: Theorem C.10 (T 0.5; d 1.5, H 2.0 at fixed K); "
                  "grey: lower bound d H sqrt(T) (T 0.5; d 1.0, H 1.5)", fontsize=8)
    ax.grid(True, axis="x", alpha=0.3)
    ax.set_title("Exponents in T, d, H: theorem (red), lower bound (grey)", fontsize=10)
    return _save(fig, out, "exponents")


def regret_per_episode(groups, out: Path) -> list[Path]:
    """Mean regret per episode against k (log-log, averaged over log-spaced windows), study "T":
    slope -1/2 is sqrt(T) regret, 0 is linear regret (an offset cannot fake either)."""
    study = _study(_unbatched(groups), "T")
    if not study:
        return []
    fig, panels = _family_panels(study)
    for ax, family, members in panels:
        for i, g in enumerate(members):
            edges = np.unique(np.geomspace(1, g.n_episodes, 40).astype(int))
            per = np.diff(g.cumulative.mean(0)[edges - 1]) / np.diff(edges)
            mid = np.sqrt(edges[1:] * edges[:-1])
            keep = per > 0
            ax.plot(mid[keep], per[keep], "-", color=f"C{i}", lw=1.4, label=_agent_label(g))
        alg3 = next((g for g in members if g.agent_config["agent"] == ALG3), members[0])
        k = np.arange(1, alg3.n_episodes + 1)
        last = (alg3.cumulative.mean(0)[-1] - alg3.cumulative.mean(0)[alg3.n_episodes // 2 - 1]) / (
            alg3.n_episodes - alg3.n_episodes // 2)
        if last > 0:
            ax.plot(k, last * np.sqrt(0.75 * alg3.n_episodes / k), "k--", lw=1,
                    label=r"slope $-1/2$ ($\sqrt{T}$ regret)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("episode k")
        ax.set_title(f"{family}: d={alg3.feature_dim}, H={alg3.horizon}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    panels[0][0].set_ylabel("exact regret per episode (seed mean, log-spaced windows)")
    fig.suptitle("Regret per episode: slope -1/2 is the sqrt(T) regime, 0 is linear regret")
    return _save(fig, out, "regret_per_episode")


def tstar_ablation(groups, out: Path) -> list[Path]:
    study = _study(groups, "tstar")
    ascent = sorted((g for g in study if g.agent_config["agent"] == ALG3),
                    key=lambda g: g.agent_config["ascent_steps"])
    exact = [g for g in study if g.agent_config["agent"] == "lmc-lsvi-exact"]
    if not ascent:
        return []
    fig = _figure(6.4, 4.4)
    ax = fig.subplots()
    xs = np.array([g.agent_config["ascent_steps"] for g in ascent], dtype=float)
    means = np.array([g.cumulative[:, -1].mean() for g in ascent])
    cis = np.array([analysis.bootstrap_ci(g.cumulative[:, -1]) for g in ascent])
    plot_x = np.maximum(xs, 0.5)                  # t* = 0 drawn at 0.5 on the log axis
    ax.errorbar(plot_x, means, yerr=[means - cis[:, 0], cis[:, 1] - means], fmt="o-",
                capsize=3, label="lmc-lsvi, t* ascent steps (0 drawn at 0.5)")
    for g in exact:
        ax.axhline(g.cumulative[:, -1].mean(), color="C2", ls="--", label="lmc-lsvi-exact (certified argmax)")
    threshold = _prop_c3_threshold(ascent[0])
    if threshold is not None:
        ax.axvline(max(threshold, 0.5), color="C3", ls=":",
                   label=f"Prop. C.3 t* for this instance (h=1): {threshold}")
    ax.set_xscale("log")
    ax.set_xlabel("gradient-ascent steps t*")
    ax.set_ylabel(f"cumulative regret at K={ascent[0].n_episodes} (95% CI)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"t* ablation on {ascent[0].family} (d={ascent[0].feature_dim}, H={ascent[0].horizon})")
    return _save(fig, out, "tstar_ablation")


def _prop_c3_threshold(group) -> int | None:
    """Prop. C.3's t* at h = 1 for the stored instance (analysis of stored parameters)."""
    import synthetic_mdps as sm
    from lmclsvi import theory
    params = dict(group.mdp_params)
    mdp = sm.make(group.family, seed=params.pop("seed"), **params)
    if not mdp.feature_map.claims_pl:
        return None
    cond = sm.pl_condition_number(mdp, sm.optimal_values(mdp))
    if not np.isfinite(cond):
        return None
    return int(theory.ascent_steps(cond, mdp.horizon, group.n_episodes, mdp.feature_dim, 10**6)[0])


def chains(groups, out: Path) -> list[Path]:
    study = _study(groups, "chains")
    parallel = sorted((g for g in study if g.agent_config["agent"] == "lmc-lsvi-optimistic"),
                      key=lambda g: g.agent_config["n_chains"])
    burn = sorted((g for g in study if g.agent_config["agent"] == ALG3),
                  key=lambda g: g.agent_config["lmc_steps"])
    if not parallel or not burn:
        return []
    fig = _figure(6.4, 4.4)
    ax = fig.subplots()
    base = burn[0].agent_config["lmc_steps"]
    for name, members, n_of in (("n parallel chains, Q = max_i Q_i (Thm. C.11)", parallel,
                                 lambda g: g.agent_config["n_chains"]),
                                (f"one chain, burn-in n x {base} LMC steps", burn,
                                 lambda g: g.agent_config["lmc_steps"] / base)):
        ns = np.array([n_of(g) for g in members], dtype=float)
        means = np.array([g.cumulative[:, -1].mean() for g in members])
        cis = np.array([analysis.bootstrap_ci(g.cumulative[:, -1]) for g in members])
        ax.errorbar(ns, means, yerr=[means - cis[:, 0], cis[:, 1] - means], fmt="o-", capsize=3,
                    label=name)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("n")
    ax.set_ylabel(f"cumulative regret at K={parallel[0].n_episodes} (95% CI)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("n parallel chains vs one chain with n-fold burn-in")
    return _save(fig, out, "chains")


def pl_vs_multimodal(groups, out: Path) -> list[Path]:
    study = _study(groups, "T")
    by_agent = defaultdict(dict)
    for g in study:
        if g.family in ("pl-bump", "multimodal"):
            by_agent[_agent_label(g)][g.family] = g
    agents = sorted(a for a, fams in by_agent.items() if len(fams) == 2)
    if not agents:
        return []
    fig = _figure(1.2 * len(agents) + 3, 4.4)
    ax = fig.subplots()
    width = 0.38
    for j, family in enumerate(("pl-bump", "multimodal")):
        means, errs = [], [[], []]
        for a in agents:
            final = by_agent[a][family].cumulative[:, -1]
            lo, hi = analysis.bootstrap_ci(final)
            means.append(final.mean())
            errs[0].append(final.mean() - lo)
            errs[1].append(hi - final.mean())
        ax.bar(np.arange(len(agents)) + (j - 0.5) * width, means, width, yerr=errs, capsize=3,
               label=f"{family} ({'PL holds' if family == 'pl-bump' else 'PL fails'})")
    ax.set_xticks(np.arange(len(agents)), agents, rotation=20, ha="right", fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("cumulative regret at final K (95% CI)")
    ax.legend(fontsize=8)
    ax.set_title("When the PL assumption fails: PL family vs multimodal family")
    return _save(fig, out, "pl_vs_multimodal")


FIGURES = {"1": regret_vs_T, "2": exponents, "3": tstar_ablation, "4": chains, "5": pl_vs_multimodal,
           "6": regret_per_episode, "7": testbed_regret}


def draw(store_path, out, sweep=None, only=None, csv_dir=None) -> dict[str, list[Path]]:
    """Draw the theory figures from the store; returns figure number -> written paths.
    ``csv_dir``: where figure 7 writes its curves (default: next to the figures)."""
    with Store(store_path, readonly=True) as store:
        runs = store.runs(sweep=sweep)
    groups = analysis.group_runs(runs)
    written = {}
    for number, fn in FIGURES.items():
        if only and number not in only:
            continue
        if fn is exponents:
            written[number] = fn(groups, runs, Path(out))
        elif fn is testbed_regret:
            name = f"{sweep or 'all'}_curves.csv"
            written[number] = fn(groups, Path(out), Path(csv_dir or out) / name,
                                 stem=_testbed_stem(sweep))
        else:
            written[number] = fn(groups, Path(out))
    return written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="paper_figures.theory", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", default=str(DEFAULT_PATH))
    parser.add_argument("--sweep", default=None, help="only runs of this sweep (default: all)")
    parser.add_argument("--out", default="results/figures")
    args = parser.parse_args(argv)
    for number, paths in draw(args.store, args.out, args.sweep).items():
        print(f"figure {number}: " + (", ".join(map(str, paths)) if paths else "skipped (no such study in the store)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())

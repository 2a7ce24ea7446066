"""Figure 7 of ``lmclsvi figures theory`` (``paper_figures.theory``): study "T" run on several
instances (``mdp_seed`` a range), the instance-mean cumulative regret against T with its
hierarchical 95% band (instances, then seeds), each curve kind its own colour and line style,
the legend outside the data, and the points where Algorithm 3's regret crosses greedy's and
eps-greedy's marked. Panel 1: Algorithm 3 against the agents that do not explore on purpose;
panel 2: against every other kind the study holds (``panels``), so an agent added to
``lmclsvi.AGENTS`` is drawn without a change here. Its CSV (every curve at log-spaced
episodes) is written next to it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lmclsvi import analysis

from .common import save as _save
from .theory_common import ALG3, agent_label as _agent_label, figure as _figure, study as _study


# Each curve kind's colour and line style, the same in both panels. A kind not listed here (an
# agent added to lmclsvi.AGENTS since) is still drawn: in a colour of its own, by its place in
# ``_kinds()``.
_STYLE = {"lmc-lsvi": ("#1f4e9e", "-"), "greedy": ("#c0392b", "--"), "eps-greedy": ("#e67e22", "-."),
          "random": ("#7f7f7f", ":"), "lsvi-ucb": ("#2e8b57", (0, (5, 1, 1, 1))),
          "lmc-lsvi-optimistic": ("#8e44ad", (0, (3, 1, 1, 1, 1, 1))),
          "lmc-lsvi-exact": ("#17becf", (0, (1, 1))), "eps-ts": ("#8c564b", (0, (4, 2))),
          "exact-posterior": ("#e377c2", (0, (2, 1))), "lmc-lsvi-exact long J": ("#9467bd", (0, (6, 2))),
          "bandit-ts": ("#2ca02c", (0, (3, 3)))}
# Panel 1: Algorithm 3 against the agents that do not explore on purpose. Panel 2: against
# every other kind the study holds (greedy for scale).
_NON_EXPLORERS = ("greedy", "eps-greedy", "bandit-ts", "random")
_TITLES = ("Algorithm 3 against agents that do not explore on purpose",
           "Algorithm 3 against the other explorers (greedy for scale)")
# Kinds that are settings of an agent rather than agents (``_kind``).
_SETTING_KINDS = ("greedy", "exact-posterior", "lmc-lsvi-exact long J")


def _kinds() -> tuple[str, ...]:
    """Every curve kind, in a fixed order: the agent table's agents, then the settings
    ``_kind`` tells apart."""
    from lmclsvi import AGENTS
    return tuple(AGENTS) + _SETTING_KINDS


def panels(kinds) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """Figure 7's two panels (title, kinds) for the curve kinds a study holds: every kind is in
    one (Algorithm 3 in both, greedy also in the second for scale)."""
    order = {k: i for i, k in enumerate(_kinds())}
    kinds = set(kinds)
    first = (ALG3,) + tuple(k for k in _NON_EXPLORERS if k in kinds)
    rest = sorted(kinds - set(first), key=lambda k: (order.get(k, len(order)), k))
    return ((_TITLES[0], first),
            (_TITLES[1], (ALG3, *rest) + (("greedy",) if "greedy" in kinds else ())))


def style(kind: str) -> tuple:
    """(colour, line style) of a curve kind: ``_STYLE``'s, else one of its own."""
    if kind in _STYLE:
        return _STYLE[kind]
    kinds = _kinds()
    return (f"C{kinds.index(kind) % 10 if kind in kinds else 9}", "-")


def _kind(st) -> str:
    """An agent's curve kind: the agent, with greedy (eps = 0), the certified-argmax agent's
    exact-posterior draw (J = infinity) and its long chains (J >= 100) told apart."""
    agent, cfg = st.agent_config["agent"], st.agent_config
    if agent == "eps-greedy" and cfg["epsilon"] == 0:
        return "greedy"
    if agent == "lmc-lsvi-exact" and cfg.get("lmc_sampler") == "posterior":
        return "exact-posterior"
    if agent == "lmc-lsvi-exact" and (cfg.get("lmc_steps") or 0) >= 100:
        return "lmc-lsvi-exact long J"
    return agent


def _band(st, episodes):
    """Instance-mean cumulative regret at ``episodes`` and its hierarchical 95% band."""
    values = st.at(episodes)
    boot = analysis.hierarchical_replicates(values, analysis.N_BOOTSTRAP,
                                            np.random.default_rng(0))
    return values.mean(axis=(0, 1)), np.quantile(boot, 0.025, 0), np.quantile(boot, 0.975, 0)


def testbed_regret(groups, out: Path, csv_path: Path | None = None,
                   stem: str = "testbed_regret") -> list[Path]:
    settings = [st for st in analysis.group_settings(_study(groups, "T"))
                if len(st.instances) > 1 and st.agent_config["mode"] == "tuned"]
    if not settings:
        return []
    K = max(st.n_episodes for st in settings)
    settings = [st for st in settings if st.n_episodes == K]
    episodes = np.unique(np.round(np.geomspace(1, K, 60)).astype(int))
    curves = {id(st): _band(st, episodes) for st in settings}
    alg3 = next((st for st in settings if _kind(st) == ALG3), None)
    crossings = {}
    if alg3 is not None:
        for c in analysis.crossovers(settings):
            if c["learner_agent"] != ALG3:
                continue
            base = next(st for st in settings if st.label == c["baseline"])
            if c["crossing_episode"]:
                k = c["crossing_episode"]
                crossings[_kind(base)] = (k, alg3.mean_curve()[k - 1], c)
    fig = _figure(12.5, 4.9)
    the_panels = panels({_kind(st) for st in settings})
    axes = fig.subplots(1, len(the_panels), sharey=True)
    handles = {}
    for ax, (title, kinds) in zip(axes, the_panels):
        members = [st for kind in kinds for st in settings if _kind(st) == kind]
        for st in members:
            mean, lo, hi = curves[id(st)]
            colour, line_style = style(_kind(st))
            T = st.horizon * episodes
            ax.fill_between(T, np.maximum(lo, 1e-9), hi, color=colour, alpha=0.15, lw=0)
            line, = ax.plot(T, mean, color=colour, ls=line_style, lw=1.8)
            handles[_agent_label(st.instances[0])] = line
        for j, (kind, (k, y, c)) in enumerate(crossings.items()):
            if kind in kinds:
                T = alg3.horizon * k
                ax.plot([T], [y], "o", ms=8, mfc="none", mec="k", mew=1.5, zorder=5)
                ax.annotate(f"crosses {kind}\nat k = {k:,}", (T, y), textcoords="offset points",
                            xytext=(10, -26 - 22 * j), fontsize=7,
                            arrowprops=dict(arrowstyle="-", lw=0.5))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("T = kH (steps)")
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.25)
    if alg3 is not None:
        T = alg3.horizon * episodes
        end = alg3.mean_curve()[-1]
        for ax in axes:
            ref, = ax.plot(T, end * np.sqrt(T / T[-1]), color="k", lw=0.8, ls=(0, (8, 4)))
        handles[r"slope 1/2 through Alg. 3's end ($\sqrt{T}$)"] = ref
    handles["crossover (Alg. 3 stays below from there)"] = axes[0].plot(
        [], [], "o", ms=8, mfc="none", mec="k", mew=1.5)[0]
    axes[0].set_ylabel("cumulative exact regret\n(instance mean, hierarchical 95% band)")
    first = settings[0]
    fig.legend(list(handles.values()), list(handles), loc="outside right center", fontsize=8,
               frameon=False)
    offset = first.mdp_params.get("optimum_offset")
    fig.suptitle(f"{first.family}, d={first.feature_dim}, H={first.horizon}, "
                 f"{first.mdp_params.get('reward_noise', 'noiseless')} rewards"
                 + (f", optimum offset {offset}" if offset is not None else "")
                 + f": {len(first.instances)} instances x "
                 f"{first.instances[0].cumulative.shape[0]} seeds, K = {K:,}", fontsize=10)
    paths = _save(fig, out, stem)
    if csv_path is not None:
        _write_curves(csv_path, settings, episodes, curves)
    return paths


def _write_curves(path: Path, settings, episodes, curves) -> None:
    import csv
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["sweep", "label", "agent", "epsilon", "family", "d", "H", "instances",
                    "seeds_per_instance", "episode", "T", "mean_cumulative_regret", "ci_low",
                    "ci_high"])
        for st in settings:
            mean, lo, hi = curves[id(st)]
            for k, m_, l_, h_ in zip(episodes, mean, lo, hi):
                w.writerow([st.sweep, st.label, st.agent_config["agent"],
                            st.agent_config["epsilon"], st.family, st.feature_dim, st.horizon,
                            len(st.instances), st.instances[0].cumulative.shape[0], int(k),
                            int(k * st.horizon), repr(float(m_)), repr(float(l_)),
                            repr(float(h_))])




def testbed_stem(sweep: str | None) -> str:
    """Figure 7's file name: ``testbed_regret`` for the bandit-like test bed (and the demo on
    its instances), ``SWEEP_regret`` for any other sweep, so the figures of both test beds can
    sit side by side in docs/figures."""
    return "testbed_regret" if sweep in (None, "testbed", "demo") else f"{sweep}_regret"

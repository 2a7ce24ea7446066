"""The RL test bed as a deep task: the deep agents' exact regret beside Algorithm 3's.

    python -m paper_figures.testbed_deep          # from the committed evaluations
    python -m paper_figures.testbed_deep --store results/testbed-deep.sqlite   # or a store

Reads the evaluations of train-sweep ``testbed-deep`` (``pets.sweep_presets``): from a store,
or from their committed export, docs/results/testbed_deep.csv (``lmclsvi results export
--train-sweep testbed-deep``; its runs are docs/results/sweeps/testbed_deep.toml's). On
``LinearMDPTestbed-v0`` an evaluation is the exact expected return V^pi_1 of the agent's
deterministic policy (``pets.loop.evaluate``), so V*_1 - V^pi_1 is that policy's exact regret
per episode; the evaluation at environment step t comes after t / H training episodes.

Beside them, Algorithm 3 as the RL test bed runs it (the ``testbed-rl`` preset's "Alg. 3 (J =
20, beta = 2)"), run here on the same instance (its mdp seed 0, checked against the deep env's)
for as many episodes and seeds: its exact per-episode regret is that of the policy it committed
to (its Thompson sample), averaged over the ``WINDOW`` episodes up to each evaluation's. The
always-centre policy's exact regret is the line of no learning. The two are not the same
quantity for the deep agents (their deterministic policy, not their exploring one), which is
why the deep agents' is the kinder reading.

Writes docs/results/testbed_deep_regret.csv (per curve and evaluation episode: mean over seeds,
95% percentile bootstrap CI over seeds, number of seeds) and testbed_deep.png/.pdf; prints the
last evaluation's table. ``make figures-deep`` redraws it with the other deep figures.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from lab.cli import refuse_extra, run_program
from lab.validation import InputError

from .common import save

SWEEP = "testbed-deep"
ALG3 = "T:Alg. 3 (J = 20, beta = 2)"        # the testbed-rl preset's label
WINDOW = 50                                 # Algorithm 3's episodes averaged per point
CENTRE = "always-centre (no learning)"


def _mean_ci(samples: np.ndarray) -> tuple[float, float, float]:
    from lmclsvi.exponents import bootstrap_ci
    lo, hi = bootstrap_ci(samples)
    return float(np.mean(samples)), lo, hi


def read_evaluations(source: str | Path, sweep: str = SWEEP) -> list:
    """The evaluations (``pets.sweep_results.EvalRow``) of ``sweep``, from a store or from a
    CSV that ``lmclsvi results export --train-sweep`` wrote."""
    from pets.sweep_results import EvalRow, evaluations

    if str(source).endswith(".csv"):
        with open(source, newline="") as f:
            rows = [EvalRow(r["sweep"], r["study"], r["env"], r["label"], r["run_id"],
                            int(r["seed"]), int(r["step"]), float(r["mean_return"]))
                    for r in csv.DictReader(f)]
        rows = [r for r in rows if r.sweep == sweep]
        if not rows:
            raise InputError(f"--evaluations: no evaluation of train-sweep {sweep!r} in {source}")
        return rows
    return evaluations(source, sweep)


def deep_regrets(source: str | Path, sweep: str = SWEEP) -> tuple[dict, object, int]:
    """curve -> {episode: per-seed exact regrets (n,)}, the deep env, and H."""
    from pets.envs import Env

    rows = read_evaluations(source, sweep)
    envs = {r.env for r in rows}
    if len(envs) != 1 or next(iter(envs)) != "LinearMDPTestbed-v0":
        raise InputError(f"--sweep: {sweep} must be on LinearMDPTestbed-v0 only, got "
                         f"{sorted(envs)}")
    env = Env("LinearMDPTestbed-v0", 0)
    v_star, H = env.optimal_return, env.mdp.horizon
    out: dict[str, dict[int, list]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        out[r.label][r.step // H].append(v_star - r.mean_return)
    return {k: {e: np.array(v) for e, v in sorted(d.items())} for k, d in out.items()}, env, H


def algorithm3_regret(env, n_episodes: int, n_seeds: int) -> np.ndarray:
    """Algorithm 3's exact per-episode regret (n_seeds, n_episodes) on the deep env's MDP."""
    import lmclsvi
    from lmclsvi.presets import preset

    task = next(t for t in preset("testbed-rl").tasks if t.label == ALG3)
    mdp = next(m for m in task.make_mdps() if m.params["seed"] == 0)
    deep = env.mdp
    if (mdp.family, mdp.params, mdp.reward_noise) != (deep.family, deep.params,
                                                       deep.reward_noise):
        raise InputError(f"the deep env's MDP ({deep.family} {deep.params}) is not the RL test "
                         f"bed's instance 0 ({mdp.family} {mdp.params})")
    res = lmclsvi.run(mdp, task.make_config(), n_episodes, seeds=range(n_seeds), progress=False)
    return np.asarray(res.regret)


def rows(source: str | Path, sweep: str = SWEEP) -> tuple[list[dict], dict]:
    """The CSV's rows and the context (H, K, seeds, the always-centre regret)."""
    deep, env, H = deep_regrets(source, sweep)
    n_seeds = max(len(v) for d in deep.values() for v in d.values())
    K = max(e for d in deep.values() for e in d)
    alg3 = algorithm3_regret(env, K, n_seeds)
    v_star = env.optimal_return
    centre = v_star - env.exact_return(lambda obs: np.zeros(env.act_dim))
    out = []
    episodes = sorted({e for d in deep.values() for e in d})
    for label, per in sorted(deep.items()):
        for e, v in per.items():
            mean, lo, hi = _mean_ci(v)
            out.append({"curve": label, "episode": e, "regret_mean": mean, "regret_lo": lo,
                        "regret_hi": hi, "seeds": len(v)})
    for e in episodes:
        if e < 1:
            continue
        window = alg3[:, max(0, e - WINDOW):e].mean(axis=1)
        mean, lo, hi = _mean_ci(window)
        out.append({"curve": "Alg. 3 (J = 20, beta = 2)", "episode": e, "regret_mean": mean,
                    "regret_lo": lo, "regret_hi": hi, "seeds": alg3.shape[0]})
    context = {"H": H, "K": K, "seeds": n_seeds, "centre": centre, "v_star": v_star}
    return out, context


def figure(table: list[dict], context: dict, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4.8))
    by: dict[str, list[dict]] = defaultdict(list)
    for r in table:
        by[r["curve"]].append(r)
    for label, rs in by.items():
        rs = sorted(rs, key=lambda r: r["episode"])
        k = np.array([r["episode"] for r in rs])
        line, = ax.plot(k, [r["regret_mean"] for r in rs], marker="o", ms=3, lw=1.5,
                        label=label)
        ax.fill_between(k, [r["regret_lo"] for r in rs], [r["regret_hi"] for r in rs],
                        color=line.get_color(), alpha=0.15, lw=0)
    ax.axhline(context["centre"], color="0.4", ls=":", lw=1.2, label=CENTRE)
    ax.set_yscale("log")
    ax.set_xlabel("training episode k (5 steps each)")
    ax.set_ylabel("exact regret per episode, V*_1 - V^pi_1")
    ax.set_title(f"The RL test bed as a deep task (pl-rotated, instance 0, Bernoulli rewards): "
                 f"{context['seeds']} seeds, K = {context['K']:,} episodes\ndeep agents: their "
                 f"deterministic policy; Alg. 3: its committed policy, mean of the last {WINDOW} "
                 f"episodes; bands: 95% bootstrap CIs over seeds", fontsize=8.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8)
    fig.tight_layout()
    paths = save(fig, out, "testbed_deep")
    plt.close(fig)
    return paths


def summary(path, episodes: list[int]) -> list[str]:
    """Markdown rows: per evaluation episode of ``episodes``, each curve's exact regret, mean
    [95% CI] over seeds, read from a regret CSV this module wrote (``doc_tables``'
    ``exact-regret`` kind)."""
    with open(path, newline="") as f:
        table = list(csv.DictReader(f))
    curves = list(dict.fromkeys(r["curve"] for r in table))
    deep = sorted(c for c in curves if not c.startswith("Alg. 3"))
    order = deep + [c for c in curves if c.startswith("Alg. 3")]
    cell = {(r["curve"], int(r["episode"])): r for r in table}
    rows = ["| episode | " + " | ".join(order) + " |", "|---|" + "---|" * len(order)]
    for e in episodes:
        missing = [c for c in order if (c, e) not in cell]
        if missing:
            raise ValueError(f"{path} has no episode {e} for {missing[0]!r}")
        rows.append(f"| {e} | " + " | ".join(
            "{:.3f} [{:.3f}, {:.3f}]".format(*(float(cell[(c, e)][k]) for k in
                                              ("regret_mean", "regret_lo", "regret_hi")))
            for c in order) + " |")
    return rows


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m paper_figures.testbed_deep",
                                     description=__doc__.split("\n\n")[0])
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--evaluations", default="docs/results/testbed_deep.csv",
                        help="the evaluations as exported (default: the committed ones)")
    source.add_argument("--store", default=None, help="or read them from this store")
    parser.add_argument("--sweep", default=SWEEP)
    parser.add_argument("--csv", default="docs/results/testbed_deep_regret.csv")
    parser.add_argument("--out", default="docs/figures")
    parser.set_defaults(run=_run)
    return parser


def _run(args, extra) -> int:
    refuse_extra(extra)
    source, flag = (args.store, "--store") if args.store else (args.evaluations, "--evaluations")
    if not Path(source).is_file():
        raise InputError(f"{flag}: no such file {source} (train the runs with lmclsvi "
                         f"train-sweep {SWEEP} --store S)")
    table, context = rows(source, args.sweep)
    with open(args.csv, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    for path in figure(table, context, Path(args.out)):
        print(path)
    last = max(r["episode"] for r in table)
    print(f"V*_1 = {context['v_star']:.4f}; always-centre regret per episode "
          f"{context['centre']:.4f}; at episode {last}:")
    for r in sorted((r for r in table if r["episode"] == last), key=lambda r: r["regret_mean"]):
        print(f"  {r['curve']:<34} {r['regret_mean']:.4f} [{r['regret_lo']:.4f}, "
              f"{r['regret_hi']:.4f}] ({r['seeds']} seeds)")
    return 0


def main(argv=None) -> int:
    return run_program(_parser, argv)


if __name__ == "__main__":
    sys.exit(main())

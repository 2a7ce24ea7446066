"""Algorithm 3 speed: flat cost in k, exact-law vs chain, seeds that batch, compiles.

    .venv/bin/python benchmarks/algorithm3_speed.py [--quick] [--skip-long]

pl-bump S=20, d=8, m=2, H=10 (docs/benchmarks.md's size), one process; every number in a row is measured
in this run. "ms/episode" is wall time per episode of a run's chunks of 100 episodes, leaving
out the first chunk (its compilation): "early" is the median of chunks 2-4, "late" the median
of the last three. CPU time (the process's, all threads) is printed beside wall time where the
two can differ: on a shared machine wall time also measures the other users' load.

1. the default config (``AgentConfig()``: exact-law sampler, eta_k and J_k by the paper's rule,
   t* = 50), 1 and 16 seeds, K = 1000 and 8000; theory mode, 1 seed, K = 1000;
2. exact-law vs chain sampler at fixed J = 20, 200, 2000 (t* = 20);
3. 16 vmapped seeds over 1 seed, default config and J = 20, t* = 20 (both samplers);
4. the first and second ``lmclsvi.run`` call with the same shapes (another instance, other
   beta / epsilon / J / t*) in one process, and a second process with a warm persistent cache.
5. naive full-history recomputation vs sufficient statistics (K = 2000).
The sweep before/after row is ``benchmarks/sweep_speed.py``.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import harness
import lmclsvi
import synthetic_mdps as sm

SIZE = dict(n_states=20, feature_dim=8, action_dim=2, horizon=10)
SECTIONS = ("flat", "samplers", "seeds", "compile", "naive")


def emit(run: harness.Run, what: str, measured: str, goal: str, **numbers) -> None:
    """One row of the table: printed as markdown and kept (with its numbers) for the JSON."""
    run.row("rows", what=what, measured=measured, goal=goal, numbers=numbers)
    print(f"| {what} | {measured} | {goal} |", flush=True)


def mdp(seed=0):
    return sm.make("pl-bump", seed=seed, **SIZE)


def ms(res, which):
    per = [1e3 * s / n for _, n, s in res.chunk_seconds[1:]]
    if not per:
        return float("nan")
    return statistics.median(per[:3] if which == "early" else per[-3:])


def timed(cfg, K, seeds, instance=0):
    cpu = time.process_time()
    res = lmclsvi.run(mdp(instance), cfg, K, seeds=list(range(seeds)), progress=False)
    return res, time.process_time() - cpu


def steady(res, cpu):
    """(wall, cpu) ms/episode after the first chunk; cpu pro rata over the steady chunks."""
    chunks = res.chunk_seconds[1:]
    wall = sum(c[2] for c in chunks)
    n = sum(c[1] for c in chunks)
    total_wall = sum(c[2] for c in res.chunk_seconds)
    return 1e3 * wall / n, 1e3 * cpu * (wall / total_wall) / n


FIRST_SECOND = r"""
import json, time, lmclsvi, synthetic_mdps as sm
size = dict(n_states=20, feature_dim=8, action_dim=2, horizon=10)
out = []
for seed, cfg in ((0, lmclsvi.AgentConfig()),
                  (1, lmclsvi.AgentConfig(inverse_temperature=30.0, epsilon=0.3, lmc_steps=7,
                                          ascent_steps=20))):
    m = sm.make("pl-bump", seed=seed, **size)
    t = time.perf_counter()
    lmclsvi.run(m, cfg, 200, seeds=[0], progress=False)
    out.append(time.perf_counter() - t)
print(json.dumps(out))
"""


def first_second(cache: str) -> list[float]:
    env = dict(os.environ, LMCLSVI_JAX_CACHE=cache)
    out = subprocess.run([sys.executable, "-c", FIRST_SECOND], env=env, check=True,
                         capture_output=True, text=True).stdout
    return [float(x) for x in out.strip().splitlines()[-1].strip("[]").split(",")]


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--quick", action="store_true",
                        help="K / 10 everywhere, at least 300 (a smoke run)")
    parser.add_argument("--skip-long", action="store_true", help="leave out K = 8000")
    parser.add_argument("--only", choices=SECTIONS, nargs="+", default=SECTIONS,
                        help="run only these sections (default: all)")
    args = parser.parse_args()
    with harness.Run("algorithm3_speed", args) as run:
        sections(args, run)


def sections(args, run: harness.Run) -> None:
    scale = 10 if args.quick else 1

    def kq(K):
        return max(300, K // scale) if args.quick else K
    default = lmclsvi.AgentConfig()

    print("| what | measured | goal |\n|---|---|---|")
    for K in (1000, 8000) if "flat" in args.only else ():
        if K == 8000 and args.skip_long:
            continue
        for n in (1, 16):
            res, _ = timed(default, kq(K), n)
            e, late = ms(res, "early"), ms(res, "late")
            J = res.diagnostics["lmc_steps"]
            emit(run, f"default config, {n} seed{'s' * (n > 1)}, K={kq(K)}",
                 f"{e:.2f} ms/episode early, {late:.2f} late ({late / e:.2f}x; J_k "
                 f"{int(J[:, 0].max())} -> {int(J[:, -1].max())})",
                 f"late <= 1.5x early{', <= 2 ms/episode' if n == 1 else ''}",
                 seeds=n, K=kq(K), early_ms=e, late_ms=late)
    if "flat" in args.only:
        theory_row(run, kq)
    if "samplers" in args.only:
        sampler_rows(run, kq)
    if "seeds" in args.only:
        seed_rows(run, kq, default)
    if "compile" in args.only:
        compile_rows(run)
    if "naive" in args.only:
        naive_rows(run, kq)


def theory_row(run: harness.Run, kq) -> None:
    res, _ = timed(lmclsvi.AgentConfig(mode="theory"), kq(1000), 1)
    e, late = ms(res, "early"), ms(res, "late")
    J = res.diagnostics["lmc_steps"]
    emit(run, f"theory mode, 1 seed, K={kq(1000)}",
         f"{e:.2f} ms/episode early, {late:.2f} late ({late / e:.2f}x; J_k up to {int(J.max())})",
         "flat, same as tuned", K=kq(1000), early_ms=e, late_ms=late)


def sampler_rows(run: harness.Run, kq) -> None:
    for J in (20, 200, 2000):
        row = {}
        for sampler in ("exact-law", "chain"):
            cfg = lmclsvi.AgentConfig(lmc_steps=J, ascent_steps=20, lmc_sampler=sampler)
            res, cpu = timed(cfg, kq(300) if J < 2000 else kq(200), 1)
            row[sampler] = steady(res, cpu)[0]
        emit(run, f"J={J}, t*=20, 1 seed: exact-law vs chain",
             f"{row['exact-law']:.2f} vs {row['chain']:.2f} ms/episode "
             f"({row['chain'] / row['exact-law']:.1f}x)", "exact-law flat in J",
             J=J, exact_law_ms=row["exact-law"], chain_ms=row["chain"])


def seed_rows(run: harness.Run, kq, default) -> None:
    for name, cfg in (("default config", default),
                      ("J=20, t*=20, exact-law", lmclsvi.AgentConfig(lmc_steps=20, ascent_steps=20)),
                      ("J=20, t*=20, chain", lmclsvi.AgentConfig(lmc_steps=20, ascent_steps=20,
                                                                 lmc_sampler="chain"))):
        one = steady(*timed(cfg, kq(500), 1))
        many = steady(*timed(cfg, kq(500), 16))
        emit(run, f"16 seeds / 1 seed, {name}",
             f"wall {many[0]:.2f} / {one[0]:.2f} ms/episode = {many[0] / one[0]:.1f}x; CPU "
             f"{many[1]:.2f} / {one[1]:.2f} = {many[1] / one[1]:.1f}x", "<= 4x",
             wall_ms=[many[0], one[0]], cpu_ms=[many[1], one[1]])


def compile_rows(run: harness.Run) -> None:
    off = first_second("off")
    with tempfile.TemporaryDirectory() as cache:
        cold = first_second(cache)
        warm = first_second(cache)
    emit(run, "first vs second `run` call, same shapes, K=200 (one process, no persistent "
         "cache)", f"{off[0]:.2f} s vs {off[1]:.2f} s ({100 * off[1] / off[0]:.0f}%)",
         "second <= 10% of first", first_s=off[0], second_s=off[1])
    emit(run, "first `run` call of a process, cold vs warm persistent cache",
         f"{cold[0]:.2f} s vs {warm[0]:.2f} s ({100 * warm[0] / cold[0]:.0f}%)",
         "a second process compiles nothing", cold_s=cold[0], warm_s=warm[0])


def naive_rows(run: harness.Run, kq) -> None:
    K = kq(2000)
    for sampler in ("chain", "exact-law"):
        cfg = lmclsvi.AgentConfig(lmc_steps=20, ascent_steps=1, lmc_sampler=sampler)
        fast = lmclsvi.run(mdp(), cfg, K, seeds=[0], progress=False)
        naive = lmclsvi.run(mdp(), cfg, K, seeds=[0], progress=False, naive_reference=True)
        same = np.allclose(fast.regret, naive.regret, rtol=0, atol=1e-8)
        speedup = steady(naive, 0)[0] / steady(fast, 0)[0]
        emit(run, f"sufficient statistics vs naive full-history recomputation, K={K}, J=20, "
             f"t*=1, {sampler}", f"{speedup:.1f}x faster, regrets agree: {same}",
             "(>= 50x with the chain before)", speedup=speedup, regrets_agree=bool(same))


if __name__ == "__main__":
    main()

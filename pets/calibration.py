"""Calibration of the exploration study without learning: each arm's exploration process alone,
and how often it reaches MountainCarContinuous's flag, per engine power.

An arm's process is its acting rule (``pets.agents.DEEP_AGENTS``, the same function the training
loop calls) around its **untrained** networks: the policy, the main critic and, for PETS-SAC,
the Langevin chains as ``init`` makes them from one seed, never updated. So an episode here is
what a seed's first episodes after the random warm-up look like, before any reward has been
learned from (SAC's own exploration: its untrained Gaussian; the ε arms: that plus their ε
actions; SAC + OU: that plus the OU noise; PETS-SAC: Thompson actions under untrained chains).
Each (arm, power, seed) is one 999-step episode from the seed's own initial networks and
start state; the per-episode flag (``pets.outcomes``: return > 0) is what the calibration
counts. A task on which no arm reaches the flag, or every arm always does, cannot separate
them; this measures which powers can.

    python -m pets.calibration --out docs/results/exploration_calibration.csv [--seeds 10]
    python -m paper_figures.exploration_calibration     # the figure, from that CSV

(``make calibration`` runs both.) ``ARMS`` is the study's arm list (``pets.sweep_presets``'s
``exploration-power`` preset is written from it), so the calibration and the study cannot
drift apart.
"""
from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import jax
import numpy as np

from lab.validation import ConfigError

from .agents import ActInputs
from .config import make_config
from .envs import Env, seed_int
from .explore import ExploreState
from .langevin import LangevinCritics
from .precision import float32_mode
from .thompson import ThompsonActor, epsilon_at

__all__ = ["ARMS", "ENV", "POWERS", "SHARED", "episode", "calibrate", "main"]

ENV = "MountainCarContinuous-v0"
# Settings every arm shares: SAC's defaults with 64x64 networks (the exploration study's).
SHARED = dict(env=ENV, hidden=(64, 64))
# (label, the arm's own fields). ε = 0.4 and 10 chains are the paper's PETS-SAC values for
# Hopper / Ant (Table 3; n blank there, so the default 10); ε = 0.8 is the one variant at the
# calibration level. DBAS at M = 200, 5 iterations as in the earlier exploration study.
ARMS: tuple[tuple[str, dict], ...] = (
    ("SAC", dict(agent="sac")),
    ("SAC + OU (0.15, 0.3)", dict(agent="sac-ou", ou_theta=0.15, ou_sigma=0.3)),
    ("eps-uniform 0.4", dict(agent="eps-sac", epsilon=0.4)),
    ("eps-uniform 0.8", dict(agent="eps-sac", epsilon=0.8)),
    ("held eps-uniform 0.4, k 20", dict(agent="eps-sac-hold", epsilon=0.4, hold=20)),
    ("PETS-SAC (Adam)", dict(agent="pets-sac", epsilon=0.4, action_search="adam")),
    ("PETS-SAC (DBAS)", dict(agent="pets-sac", epsilon=0.4, action_search="dbas",
                             dbas_samples=200, dbas_iterations=5)),
    ("PETS-SAC, 1 chain / episode (not the paper's)", dict(agent="pets-sac-episode",
                                                           epsilon=0.4)),
)
POWERS = (0.0008, 0.0010, 0.0015, 0.0022)
COLUMNS = ("arm", "agent", "power", "seed", "flag", "episode_return", "steps", "eps_actions")


def _parts(cfg, env: Env):
    """The arm's static objects: its learner, and the critics and Thompson actor if it has
    chains (built as ``pets.train`` builds them)."""
    base = cfg.kind.learner(cfg, env.obs_dim, env.act_dim)
    if not cfg.kind.chains:
        return base, None, None
    critics = LangevinCritics(cfg.langevin, base)
    return base, critics, ThompsonActor(cfg.thompson, base, critics)


def episode(cfg, seed: int, parts=None) -> dict:
    """One episode of ``cfg``'s acting rule around its untrained networks of ``seed``.

    Randomness: the seed's SeedSequence children give the env's start, the networks' keys and
    the acting key, and the coin generator (the rule's own draws), as in ``pets.train``.
    """
    env_seq, np_seq, jax_seq = np.random.SeedSequence(seed).spawn(3)
    env = Env(cfg.env, env_seq, power=cfg.power)
    base, critics, actor = parts or _parts(cfg, env)
    key = jax.random.PRNGKey(seed_int(jax_seq))
    key, k_sac, k_ens = jax.random.split(key, 3)
    learner_state = base.init(k_sac)
    ens_state = critics.init(k_ens) if critics is not None else None
    coin = np.random.default_rng(np_seq)
    explore = ExploreState.fresh(env.act_dim)
    obs, total, steps, n_eps, done, term = env.reset(), 0.0, 0, 0, False, False
    while not done:
        key, k = jax.random.split(key)
        action, explored = cfg.kind.act(k, ActInputs(
            base, actor, learner_state, ens_state, None, obs, coin,
            epsilon_at(cfg.thompson, steps), env.act_dim, cfg, explore))
        obs, r, term, trunc = env.step(np.asarray(action))
        total, steps, n_eps = total + r, steps + 1, n_eps + bool(explored)
        done = term or trunc
    env.close()
    return dict(flag=int(total > 0), episode_return=total, steps=steps, eps_actions=n_eps)


def calibrate(seeds: int, powers=POWERS, arms=ARMS, progress=True):
    """Rows (``COLUMNS``) of every arm x power x seed 0..seeds-1."""
    rows = []
    with float32_mode():
        for label, fields in arms:
            env = Env(ENV, 0)
            parts = _parts(make_config(**SHARED, **fields), env)  # the power changes no network
            env.close()
            for power in powers:
                cfg = make_config(**{**SHARED, **fields, "power": power, "progress": False})
                t0 = time.perf_counter()
                for seed in range(seeds):
                    rows.append(dict(arm=label, agent=cfg.agent, power=power, seed=seed,
                                     **episode(cfg, seed, parts)))
                if progress:
                    got = [r["flag"] for r in rows[-seeds:]]
                    print(f"{label:48s} power {power:.4f}: {sum(got):2d}/{seeds} flags "
                          f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pets.calibration",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/results/exploration_calibration.csv")
    parser.add_argument("--seeds", type=int, default=10,
                        help="episodes (seeds 0..n-1) per arm and power (default 10)")
    parser.add_argument("--powers", default=",".join(map(str, POWERS)),
                        help="comma-separated engine powers")
    args = parser.parse_args(argv)
    try:
        powers = tuple(float(p) for p in args.powers.split(","))
        if args.seeds < 1:
            raise ValueError
        for p in powers:
            make_config(**SHARED, power=p)
    except (ValueError, ConfigError) as err:  # one line, exit 2, before any episode
        msg = str(err) or f"--seeds must be an integer >= 1, got {args.seeds}"
        print("error: " + " ".join(msg.split()), file=sys.stderr)
        return 2
    rows = calibrate(args.seeds, powers)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as f:
        f.write(f"# exploration calibration: no learning; each arm's acting rule around its "
                f"untrained networks; one {ENV} episode (999 steps max) per arm x power x seed; "
                f"seeds 0-{args.seeds - 1}; flag = episode return > 0\n")
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out} ({len(rows)} episodes)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

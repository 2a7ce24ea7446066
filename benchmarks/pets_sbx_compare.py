"""SAC gradient updates per second: pets.sac against sbx's SAC, same sizes, same machine.

Both sides: 256x256 MLPs (actor and twin critic), batch 256, Hopper-v5 sizes (obs 11,
act 3), auto-α, a replay buffer of 20k random transitions, G gradient steps per call
(``sbx``: ``model.train(gradient_steps=G)``, its own jit over G steps; ours: one
``SAC.update`` over (G, B) minibatches), minibatch sampling included on both sides. The two
run one after the other in separate processes (sbx lives in its own venv: it pins other
JAX / torch versions), alternating, and each number is the median of the rounds.

    python3 -m venv /tmp/venv-sbx
    /tmp/venv-sbx/bin/pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
    /tmp/venv-sbx/bin/pip install sbx-rl==0.28.0
    .venv/bin/python benchmarks/pets_sbx_compare.py --sbx-python /tmp/venv-sbx/bin/python
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np

import harness

OBS, ACT, BATCH, FILL = 11, 3, 256, 20_000

_SBX_SNIPPET = r"""
import json, sys, time
import numpy as np, gymnasium as gym
from sbx import SAC
G, seconds = int(sys.argv[1]), float(sys.argv[2])
class Dummy(gym.Env):
    observation_space = gym.spaces.Box(-np.inf, np.inf, (%(obs)d,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (%(act)d,), np.float32)
    def reset(self, seed=None, options=None):
        return np.zeros(%(obs)d, np.float32), {}
    def step(self, a):
        return np.zeros(%(obs)d, np.float32), 0.0, False, False, {}
model = SAC("MlpPolicy", Dummy(), batch_size=%(batch)d, learning_starts=0, buffer_size=%(fill)d,
            policy_kwargs=dict(net_arch=[256, 256]), verbose=0, seed=0)
from stable_baselines3.common.logger import configure
model.set_logger(configure(None, []))  # train() logs; learn() would set this up
rng = np.random.default_rng(0)
for _ in range(%(fill)d):
    model.replay_buffer.add(rng.normal(size=(1, %(obs)d)), rng.normal(size=(1, %(obs)d)),
                            rng.uniform(-1, 1, (1, %(act)d)), np.array([rng.normal()]),
                            np.array([False]), [{}])
model.train(gradient_steps=G, batch_size=%(batch)d)  # compile
n, t0 = 0, time.perf_counter()
while time.perf_counter() - t0 < seconds:
    model.train(gradient_steps=G, batch_size=%(batch)d)
    n += G
import jax; jax.block_until_ready(model.policy.actor_state.params)
print(json.dumps({"updates_per_s": n / (time.perf_counter() - t0)}))
""" % dict(obs=OBS, act=ACT, batch=BATCH, fill=FILL)


def ours(g: int, seconds: float) -> float:
    import jax

    from pets.replay import ReplayBuffer
    from pets.sac import SAC, SACConfig

    sac = SAC(SACConfig(gradient_steps=g, batch_size=BATCH), OBS, ACT)
    state = sac.init(jax.random.PRNGKey(0))
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(FILL, OBS, ACT)
    for _ in range(FILL):
        buf.add(rng.normal(size=OBS), rng.uniform(-1, 1, ACT), rng.normal(),
                rng.normal(size=OBS), False)
    state, _ = sac.update_donated(state, buf.sample(rng, g, BATCH))
    jax.block_until_ready(state)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        state, _ = sac.update_donated(state, buf.sample(rng, g, BATCH))
        n += g
    jax.block_until_ready(state)
    return n / (time.perf_counter() - t0)


def main():
    p = harness.parser(__doc__)
    p.add_argument("--sbx-python", default="/tmp/venv-sbx/bin/python")
    p.add_argument("--seconds", type=float, default=8.0)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--worker", choices=["ours"], help=argparse.SUPPRESS)
    p.add_argument("--g", type=int, default=1, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.worker == "ours":
        print(json.dumps({"updates_per_s": ours(a.g, a.seconds)}))
        return
    with harness.Run("pets_sbx_compare", a) as run:
        compare(a, run)


def compare(a, run: harness.Run) -> None:
    print(f"SAC updates/s, 256x256, batch {BATCH}, obs {OBS}, act {ACT}; "
          f"median of {a.rounds} alternating rounds of {a.seconds:.0f} s")
    for g in (1, 20):
        res = {"pets.sac": [], "sbx": []}
        for _ in range(a.rounds):
            for name, cmd in (("pets.sac", [sys.executable, __file__, "--no-json", "--worker", "ours",
                                            "--g", str(g), "--seconds", str(a.seconds)]),
                              ("sbx", [a.sbx_python, "-c", _SBX_SNIPPET, str(g),
                                       str(a.seconds)])):
                out = subprocess.run(cmd, capture_output=True, text=True, check=True)
                res[name].append(json.loads(out.stdout.strip().splitlines()[-1])
                                 ["updates_per_s"])
        run.row("updates", gradient_steps=g, **{f"{k.replace('.', '_')}_per_s": float(np.median(v))
                                                for k, v in res.items()},
                rounds={k: v for k, v in res.items()})
        line = ", ".join(f"{k} {np.median(v):6.1f} ({' '.join(f'{x:.0f}' for x in v)})"
                         for k, v in res.items())
        print(f"G={g:2d}: {line}")


if __name__ == "__main__":
    main()

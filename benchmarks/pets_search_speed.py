"""PETS-SAC's Thompson action: the search given only the parameters it reads, against the
search given the whole learner and ensemble states, in the same run, with the actions compared
bit for bit.

``ThompsonActor.act`` now calls its jitted program with the policy's parameters (and the main
critic's for ``select="critic"``) and the chains' parameters alone; before, it passed the whole
``TrainState`` and ``LangevinState`` (optimiser moments of the critic, the actor, α and all n
chains), which the program never reads but every call flattened, hashed and checked. The
"current" column calls ``jax.jit(actor._act)`` on the whole states: the program as it was.

A profile of one PETS-SAC step at the exploration study's sizes (64x64, MountainCar, 10
chains) is printed too: the Thompson action, the SAC update and the chains' update per call,
so the share of the step the search takes is measured, not guessed. Calls alternate (current,
new) so that a change of machine load hits both alike; medians over ``--calls`` calls.

    .venv/bin/python benchmarks/pets_search_speed.py [--calls 300]
"""
import time

import jax
import numpy as np

import harness
from pets.langevin import LangevinConfig, LangevinCritics
from pets.precision import jit
from pets.replay import ReplayBuffer
from pets.sac import SAC, SACConfig
from pets.thompson import ThompsonActor, ThompsonConfig

SETTINGS = [
    ("adam 10x40, 64x64, MountainCar (exploration study)", (64, 64), 2, 1,
     dict(action_search="adam")),
    ("dbas M=200 5 it, 64x64, MountainCar (exploration study)", (64, 64), 2, 1,
     dict(action_search="dbas", dbas_samples=200, dbas_iterations=5)),
    ("adam 10x40, 256x256, Hopper sizes (paper)", (256, 256), 11, 3,
     dict(action_search="adam")),
]


def _median_ms(times) -> float:
    return 1e3 * float(np.median(times))


def compare(name, hidden, obs_dim, act_dim, kw, calls, run) -> None:
    sac = SAC(SACConfig(hidden=hidden), obs_dim, act_dim)
    critics = LangevinCritics(LangevinConfig(n_chains=10), sac)
    s, e = sac.init(jax.random.PRNGKey(0)), critics.init(jax.random.PRNGKey(1))
    actor = ThompsonActor(ThompsonConfig(**kw), sac, critics)
    current = jit(actor._act)           # the whole states, as the search was called before
    obs = np.random.default_rng(0).normal(size=obs_dim).astype(np.float32)
    old = lambda k: np.asarray(current(k, s, e, obs)[0])   # noqa: E731
    new = lambda k: np.asarray(actor.act(k, s, e, obs)[0])  # noqa: E731
    old(jax.random.PRNGKey(0)), new(jax.random.PRNGKey(0))  # compile both
    t_old, t_new, identical = [], [], True
    for i in range(calls):
        k = jax.random.PRNGKey(i)
        t0 = time.perf_counter()
        a = old(k)
        t1 = time.perf_counter()
        b = new(k)
        t2 = time.perf_counter()
        t_old.append(t1 - t0)
        t_new.append(t2 - t1)
        identical &= bool(np.array_equal(a, b))
    ratio = float(np.median(t_old) / np.median(t_new))
    run.row("search", setting=name, current_ms=_median_ms(t_old), new_ms=_median_ms(t_new),
            speedup=ratio, identical=identical, calls=calls)
    print(f"{name:58s} current {_median_ms(t_old):6.2f} ms  new {_median_ms(t_new):6.2f} ms  "
          f"x{ratio:.2f}  bit-identical: {identical}")


def profile_step(calls: int, run) -> None:
    """One PETS-SAC environment step's programs at the exploration study's sizes."""
    sac = SAC(SACConfig(hidden=(64, 64)), 2, 1)
    critics = LangevinCritics(LangevinConfig(n_chains=10), sac)
    s, e = sac.init(jax.random.PRNGKey(0)), critics.init(jax.random.PRNGKey(1))
    actor = ThompsonActor(ThompsonConfig(), sac, critics)
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(5000, 2, 1)
    for _ in range(5000):
        buf.add(rng.normal(size=2), rng.uniform(-1, 1, 1), rng.normal(), rng.normal(size=2),
                False)
    obs = np.zeros(2, np.float32)
    parts = {
        "Thompson action (new)": lambda i: np.asarray(actor.act(jax.random.PRNGKey(i), s, e,
                                                                obs)[0]),
        "policy sample": lambda i: np.asarray(sac.sample_action(s.actor_params, obs,
                                                                jax.random.PRNGKey(i))),
        "SAC update (G=1)": lambda i: jax.block_until_ready(
            sac.update(s, buf.sample(rng, 1, 256))[0]),
        "chains' update (10 chains)": lambda i: jax.block_until_ready(
            critics.update(e, s, jax.tree.map(lambda x: x.reshape((1, 10) + x.shape[1:]),
                                              buf.sample(rng, 10, 256)))[0]),
    }
    for name, f in parts.items():
        f(0)
        times = []
        for i in range(calls):
            t0 = time.perf_counter()
            f(i)
            times.append(time.perf_counter() - t0)
        run.row("step", part=name, median_ms=_median_ms(times))
        print(f"  {name:30s} {_median_ms(times):6.2f} ms")


def main():
    parser = harness.parser(__doc__)
    parser.add_argument("--calls", type=int, default=300)
    args = parser.parse_args()
    with harness.Run("pets_search_speed", args) as run:
        print(f"device: {jax.devices()[0]}")
        for name, hidden, obs_dim, act_dim, kw in SETTINGS:
            compare(name, hidden, obs_dim, act_dim, kw, args.calls, run)
        print("one PETS-SAC step at the exploration study's sizes, per call:")
        profile_step(min(args.calls, 200), run)


if __name__ == "__main__":
    main()

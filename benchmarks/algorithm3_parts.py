"""Where 16 vmapped seeds spend their time: Algorithm 3's sub-programs at 1 and 16 seeds.

    .venv/bin/python benchmarks/algorithm3_parts.py [--ascent-steps 50] [--reps 200]

pl-bump S=20, d=8, m=2, H=10 (the size of the speed table in docs/benchmarks.md). Each sub-program of one episode is jitted
alone and vmapped over 1 or 16 seeds; the number is its CPU time (best of 7 batches of
``--reps / 4`` calls, so the other users of a shared machine count less than in wall time):

* ascent: the greedy action search of Alg. 3 lines 11-14 (projected gradient ascent, s = 1/L,
  ``--ascent-steps`` iterations from the box centre), for H steps;
* eigh: H eigendecompositions of a d x d Gram matrix (what the exact-law sampler needs);
* exact-law: H exact-law LMC draws (``lmc.exact_run``, J = 20), eigh included;
* policy values and rollout: the exact value of the played policy and one episode;
* ascent, closed form: the same ascent with pl-bump's gradient written by hand
  (``grad Q = -kappa s M (a - c)``, module docstring of ``synthetic_mdps.families.pl_bump``) in
  an actions-last layout, (m, S) per seed, instead of autodiff through the features: not what
  the agents run, but a bound on what restructuring the ascent could save (it gives the
  autodiff ascent's actions bit for bit at this size; the script checks);
* exp alone: a fused loop of as many iterations as the ascent doing one float64 ``exp`` (and
  a multiply-add) per state and seed: the floor of the ascent's arithmetic, to compare the
  ascent's per-iteration cost with.

The ratio column is 16 seeds over 1; the goal is <= 4 for a whole episode.
"""

from __future__ import annotations

import time

import numpy as np

import harness
import synthetic_mdps as sm
from lmclsvi import lmc
from lmclsvi.action_search import ActionSearchConfig, greedy_actions, project
from lmclsvi.jax64 import jax, jnp
from lmclsvi.linear_env import LinearEnv

SIZE = dict(n_states=20, feature_dim=8, action_dim=2, horizon=10)


def cpu_us(fn, *args, reps: int) -> float:
    """Best-of-7 CPU microseconds per call of ``jax.jit(fn)(*args)`` after one compile."""
    fn = jax.jit(fn)
    jax.block_until_ready(fn(*args))
    per_batch = max(1, reps // 4)
    best = float("inf")
    for _ in range(7):
        start = time.process_time()
        for _ in range(per_batch):
            out = fn(*args)
        jax.block_until_ready(out)
        best = min(best, (time.process_time() - start) / per_batch)
    return 1e6 * best


def parts(n_seeds: int, ascent_steps: int, reps: int) -> dict[str, float]:
    mdp = sm.make("pl-bump", seed=0, **SIZE)
    env = LinearEnv(mdp)
    S, H, d, m = SIZE["n_states"], SIZE["horizon"], SIZE["feature_dim"], SIZE["action_dim"]
    rng = np.random.default_rng(0)
    w = jnp.asarray(rng.standard_normal((n_seeds, d)))
    starts = jnp.zeros((n_seeds, S, 1, m))
    gram = jnp.asarray(np.stack([3 * np.eye(d) + 0.1 * np.ones((d, d))] * n_seeds))
    b = jnp.asarray(rng.standard_normal((n_seeds, d)))
    keys = jax.random.split(jax.random.key(0), n_seeds)
    policy = jnp.zeros((n_seeds, H, S, m))
    search = ActionSearchConfig(num_steps=ascent_steps)

    def ascent(w, starts):
        lipschitz = jnp.maximum(env.lipschitz(w), 1e-10)
        return greedy_actions(lambda x, a: env.features(x, a) @ w, starts, search,
                              lipschitz=lipschitz)

    def exact_law(key, w, gram, b):
        state, _ = lmc.exact_run(key, lmc.init(w), lmc.quadratic_loss(gram, b), 0.01, 10.0, 20)
        return state.position

    def exp_alone(x):
        return jax.lax.fori_loop(0, ascent_steps, lambda _, y: jnp.exp(-y) * 0.5 + x, x)

    fm = mdp.feature_map
    p, q, centre, M = (jnp.asarray(x) for x in (fm.p, fm.q, fm.centre, fm.M))

    def ascent_closed_form(w, starts):
        step = 1.0 / jnp.maximum(env.lipschitz(w), 1e-10)                # (S,)
        kappa = (q - p) @ w                                             # (S,)
        c, Mt = centre.T, jnp.transpose(M, (1, 2, 0))                   # (m, S), (m, m, S)

        def body(_, a):                                                 # a: (m, S), m = 2
            d0, d1 = a[0] - c[0], a[1] - c[1]
            Md0, Md1 = d0 * Mt[0, 0] + d1 * Mt[1, 0], d0 * Mt[0, 1] + d1 * Mt[1, 1]
            k = kappa * jnp.exp(-0.5 * (Md0 * d0 + Md1 * d1)) * step
            return project(jnp.stack([a[0] - k * Md0, a[1] - k * Md1]))

        return jax.lax.fori_loop(0, ascent_steps, body, project(starts[:, 0, :]).T).T

    same = np.array_equal(jax.jit(jax.vmap(ascent))(w, starts)[0],
                          jax.jit(jax.vmap(ascent_closed_form))(w, starts))
    u = jnp.linspace(0.1, 2.0, n_seeds * S)
    return {
        "ascent (H steps)": H * cpu_us(jax.vmap(ascent), w, starts, reps=reps),
        f"ascent, closed form (H){'' if same else ' [other bits]'}":
            H * cpu_us(jax.vmap(ascent_closed_form), w, starts, reps=reps),
        "eigh (H)": H * cpu_us(jax.vmap(jnp.linalg.eigh), gram, reps=reps),
        "exact-law draw (H)": H * cpu_us(jax.vmap(exact_law), keys, w, gram, b, reps=reps),
        "policy values": cpu_us(jax.vmap(env.policy_values), policy, reps=reps),
        "rollout": cpu_us(jax.vmap(env.rollout), keys, policy, reps=reps),
        "exp alone (H x ascent steps)": H * cpu_us(exp_alone, u, reps=reps),
    }


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--ascent-steps", type=int, default=50, help="t* (default 50)")
    parser.add_argument("--reps", type=int, default=200)
    args = parser.parse_args()
    with harness.Run("algorithm3_parts", args) as run:
        compare(args, run)


def compare(args, run: harness.Run) -> None:
    one, many = (parts(n, args.ascent_steps, args.reps) for n in (1, 16))
    if one.keys() != many.keys():      # "[other bits]" at one seed count only
        many = dict(zip(one, many.values()))
    print(f"pl-bump S=20 d=8 m=2 H=10, t* = {args.ascent_steps}; CPU microseconds per episode")
    print(f"{'part':32s} {'1 seed':>10s} {'16 seeds':>10s} {'ratio':>7s}")
    for name in one:
        run.row("parts", part=name, one_seed_us=one[name], sixteen_seeds_us=many[name],
                ratio=many[name] / one[name])
        print(f"{name:32s} {one[name]:10.1f} {many[name]:10.1f} {many[name] / one[name]:7.1f}")
    steps = SIZE["horizon"] * args.ascent_steps
    print(f"ascent per iteration: {one['ascent (H steps)'] / steps:.2f} us (1 seed), "
          f"{many['ascent (H steps)'] / steps:.2f} us (16 seeds: 320 actions), of which one "
          f"float64 exp per action alone takes {many['exp alone (H x ascent steps)'] / steps:.2f}")


if __name__ == "__main__":
    main()

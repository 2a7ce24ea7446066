"""``run(mdp, cfg, n_episodes, seeds)``: every seed in one compiled program, exact regret.

The episodes of all seeds run as ``jit(vmap(scan(episode)))`` over PRNG keys made from the
seeds (``jax.random.key(seed)``, episode k folding in k), in chunks so a progress bar can
move; the chunking is fixed by K alone, so the same seeds give the same result bit for bit.

One compilation per sweep: the MDP's arrays (``LinearEnv.arrays``) and the agent's numbers
(``backward_pass.Constants``: lambda, beta, eta, J, t*, epsilon, ...) are arguments of the compiled
program, not constants baked into it, and the programs are kept (``_PROGRAMS``) for the life of
the process, keyed by what they do depend on: the MDP's structure (family, sizes), the config's
``program_config()`` (agent, sampler, chains, ascent method), whether policies are recorded,
and the chunk length. So a second call with the same shapes (another instance, other
beta / epsilon / J / t*) compiles nothing; across processes, JAX's persistent compilation cache
(``jax64``) does the same. A cached program gives what a fresh process computes, bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import OrderedDict
from typing import Callable, NamedTuple, Sequence

import numpy as np
from tqdm.auto import tqdm

from .jax64 import jax, jnp

from synthetic_mdps import (InvalidMDPError, LinearMDP, optimal_values,
                            pl_condition_number)

from . import theory
from .backward_pass import Constants, start_rule
from .episode import make_agent
from .config import AgentConfig, ConfigError, check_theory_applies
from lab.faults import human_bytes, machine_memory
from .linear_env import LinearEnv
from lab.validation import InputError, seed_list

DIAGNOSTICS = ("lmc_steps", "condition_number", "lmc_step_size", "ascent_steps")


class SamplerDivergedError(InputError, RuntimeError):
    """LMC left its stable range (eta >= 1/lambda_max(Lambda_h), where the chain diverges) or an
    iterate became non-finite (a step size too large for the data); nothing of that run is
    returned or stored. An ``InputError``: the command lines print it as one line."""


@dataclasses.dataclass(frozen=True)
class RunResult:
    """What ``run`` returns.

    regret: (n_seeds, K) exact per-episode regret V*_1(x_1) - V^{pi_k}_1(x_1).
    diagnostics: name -> (n_seeds, K, H) for lmc_steps (J_k), condition_number (kappa_k),
        lmc_step_size (eta_k), ascent_steps (t*); lmc_capped (n_seeds, K); ascent_gap and
        ascent_gap_max (n_seeds, K), the ascent's exact optimisation gap per episode, where
        recorded (``episode.EpisodeOutput``); and the scalars inverse_temperature (beta) and
        regularization (lambda).
    policies: (n_seeds, K, H, S, m) when recorded, else None.
    v_star: V*_1(x_1); gap_bound: its certified error.
    seconds: wall time of the episodes (compilation included).
    chunk_seconds: ((first episode, n episodes, seconds), ...) per compiled chunk; the first
        chunk of each length includes its compilation.
    """

    config: AgentConfig
    seeds: tuple[int, ...]
    regret: np.ndarray
    diagnostics: dict
    policies: np.ndarray | None
    v_star: float
    gap_bound: float
    horizon: int
    feature_dim: int
    seconds: float
    chunk_seconds: tuple = ()

    @property
    def cumulative_regret(self) -> np.ndarray:
        return np.cumsum(self.regret, axis=1)

    @property
    def n_episodes(self) -> int:
        return self.regret.shape[1]

    def __repr__(self) -> str:
        # One line: the arrays (regret, diagnostics, policies) would print thousands of lines.
        final = self.cumulative_regret[:, -1] if self.regret.size else np.zeros(0)
        spread = f"{final.mean():.4g} +- {final.std():.2g}" if final.size else "none"
        return (f"RunResult(agent={self.config.agent!r}, mode={self.config.mode!r}, "
                f"seeds={len(self.seeds)}, episodes={self.n_episodes}, H={self.horizon}, "
                f"d={self.feature_dim}, final cumulative regret {spread} over seeds, "
                f"{self.seconds:.1f} s)")

    def bound_scale(self) -> np.ndarray:
        """d^{3/2} H^{3/2} sqrt(T) at T = k H, k = 1..K: (K,) (Theorem C.10 without constants)."""
        T = self.horizon * np.arange(1, self.n_episodes + 1)
        return self.feature_dim ** 1.5 * self.horizon ** 1.5 * np.sqrt(T)


def resolve_constants(mdp: LinearMDP, cfg: AgentConfig, n_episodes: int, plan=None) -> Constants:
    """The constants of this run: theory rules (``theory``) or the tuned values.

    ``plan`` (``optimal_values(mdp)``) is only needed for Prop. C.3's t* (theory mode, or
    ``ascent_steps="prop-c3"``); pass it when you have it.
    """
    H, d = mdp.horizon, mdp.feature_dim
    check_theory_applies(mdp, cfg)
    t_star = (_prop_c3_ascent_steps(mdp, cfg, n_episodes, plan) if cfg.prop_c3_ascent
              else np.full(H, cfg.tuned("ascent_steps"), dtype=np.int64))
    if cfg.mode == "theory":
        beta = theory.inverse_temperature(cfg.delta, H, n_episodes, d, cfg.beta_rule)
        lam, eta, J = 1.0, 0.0, 0                                      # 0: the rule
    else:
        lam, beta = cfg.tuned("regularization"), cfg.tuned("inverse_temperature")
        eta, J = cfg.lmc_step_size or 0.0, cfg.lmc_steps or 0
    return Constants(regularization=float(lam), inverse_temperature=float(beta),
                     ascent_steps=np.asarray(t_star, dtype=np.int64),
                     ucb_beta=_ucb_beta(cfg, H, d, n_episodes), lmc_steps=int(J),
                     lmc_step_size=float(eta), lmc_steps_max=int(cfg.lmc_steps_max),
                     lmc_steps_log=theory.lmc_steps_log(H, n_episodes, d),
                     epsilon=float(cfg.epsilon), ascent_init=start_rule(cfg.ascent_init),
                     ascent_step_size=float(cfg.ascent_step_size or 0.0),
                     adam_learning_rate=float(cfg.adam_learning_rate))


def _prop_c3_ascent_steps(mdp: LinearMDP, cfg: AgentConfig, n_episodes: int, plan) -> np.ndarray:
    """Prop. C.3's t* per step, (H,) ints capped at ``ascent_steps_max``, from the instance's
    L / mu at its optimal Q*_h (``pl_condition_number``; 1 for a family without PL constants,
    where theory mode's agents do not ascend)."""
    if mdp.feature_map.claims_pl:
        cond = pl_condition_number(mdp, plan if plan is not None else optimal_values(mdp))
    else:
        cond = 1.0
    if not np.isfinite(cond):
        raise ConfigError(f"Prop. C.3's t* is undefined: the PL sign condition fails for some "
                          f"optimal Q*_h of this {mdp.family} instance; give ascent_steps an "
                          f"integer in mode='tuned'")
    return theory.ascent_steps(cond, mdp.horizon, n_episodes, mdp.feature_dim,
                               cfg.ascent_steps_max)


def _ucb_beta(cfg: AgentConfig, H: int, d: int, K: int) -> float:
    """beta_UCB = c d H sqrt(log(3 d H K)) (Jin et al. 2020's form; c = 0.05 in practice)."""
    return cfg.ucb_scale * d * H * math.sqrt(math.log(3 * d * H * K))


def chunk_size(n_episodes: int) -> int:
    """Episodes per call of a run's compiled program (the chunks ``RunResult.chunk_seconds``
    times)."""
    return max(1, min(n_episodes, 100))


class ProgramInputs(NamedTuple):
    """The numbers a compiled program takes: the MDP's arrays, the agent's constants, V*_1."""

    env: dict
    consts: Constants
    v_star: float


# Compiled chunk programs, most recently used last; a sweep needs a handful.
_PROGRAMS: "OrderedDict[tuple, Callable]" = OrderedDict()
MAX_PROGRAMS = 64


def program_agent(env: LinearEnv, cfg: AgentConfig, inputs: ProgramInputs,
                  record_policies: bool, naive_episodes: int):
    """The agent a compiled program runs (``episode.make_agent`` on ``inputs``' constants); with
    ``naive_episodes``, on the naive full-history regression of that many episodes."""
    regression = None
    if naive_episodes:
        from .naive import FullHistory
        regression = FullHistory(env.horizon, env.feature_dim, env.n_states,
                                 inputs.consts.regularization, naive_episodes)
    return make_agent(env, cfg, inputs.consts, inputs.v_star, record_policies, regression)


def program_key(mdp: LinearMDP, cfg: AgentConfig, record_policies: bool = False,
                naive_episodes: int = 0) -> tuple:
    """What the compiled program of ``run(mdp, cfg, ...)`` depends on (hashable): runs with
    equal keys share one program (and, with equal K, its chunk length)."""
    return (LinearEnv(mdp).structure(), cfg.program_config(), record_policies, naive_episodes)


def chunk_program(env: LinearEnv, cfg: AgentConfig, record_policies: bool,
                   naive_episodes: int, use_jit: bool = True, instances: bool = False) -> Callable:
    """``program(inputs, states, keys, k0, length) -> (states, outputs)``: episodes
    k0..k0+length-1 of every seed (vmapped) from ``states``. Everything numeric is in
    ``inputs``; the program depends only on the arguments here, by which it is cached.
    ``instances``: ``inputs`` and ``states`` carry a leading axis of MDP instances of one
    structure (``run_instances``), vmapped around the seeds' vmap; the keys are shared."""
    cfg = cfg.program_config()

    def program(inputs: ProgramInputs, states, keys, k0, length):
        agent = program_agent(env.with_arrays(inputs.env), cfg, inputs, record_policies,
                              naive_episodes)

        def one_seed(state, key_data):
            seed_key = jax.random.wrap_key_data(key_data)

            def body(s, k):
                return agent.episode(s, jax.random.fold_in(seed_key, k), k)
            return jax.lax.scan(body, state, k0 + jnp.arange(length))
        return jax.vmap(one_seed)(states, keys)

    if instances:
        single = program

        def program(inputs, states, keys, k0, length):
            return jax.vmap(lambda i, s: single(i, s, keys, k0, length))(inputs, states)

    if not use_jit:
        return program
    key = (env.structure(), cfg, record_policies, naive_episodes, instances)
    if key in _PROGRAMS:
        _PROGRAMS.move_to_end(key)
    else:
        _PROGRAMS[key] = jax.jit(program, static_argnums=4)
        while len(_PROGRAMS) > MAX_PROGRAMS:
            _PROGRAMS.popitem(last=False)
    return _PROGRAMS[key]


# Bytes per seed and episode of a run's outputs as this process holds them: the regret
# (float64) and, per step h, the four DIAGNOSTICS (8 bytes each at most) and lmc_capped (1).
def curve_bytes(horizon: int, n_episodes: int) -> int:
    """Bytes of one seed's per-episode curves (regret + diagnostics, ``EpisodeOutput``):
    what a run returns and what its store row holds (``Store.add_task``), ``(8 + 33 H) K``."""
    return (8 + (8 * len(DIAGNOSTICS) + 1) * int(horizon)) * int(n_episodes)


# A run holds its curves about three times at its peak: the chunks' outputs, their
# concatenation, and the store row's bytes made from it.
COPIES = 3


def check_memory(what: str, horizon: int, n_episodes: int, n_seeds: int) -> None:
    """Refuse (ConfigError, one line) a run whose curves would not fit this machine's memory,
    saying the size and how many episodes (or seeds) would fit."""
    memory = machine_memory()
    need = COPIES * n_seeds * curve_bytes(horizon, n_episodes)
    if memory is None or need <= memory:
        return
    per_seed_k = memory // (COPIES * curve_bytes(horizon, 1))
    fits = max(per_seed_k // n_seeds, 0)
    seeds = (f", or K={n_episodes:,} with at most {memory // (COPIES * curve_bytes(horizon, n_episodes))}"
             f" seeds per task (split the seeds over several studies)" if COPIES * curve_bytes(horizon, n_episodes) <= memory else "")
    raise ConfigError(f"{what}: K={n_episodes:,} episodes x {n_seeds} seeds needs "
                      f"{human_bytes(need)} of memory for its per-episode curves (regret and "
                      f"diagnostics, {human_bytes(curve_bytes(horizon, 1))} per seed-episode at "
                      f"H={horizon}, held {COPIES}x), more than this machine's "
                      f"{human_bytes(memory)}; at most K={fits:,} episodes fit with {n_seeds} "
                      f"seeds{seeds}")


def _check_run_arguments(mdp, cfg, n_episodes) -> None:
    if not isinstance(mdp, LinearMDP):
        raise ConfigError(f"mdp must be a synthetic_mdps.LinearMDP (sm.make(...)), got "
                          f"{type(mdp).__name__}")
    if not isinstance(cfg, AgentConfig):
        raise ConfigError(f"cfg must be an lmclsvi.AgentConfig, got {type(cfg).__name__}")
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ConfigError(f"n_episodes must be an integer >= 1, got {n_episodes!r}")


def run(mdp: LinearMDP, cfg: AgentConfig, n_episodes: int, seeds: Sequence[int] = (0,),
        record_policies: bool = False, progress: bool = True, use_jit: bool = True,
        naive_reference: bool = False) -> RunResult:
    """Run ``cfg``'s agent for ``n_episodes`` on ``mdp`` for every seed; exact regret.

    Raises ``ConfigError`` / ``InvalidMDPError`` (one line, naming the field) on bad input and
    ``SamplerDivergedError`` (naming the episode and step) if LMC produces a non-finite
    iterate; in that case no result is returned, so none can be stored.
    ``naive_reference=True`` swaps the sufficient statistics for ``naive.FullHistory``
    (recomputing the loss over all past data): for tests and benchmarks only.
    """
    _check_run_arguments(mdp, cfg, n_episodes)
    seeds = seed_list("seeds", seeds)   # distinct ints in [0, 2^32): PRNG keys; no coercion
    return _run_batch([mdp], cfg, int(n_episodes), seeds, record_policies, progress, use_jit,
                      naive_reference, instances=False)[0]


def run_instances(mdps: Sequence[LinearMDP], cfg: AgentConfig, n_episodes: int,
                  seeds: Sequence[int] = (0,), progress: bool = True,
                  use_jit: bool = True) -> list[RunResult]:
    """``run`` on every MDP of ``mdps`` (instances of one structure: family and sizes), all
    instances and seeds in ONE compiled program (a vmap over instances around the vmap over
    seeds; every instance uses the same seeds' keys). One ``RunResult`` per instance, its
    ``seconds`` the batch's wall time divided by the number of instances.

    A wider vmap can change the last bits (XLA vectorises the lanes differently), so an
    instance's numbers depend on the batch it ran in, as a seed's do on the seeds run with it:
    sweeps store such runs under hashes that name the batch (``store.config_hash``).
    """
    mdps = list(mdps)
    if not mdps:
        raise ConfigError("mdps must name at least one instance")
    for mdp in mdps:
        _check_run_arguments(mdp, cfg, n_episodes)
    structures = {LinearEnv(m).structure() for m in mdps}
    if len(structures) > 1:
        raise ConfigError("run_instances needs instances of one structure (family, sizes, "
                          "reward noise kind); run the others separately")
    seeds = seed_list("seeds", seeds)
    return _run_batch(mdps, cfg, int(n_episodes), seeds, False, progress, use_jit, False,
                      instances=True)


def _run_batch(mdps, cfg, n_episodes, seeds, record_policies, progress, use_jit,
               naive_reference, instances) -> list[RunResult]:
    # every (instance, seed) lane's curves are held at once
    check_memory("episodes", mdps[0].horizon, n_episodes, len(seeds) * len(mdps))
    plans = [optimal_values(m) for m in mdps]      # once: V* for the regret, t* in theory mode
    consts = [resolve_constants(m, cfg, n_episodes, p) for m, p in zip(mdps, plans)]
    envs = [LinearEnv(m) for m in mdps]
    v_stars = [float(p.V[0, m.initial_state]) for m, p in zip(mdps, plans)]
    each = [ProgramInputs(e.arrays(), c, v) for e, c, v in zip(envs, consts, v_stars)]
    naive_episodes = n_episodes if naive_reference else 0
    program = chunk_program(envs[0], cfg, record_policies, naive_episodes, use_jit, instances)
    keys = jnp.stack([jax.random.key_data(jax.random.key(s)) for s in seeds])

    def initial(inputs):
        init = program_agent(envs[0], cfg.program_config(), inputs, record_policies,
                             naive_episodes).init
        return jax.vmap(lambda kd: init(jax.random.wrap_key_data(kd)))(keys)

    if instances:
        stack = lambda *xs: jnp.stack([jnp.asarray(x) for x in xs])
        inputs = jax.tree_util.tree_map(stack, *each)
        state = jax.tree_util.tree_map(stack, *[initial(i) for i in each])
    else:
        inputs = each[0]

    start = time.perf_counter()
    if not instances:
        state = initial(inputs)
    chunk = chunk_size(n_episodes)
    outputs, chunk_seconds = [], []
    name = f"{len(mdps)} instances of {mdps[0].family}" if instances else mdps[0].family
    with tqdm(total=int(n_episodes), disable=not progress, unit="ep",
              desc=f"{cfg.agent} on {name} ({len(seeds)} seeds)") as bar:
        for k0 in range(0, int(n_episodes), chunk):
            length = min(chunk, int(n_episodes) - k0)
            tick = time.perf_counter()
            state, out = program(inputs, state, keys, k0, length)
            jax.block_until_ready(out.regret)
            chunk_seconds.append((k0, length, time.perf_counter() - tick))
            diverged = np.asarray(state.diverged_at).reshape(-1, len(seeds), 2)
            if np.any(diverged[..., 0] > 0):
                j, i = (int(v[0]) for v in np.nonzero(diverged[..., 0] > 0))
                k, h = diverged[j, i]
                where = f", instance seed {mdps[j].params['seed']}" if instances else ""
                raise SamplerDivergedError(
                    f"LMC diverged (eta >= 1/lambda_max, or a non-finite iterate) at episode {k}, "
                    f"step h={h}, seed {seeds[i]}{where}: lmc_step_size or inverse_temperature is "
                    f"out of the stable range (eta must be < 1/lambda_max(Lambda_h) for the "
                    f"quadratic loss)")
            outputs.append(jax.tree_util.tree_map(np.asarray, out))
            bar.update(length)
    seconds = time.perf_counter() - start

    results = []
    for j, mdp in enumerate(mdps):
        def cat_j(name):
            full = np.concatenate([getattr(o, name) for o in outputs],
                                  axis=2 if instances else 1)
            return full[j] if instances else full
        regret = cat_j("regret")
        if not np.all(np.isfinite(regret)):
            raise InvalidMDPError("non-finite regret: the committed policy left the box or the "
                                  "MDP is invalid")
        diagnostics = {name: cat_j(name) for name in DIAGNOSTICS}
        diagnostics["lmc_capped"] = cat_j("lmc_capped")
        if outputs[0].ascent_gap is not None:
            diagnostics["ascent_gap"] = cat_j("ascent_gap")
            diagnostics["ascent_gap_max"] = cat_j("ascent_gap_max")
        diagnostics["inverse_temperature"] = consts[j].inverse_temperature
        diagnostics["regularization"] = consts[j].regularization
        policies = cat_j("policy") if record_policies else None
        gap_bound = float(plans[j].gap_bound)
        results.append(RunResult(cfg, seeds, regret, diagnostics, policies, v_stars[j], gap_bound,
                                 mdp.horizon, mdp.feature_dim, seconds / len(mdps),
                                 tuple(chunk_seconds)))
    return results

"""Recorded runs of Algorithm 3: everything the lemmas of Appendix C talk about, per episode.

``lmclsvi.run`` returns regrets and policies only; the lemmas need, for every (seed, k, h),
the Gram matrix Λ_h^k, the targets b_h^k, the LMC iterate w_h^{k,J_k}, the values V̂_h^k, the
committed policy and the visited trajectory. ``record`` replays the runner's episode loop
with the agent of ``lmclsvi.episode.make_agent`` (nothing re-implemented): for episode k it
splits the key as the agent's ``episode`` does, calls the agent's own ``plan`` once, the
environment's ``rollout`` with the episode's key (the trajectory ``act`` sees), reads b_h^k
from the regression, then advances with ``act`` on that plan (``episode = act o plan``). Keys are those
of ``lmclsvi.run`` (``fold_in(key(seed), k)``), so regrets equal ``lmclsvi.run``'s.

``resample`` re-runs ``plan`` on a recorded history with fresh keys: the conditional law of
episode k's sample given the data, which is what the optimism lemmas (C.8, C.9, C.11) are
about.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import numpy as np

from lmclsvi.jax64 import jax, jnp

import synthetic_mdps as sm
from lmclsvi import stats
from lmclsvi.episode import AgentState, make_agent
from lmclsvi.config import AgentConfig
from lmclsvi.linear_env import LinearEnv, optimal_initial_value
from lmclsvi.runner import resolve_constants
from lmclsvi.theory import inverse_temperature


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """Which runs of Algorithm 3 to record.

    Attributes:
        family, mdp_seed, n_states, feature_dim, action_dim, horizon: the MDP (a PL family).
        n_episodes: K. seeds: agent seeds.
        ascent_steps: None for theory mode exactly as the paper states (t* of Prop. C.3,
            which is 0 here since eps_{t*} > H); an integer for "theory constants + t
            ascent steps" (tuned mode with lambda = 1, the eta_k / J_k rules and the theory
            beta_K; step 1/L).
        beta_rule, delta: the theory beta_K's reading and failure probability.
    """

    family: str = "pl-bump"
    mdp_seed: int = 0
    n_states: int = 4
    feature_dim: int = 4
    action_dim: int = 1
    horizon: int = 3
    n_episodes: int = 40
    seeds: tuple = tuple(range(20))
    ascent_steps: int | None = 20
    beta_rule: str = "sqrt"
    delta: float = 0.5

    def mdp(self) -> sm.LinearMDP:
        return sm.make(self.family, seed=self.mdp_seed, n_states=self.n_states,
                       feature_dim=self.feature_dim, action_dim=self.action_dim,
                       horizon=self.horizon)

    def config(self, agent: str = "lmc-lsvi", n_chains: int = 1) -> AgentConfig:
        if self.ascent_steps is None:
            return AgentConfig(agent=agent, mode="theory", beta_rule=self.beta_rule,
                               delta=self.delta, n_chains=n_chains)
        beta = inverse_temperature(self.delta, self.horizon, self.n_episodes, self.feature_dim,
                                   self.beta_rule)
        return AgentConfig(agent=agent, mode="tuned", regularization=1.0,
                           inverse_temperature=beta, ascent_steps=self.ascent_steps,
                           delta=self.delta, beta_rule=self.beta_rule, n_chains=n_chains)


class Recorded(NamedTuple):
    """Per (seed, episode k, step h) arrays; steps are 0-based (the paper's h is h + 1).

    gram (n, K, H, d, d): Λ_h^k (data of episodes < k). phi_reward (n, K, H, d) and
    phi_next (n, K, H, d, S): the rest of the sufficient statistics before episode k.
    targets (n, K, H, d): b_h^k = Σ φ r + N_h V̂_{h+1}^k. chains (n, K, H, d): w_h^{k,J_k}.
    values (n, K, H, S): V̂_h^k. policy (n, K, H, S, m). xs (n, K, H+1): visited states.
    phis (n, K, H, d), rewards (n, K, H). regret (n, K). lmc_steps, lmc_step_size (n, K, H).
    """

    gram: np.ndarray
    phi_reward: np.ndarray
    phi_next: np.ndarray
    targets: np.ndarray
    chains: np.ndarray
    values: np.ndarray
    policy: np.ndarray
    xs: np.ndarray
    phis: np.ndarray
    rewards: np.ndarray
    regret: np.ndarray
    lmc_steps: np.ndarray
    lmc_step_size: np.ndarray


class Experiment(NamedTuple):
    """A recorded run and everything needed to interpret it."""

    spec: RunSpec
    mdp: sm.LinearMDP
    env: LinearEnv
    config: AgentConfig
    consts: object
    plan: sm.Plan
    v_star: float
    rec: Recorded


def _agent(spec: RunSpec, agent: str = "lmc-lsvi", n_chains: int = 1):
    mdp = spec.mdp()
    cfg = spec.config(agent, n_chains)
    consts = resolve_constants(mdp, cfg, spec.n_episodes)
    env = LinearEnv(mdp)
    v_star, _ = optimal_initial_value(mdp)
    return mdp, env, cfg, consts, v_star, make_agent(env, cfg, consts, v_star)


@functools.lru_cache(maxsize=8)
def record(spec: RunSpec) -> Experiment:
    """Run and record Algorithm 3 for every seed of ``spec`` (cached per spec)."""
    mdp, env, cfg, consts, v_star, agent = _agent(spec)
    H, S = mdp.horizon, mdp.n_states
    regression = stats.SufficientStatistics(H, mdp.feature_dim, S, consts.regularization)

    def step(state: AgentState, key, k):
        k_plan, k_env = jax.random.split(key)                   # as agent.episode splits it
        planned = agent.plan(state, k_plan)                     # once: act commits to it
        policy, values, outs = planned
        xs, phis, rewards = env.rollout(k_env, policy)          # the trajectory act sees
        v_next = jnp.concatenate([values[1:], jnp.zeros((1, S))])
        b = jax.vmap(lambda h, v: regression.targets(state.data, h, v))(jnp.arange(H), v_next)
        new_state, out = agent.act(state, planned, k_env, k)
        d = state.data
        return new_state, Recorded(d.gram, d.phi_reward, d.phi_next, b, outs.chains[:, 0],
                                   values, policy, xs, phis, rewards, out.regret,
                                   outs.lmc_steps, outs.lmc_step_size)

    def one_seed(key_data):
        key = jax.random.wrap_key_data(key_data)
        state = agent.init(key)

        def body(s, k):
            return step(s, jax.random.fold_in(key, k), k)
        _, rec = jax.lax.scan(body, state, jnp.arange(spec.n_episodes))
        return rec

    keys = jnp.stack([jax.random.key_data(jax.random.key(s)) for s in spec.seeds])
    rec = jax.jit(jax.vmap(one_seed))(keys)
    rec = Recorded(*(np.asarray(x) for x in rec))
    return Experiment(spec, mdp, env, cfg, consts, sm.optimal_values(mdp), v_star, rec)


def agent_state(exp: Experiment, seed_index: int, k: int, n_chains: int = 1) -> AgentState:
    """The agent's state before episode k (0-based) of seed ``seed_index``, rebuilt from the
    record; the warm start of every one of ``n_chains`` chains is the recorded iterate."""
    r = exp.rec
    H, d = exp.mdp.horizon, exp.mdp.feature_dim
    data = stats.SufficientStats(jnp.asarray(r.gram[seed_index, k]),
                                 jnp.asarray(r.phi_reward[seed_index, k]),
                                 jnp.asarray(r.phi_next[seed_index, k]))
    if k == 0:
        chains = jnp.zeros((n_chains, H, d))
        previous = jnp.zeros(r.policy.shape[2:])
    else:
        chains = jnp.broadcast_to(jnp.asarray(r.chains[seed_index, k - 1]), (n_chains, H, d))
        previous = jnp.asarray(r.policy[seed_index, k - 1])
    return AgentState(data, chains, previous, jnp.array([-1, -1]))


class Samples(NamedTuple):
    """``n_samples`` independent plans of one episode: chains (N, n, H, d), values V̂ (N, H, S),
    policy (N, H, S, m)."""

    chains: np.ndarray
    values: np.ndarray
    policy: np.ndarray


def resample(exp: Experiment, seed_index: int, k: int, n_samples: int, n_chains: int = 1,
             key=None) -> Samples:
    """Plan episode k of a recorded history ``n_samples`` times with fresh keys.

    ``n_chains == 1`` is Algorithm 3 (``lmc-lsvi``); ``n_chains > 1`` is
    ``lmc-lsvi-optimistic``, Q = max_i Q_{w_i} (Thm. C.11), with independent chains.
    """
    agent_name = "lmc-lsvi" if n_chains == 1 else "lmc-lsvi-optimistic"
    *_, agent = _agent(exp.spec, agent_name, n_chains)
    state = agent_state(exp, seed_index, k, n_chains)
    key = jax.random.key(10_000 + 97 * seed_index + k) if key is None else key
    keys = jax.random.split(key, n_samples)
    policy, values, outs = jax.jit(jax.vmap(lambda kk: agent.plan(state, kk)))(keys)
    chains = jnp.swapaxes(outs.chains, 1, 2)                     # (N, n, H, d)
    return Samples(np.asarray(chains), np.asarray(values), np.asarray(policy))

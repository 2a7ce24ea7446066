"""One episode of Algorithm 3 (``lmc-lsvi``) and of each baseline, as a pure JAX function.

Algorithm 3 (Appendix C), for episode k and h = H..1 (0-based h = H-1..0 here):

    w_h^{k,0} = w_h^{k-1,J_{k-1}}                                     (warm start, line 5)
    J_k LMC steps  w <- w - eta_k grad L_h^k(w) + sqrt(2 eta_k / beta_k) eps   (lines 6-9)
    Q_h^k = min{phi^T w_h^{k,J_k}, H - h + 1}^+                        (line 10, Eq. 16)
    t* steps of projected gradient ascent on a -> Q_h^k(x, a), every x    (lines 11-14)
    V_h^k(x) = Q_h^k(x, a_{h,t*}(x))                                   (line 15)

then act with a_{h,t*} (lines 17-19). L_h^k is Eq. 17 with targets r + V_{h+1}^k(x'), i.e.
this episode's next-step values, through the sufficient statistics of ``stats``.

One resolution, FLAGGED: the ascent runs on the unclipped phi^T w. The clip
min{., H-h+1}^+ is monotone, so it has the same maximisers, but its gradient vanishes
wherever phi^T w < 0 or > H - h + 1, where ascent on the clipped Q would stall.

The committed policy of episode k is a deterministic Markov policy over all states
(actions (H, S, m)); its exact value gives the episode's regret.

Every agent shares this backward pass (keys, starts, the LMC chains, the statistics; its shared
parts are ``backward_pass``); what differs is its row of the agent table (``agents``).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

from .jax64 import jax, jnp

from . import stats
from .agents import AGENT_KINDS
from .backward_pass import Constants, StepInputs, initial_starts, make_greedy, run_chains
from .config import AgentConfig
from .linear_env import LinearEnv


class AgentState(NamedTuple):
    """What an agent carries between episodes (one seed).

    data: the regression's data (``stats.SufficientStats``, or the naive reference's
    full history). chains: (n, H, d) last LMC iterates
    (the warm start of line 5). previous_actions: (H, S, m) last committed policy.
    diverged_at: (2,) int, the first (episode, step) whose LMC step size was out of the
    stable range (eta >= 1/lambda_max) or whose iterate was not finite (1-based, as the paper
    counts), or (-1, -1).
    """

    data: object
    chains: jax.Array
    previous_actions: jax.Array
    diverged_at: jax.Array


class EpisodeOutput(NamedTuple):
    """Per-episode record: regret and the diagnostics of each step h (arrays (H,)).

    ascent_gap, ascent_gap_max: the ascent's optimisation gap, the mean and the max over
    (h, x) of max_a Q_h^k(x, a) - Q_h^k(x, a_{h,t*}(x)) on the unclipped phi^T w of the
    sampled w (scalars; exact: the family's certified argmax). Recorded for the agents whose
    row names the weights they ascend (``AgentKind.ascended``) on families whose certified
    argmax runs in the program (``LinearEnv.maximizes_in_program``); None otherwise.
    """

    regret: jax.Array
    lmc_steps: jax.Array
    condition_number: jax.Array
    lmc_step_size: jax.Array
    ascent_steps: jax.Array
    lmc_capped: jax.Array
    policy: jax.Array | None
    ascent_gap: jax.Array | None = None
    ascent_gap_max: jax.Array | None = None


class StepOutput(NamedTuple):
    actions: jax.Array          # (S, m) committed actions at this step
    chains: jax.Array           # (n, d) new LMC iterates
    lmc_steps: jax.Array
    condition_number: jax.Array
    lmc_step_size: jax.Array
    ascent_steps: jax.Array
    lmc_capped: jax.Array
    finite: jax.Array           # eta in the stable range and every iterate finite
    ascent_gap: jax.Array | None  # (S,) the ascent's exact gap per state, or None


class Agent(NamedTuple):
    """The pure functions of one agent (unbatched: one seed; jit/vmap-able).

    init(key) -> AgentState.
    plan(state, key) -> (policy (H, S, m), values (H, S), StepOutput stacked over h): the
        backward pass of lines 4-16, the committed policy and V_h^k of every state.
    act(state, planned, key_env, k) -> (state, EpisodeOutput): given ``planned``, what
        ``plan`` returned, the exact regret of its policy, the episode under it (lines 17-19,
        the environment's randomness from ``key_env``) and the data update; ``k`` is the
        0-based episode index.
    episode(state, key, k) -> (state, EpisodeOutput): ``act(state, plan(state, k_plan),
        k_env, k)`` with ``k_plan, k_env = split(key)``; what the runner scans. A caller that
        also needs the plan (``proofs_check.instrumented``) calls ``plan`` once, then ``act``.
    """

    init: Callable
    plan: Callable
    act: Callable
    episode: Callable


def make_agent(env: LinearEnv, cfg: AgentConfig, consts: Constants, v_star: float,
               record_policies: bool = False, regression=None) -> Agent:
    """Build the agent's pure functions; ``regression`` defaults to the sufficient statistics
    (``stats.SufficientStatistics``); ``naive.FullHistory`` is the reference."""
    S, H, d, m = env.n_states, env.horizon, env.feature_dim, env.action_dim
    if regression is None:
        regression = stats.SufficientStatistics(H, d, S, consts.regularization)
    kind = AGENT_KINDS[cfg.agent]
    n_chains = cfg.n_chains if kind.many_chains else 1
    search = cfg.search_config()
    t_star = jnp.asarray(consts.ascent_steps)

    def init(key):
        del key   # Algorithm 3 line 1: w_h^{1,0} = 0 for every h
        return AgentState(regression.init(),
                          jnp.zeros((n_chains, H, d)), jnp.zeros((H, S, m)),
                          jnp.array([-1, -1]))

    greedy = make_greedy(env, consts, search, t_star)
    records_gap = kind.ascended is not None and env.maximizes_in_program

    def ascent_gap(inputs: StepInputs, actions):
        """(S,) max_a phi(x, a)^T w - phi(x, a_x)^T w for the weights the rule ascended."""
        w = kind.ascended(inputs)
        _, best = greedy.certified(w)
        return best - env.features(greedy.states, actions) @ w

    def backward_step(v_next, h, key, state: AgentState):
        k_lmc, k_init, k_coin, k_pick, k_rand = jax.random.split(jax.random.fold_in(key, h), 5)
        gram = regression.gram(state.data, h)
        starts = initial_starts(k_init, state.previous_actions[h], search, consts, S, m)
        explore = jax.random.uniform(k_coin, (S,)) < consts.epsilon
        chains = state.chains[:, h]
        v_regressed = v_next if kind.bootstraps else jnp.zeros_like(v_next)
        targets = regression.targets(state.data, h, v_regressed)
        if kind.samples_lmc:
            grad = regression.loss_grad(state.data, h, v_regressed)
            chains, J, kappa, eta, capped, stable = run_chains(cfg.lmc_sampler, consts, k_lmc,
                                                               chains, gram, targets, grad)
        else:
            J, kappa = jnp.asarray(0), jnp.linalg.cond(gram)
            eta, capped, stable = jnp.asarray(0.0), jnp.asarray(False), jnp.asarray(True)
        inputs = StepInputs(h, chains, gram, targets, starts, explore, k_pick, k_rand)
        actions, v = kind.rule(greedy, inputs)
        out = StepOutput(actions, chains, J, kappa, eta, t_star[h], capped,
                         stable & jnp.all(jnp.isfinite(chains)),
                         ascent_gap(inputs, actions) if records_gap else None)
        return v, out

    def plan(state: AgentState, key):
        def body(v_next, h):
            v, out = backward_step(v_next, h, key, state)
            return v, (v, out)
        _, (values, outs) = jax.lax.scan(body, jnp.zeros(S), jnp.arange(H - 1, -1, -1))
        outs = jax.tree_util.tree_map(lambda x: x[::-1], outs)             # forward order in h
        return outs.actions, values[::-1], outs

    def act(state: AgentState, planned, key_env, k):
        policy, _, outs = planned                                          # (H, S, m)
        regret = v_star - env.policy_values(policy)[0, env.initial_state]
        xs, phis, rewards = env.rollout(key_env, policy)
        bad = ~outs.finite
        first_bad = jnp.argmax(bad)
        newly = jnp.any(bad) & (state.diverged_at[0] < 0)
        diverged_at = jnp.where(newly, jnp.array([k + 1, first_bad + 1]), state.diverged_at)
        new_state = AgentState(regression.add_episode(state.data, phis, rewards, xs[1:], k),
                               jnp.swapaxes(outs.chains, 0, 1), policy, diverged_at)
        gap = outs.ascent_gap                                              # (H, S) or None
        output = EpisodeOutput(regret, outs.lmc_steps, outs.condition_number, outs.lmc_step_size,
                               outs.ascent_steps, jnp.any(outs.lmc_capped),
                               policy if record_policies else None,
                               None if gap is None else jnp.mean(gap),
                               None if gap is None else jnp.max(gap))
        return new_state, output

    def episode(state: AgentState, key, k):
        k_plan, k_env = jax.random.split(key)
        return act(state, plan(state, k_plan), k_env, k)

    return Agent(init, plan, act, episode)

"""The agent table: one row per agent (``AgentKind``) and its greedy/target rule, one small
function per agent. A new agent is one row and one function.

Every agent shares the backward pass of ``episode.make_agent`` (keys, starts, the LMC chains,
the statistics; its shared parts are ``backward_pass``); what differs is its row: whether it
samples with LMC, how many chains, whether its greedy step is gradient ascent (so theory mode
needs Prop. C.3's t*), whether it bootstraps, and its rule ``(Greedy, StepInputs) ->
(committed actions (S, m), V_h^k (S,))``.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

from .jax64 import jax, jnp

from .backward_pass import Greedy, StepInputs


def _ridge_mean(s: StepInputs):
    """w_hat_h = Lambda_h^-1 b_h, the minimiser of Eq. 17."""
    return jnp.linalg.solve(s.gram, s.targets)


# --- greedy/target rules: (Greedy, StepInputs) -> (committed actions (S, m), V_h^k (S,)) ---

def greedy_on_sample(g: Greedy, s: StepInputs):
    """Algorithm 3 (``lmc-lsvi``): ascend the one chain's Q_h^k (lines 10-15)."""
    actions, values = g.ascent(s.chains[0], s.starts, s.h)
    return actions, g.clip(values, s.h)


def certified_on_sample(g: Greedy, s: StepInputs):
    """``lmc-lsvi-exact``: the certified argmax of the chain's Q instead of the ascent."""
    actions, values = g.certified(s.chains[0])
    return actions, g.clip(values, s.h)


def optimistic_over_samples(g: Greedy, s: StepInputs):
    """``lmc-lsvi-optimistic``: Q = max_i Q_{w_i} over n chains (Thm. C.11), per state."""
    acts, vals = jax.vmap(lambda w: g.ascent(w, s.starts, s.h))(s.chains)      # (n, S, .)
    vals = g.clip(vals, s.h)
    best = jnp.argmax(vals, axis=0)
    return acts[best, g.states], vals[best, g.states]


# ``bandit-ts`` shares ``certified_on_sample``: its row's bootstraps=False makes its sample a
# draw for the immediate reward's weights, theta_h, so it acts as Thompson sampling for H
# separate contextual bandits (a control: on an instance where the future matters, its regret
# grows linearly).


def upper_confidence(g: Greedy, s: StepInputs):
    """``lsvi-ucb``: ascend phi^T w_hat + beta_UCB ||phi||_{Lambda^-1} (Jin et al. 2020)."""
    actions, values = g.ucb(_ridge_mean(s), jnp.linalg.inv(s.gram), s.starts, s.h)
    return actions, g.clip(values, s.h)


def epsilon_greedy(g: Greedy, s: StepInputs):
    """``eps-greedy``: greedy on the ridge mean; with probability epsilon per (h, x), a
    uniform action instead. The targets are the ridge-greedy values."""
    actions, values = g.ascent(_ridge_mean(s), s.starts, s.h)
    uniform = g.uniform(s.key_uniform)
    return jnp.where(s.explore[:, None], uniform, actions), g.clip(values, s.h)


def epsilon_thompson(g: Greedy, s: StepInputs):
    """``eps-ts``: with probability epsilon per (h, x), act greedily on one uniformly chosen
    of n chains, otherwise on the ridge mean, whose greedy values are the targets (the
    linear analogue of PETS, where the main critic provides the targets)."""
    actions, values = g.ascent(_ridge_mean(s), s.starts, s.h)
    chain_acts, _ = jax.vmap(lambda w: g.ascent(w, s.starts, s.h))(s.chains)
    pick = jax.random.randint(s.key_pick, g.states.shape, 0, s.chains.shape[0])
    actions = jnp.where(s.explore[:, None], chain_acts[pick, g.states], actions)
    return actions, g.clip(values, s.h)


def uniform_random(g: Greedy, s: StepInputs):
    """``random``: uniform actions, no values."""
    return g.uniform(s.key_uniform), jnp.zeros(g.states.shape)


class AgentKind(NamedTuple):
    """One row of the agent table.

    samples_lmc: runs LMC chains on L_h^k every step (lines 5-9). many_chains: runs
    ``n_chains`` chains (else one). ascends: its greedy step is gradient ascent, so theory
    mode needs Prop. C.3's t* (a family with analytic PL constants). rule: its greedy/target
    rule. bootstraps: its regression targets are r + V_{h+1}^k(x') (Eq. 17); False regresses
    the immediate reward r alone at every step (a bandit learner that ignores the future).
    ascended: StepInputs -> (d,) the weights whose Q its committed actions ascend, for the
    optimisation-gap diagnostic (``EpisodeOutput.ascent_gap``); None: not recorded.
    """

    samples_lmc: bool
    many_chains: bool
    ascends: bool
    rule: Callable
    bootstraps: bool = True
    ascended: Callable | None = None


AGENT_KINDS: dict[str, AgentKind] = {
    "lmc-lsvi": AgentKind(samples_lmc=True, many_chains=False, ascends=True,
                          rule=greedy_on_sample, ascended=lambda s: s.chains[0]),
    "lmc-lsvi-exact": AgentKind(samples_lmc=True, many_chains=False, ascends=False,
                                rule=certified_on_sample),
    "lsvi-ucb": AgentKind(samples_lmc=False, many_chains=False, ascends=True,
                          rule=upper_confidence),
    "eps-greedy": AgentKind(samples_lmc=False, many_chains=False, ascends=True,
                            rule=epsilon_greedy),
    "lmc-lsvi-optimistic": AgentKind(samples_lmc=True, many_chains=True, ascends=True,
                                     rule=optimistic_over_samples),
    "eps-ts": AgentKind(samples_lmc=True, many_chains=True, ascends=True, rule=epsilon_thompson),
    "random": AgentKind(samples_lmc=False, many_chains=False, ascends=False, rule=uniform_random),
    "bandit-ts": AgentKind(samples_lmc=True, many_chains=False, ascends=False,
                           rule=certified_on_sample, bootstraps=False),
}
AGENTS = tuple(AGENT_KINDS)

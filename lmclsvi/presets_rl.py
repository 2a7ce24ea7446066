"""The presets on the RL test bed (``pl-rotated``, Bernoulli rewards) and the studies of what
Theorem C.10's assumptions buy there, in the sweep-file format; ``theory_study``, the
theory-mode study both test beds run.

The assumption study (``assumptions``). Theorem C.10 keeps the O~(d^{3/2} H^{3/2} sqrt(T))
rate with an *approximate* greedy step: t* projected-gradient steps of size 1/L under PL, with
t* from Prop. C.3 (``theory.ascent_steps``: 0-300 steps per h on these instances, fewer at
late h, where the value range is small against the per-episode tolerance). The "tstar" study
runs Algorithm 3 (J = 20, beta = 2, as in the T study) at t* in {1, 2, 5, 20, 100} and at
Prop. C.3's t* (``ascent_steps = "prop-c3"``), each from the previous episode's action and
from the box centre, next to the certified argmax (the same sampler, the exact greedy step),
8 instances x 4 seeds, K = 64,000. Every Algorithm 3 run records the ascent's exact
optimisation gap per episode (``episode.EpisodeOutput.ascent_gap``).

What the theorem predicts: the rate (a T-exponent of 0.5) holds at Prop. C.3's t*; what it
does not say is that it breaks below it. What would refute it: an exponent above 0.5 (CI
excluding it) at Prop. C.3's t*, or an optimisation gap there that does not fall with k.

The "trap" study runs the gradient agents (Algorithm 3 from the previous action, and from the
best of 8 uniform starts) against the certified ones (certified argmax, exact-posterior TS) on
``far-trap``, where PL fails by construction and ascent from the centre under w*_h ends at a
non-global maximum at 80% of (h, x) on every instance (``docs/results/far_trap_hardness.csv``).
If PL matters, the gradient agents' regret is linear while the certified ones' is not.
"T-theory" is theory mode on the RL test bed under the three readings of beta_K (the study of
``testbed-rl-theory``, stored under the same ids).
"""

from __future__ import annotations

def theory_study(mdp: str, episodes: int | None, beta_rules: str) -> str:
    """A "T-theory" study: Algorithm 3 in theory mode on ``mdp`` (a TOML inline table's
    body), exact-law sampler, J_k uncapped, under ``beta_rules`` (a TOML value)."""
    length = "" if episodes is None else f"episodes = {episodes}\n"
    return f"""
[[study]]            # theory mode, exact-law sampler, J_k uncapped, under each reading of beta_K
name = "T-theory"
{length}mdp = [{{ {mdp} }}]
agents = [{{ agent = "lmc-lsvi", mode = "theory", beta_rule = {beta_rules}, lmc_steps_max = 1000000000, label = "theory" }}]
"""



# The RL test bed's instance: pl-rotated at its defaults (d = 5, one arc, S = 11, H = 5), with
# Bernoulli rewards. On mdp seeds 0-7 (synthetic_mdps.hardness; tests/test_pl_rotated.py checks
# each against TESTBED_RL_REQUIRES) a*_h(x) spreads by 1.12-1.43 over states at every h, with
# 35-65% of its coordinates positive per instance, and per episode always-centre loses
# 10.7-15.7% of V*_1, the myopic policy 11.2-16.4%, the best fixed action found 9.7-14.6% and
# the best per-step action found 8.0-12.6%. beta = 1 / (2 s^2) with s^2 = 0.24 the targets'
# variance under the optimal policy (Bernoulli rewards plus the spread of V*_{h+1}(x'),
# averaged over steps, mdp seeds 0-2): beta = 2.
TESTBED_RL_MDP = 'family = "pl-rotated", reward_noise = "bernoulli"'
# Fractions of V*_1 (and the spread) every instance of the RL test bed must reach: the losses
# of the policies that ignore the state (best fixed, best per-step: the best found), the future
# (myopic) or exploration (always-centre).
TESTBED_RL_REQUIRES = {"always_centre": 0.10, "myopic": 0.10, "best_fixed": 0.09,
                       "best_per_step": 0.075, "spread_min": 0.5}
# The reference agents of every study here: the certified argmax of the same LMC sample, and
# exact-posterior Thompson sampling (J = infinity) with it.
_CERTIFIED = '{ agent = "lmc-lsvi-exact", lmc_steps = 20, inverse_temperature = 2.0, label = "certified argmax (J = 20)" }'
_EXACT_TS = '{ agent = "lmc-lsvi-exact", lmc_sampler = "posterior", inverse_temperature = 2.0, label = "exact-posterior TS (J = inf)" }'
RL_AGENTS = """
  { agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = 20, inverse_temperature = 2.0, label = "Alg. 3 (J = 20, beta = 2)" },
  """ + _CERTIFIED + """,
  { agent = "lmc-lsvi-exact", lmc_steps = 200, inverse_temperature = 2.0, label = "certified argmax (J = 200)" },
  """ + _EXACT_TS + """,
  { agent = "bandit-ts", lmc_sampler = "posterior", inverse_temperature = 2.0, label = "bandit-only TS" },
  { agent = "eps-greedy", ascent_steps = 20, label = "eps-greedy (0.1)" },
  { agent = "eps-greedy", ascent_steps = 20, epsilon = 0.0, label = "greedy (eps = 0)" },
  { agent = "random" },
"""


def sweep_header(name: str, description: str, seeds: int, episodes: int, instances: int) -> str:
    """A sweep's top-level keys: seeds per instance, K and instance seeds 0..instances-1."""
    return f"""
name = "{name}"
description = "{description}"
seeds = {seeds}
episodes = {episodes}
mdp_seed = {{ range = [0, {instances}] }}"""


def _testbed_rl(name: str, description: str, seeds: int, episodes: int, instances: int) -> str:
    return sweep_header(name, description, seeds, episodes, instances) + f"""
[[study]]
name = "T"
mdp = [{{ {TESTBED_RL_MDP} }}]
agents = [{RL_AGENTS}]
"""


TESTBED_RL = _testbed_rl(
    "testbed-rl", "the regret study on an RL instance (pl-rotated: a state-dependent optimum, "
    "a losing myopic policy, no fixed action near optimal), K = 64,000, every agent and the "
    "bandit-only control", 4, 64000, 8)
TESTBED_RL_SMOKE = _testbed_rl("testbed-rl-smoke", "the RL test bed's shape in minutes", 2,
                               1000, 2)
# Theory mode on the RL test bed, one task per reading of beta_K (exact-law sampler, J_k
# uncapped): Prop. C.3's t* is 46-702 steps per h there (measured on mdp seeds 0-7), and
# beta_K is 3e-4 ("sqrt"), 2e-2 ("literal") and 2e-6 ("proof") at K = 64,000.
TESTBED_RL_THEORY = sweep_header(
    "testbed-rl-theory", "theory mode on the RL test bed under each reading of beta_K, "
    "K = 64,000", 4, 64000, 8) + "\n" + theory_study(TESTBED_RL_MDP, None, '["sqrt", "literal", "proof"]')


# Algorithm 3 of the T study, over t* (Prop. C.3's t* included) and the ascent's start rule.
_TSTAR_AGENTS = """
  { agent = "lmc-lsvi", lmc_steps = 20, inverse_temperature = 2.0, ascent_steps = [1, 2, 5, 20, 100, "prop-c3"], ascent_init = ["previous", "centre"], label = "Alg. 3" },
  """ + _CERTIFIED + """,
"""


# The trap study: far-trap with Bernoulli rewards (ascent from the centre under w*_h ends at
# the near bump's local maximum at most (h, x): synthetic_mdps.hardness.ascent_trap_fraction),
# the gradient agents against the certified ones. K = 8000: an episode costs about 5 times
# one on pl-rotated (four softmax bumps, and the grid argmax of the gap diagnostic).
TRAP_MDP = 'family = "far-trap", reward_noise = "bernoulli"'
_TRAP_AGENTS = """
  { agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = 20, inverse_temperature = 2.0, label = "Alg. 3 (previous action)" },
  { agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = 20, inverse_temperature = 2.0, ascent_init = "best-of-n", ascent_starts = 8, label = "Alg. 3 (best of 8 uniform starts)" },
  """ + _CERTIFIED + """,
  """ + _EXACT_TS + """,
"""


# The d study with headroom on lower-bound (its docstring): gap scale c = 5, so that each sign
# carries 4 c^2 = 100 nats over the budget and a good learner ends far below the non-learning
# regret (benchmarks/lower_bound_headroom.py: exact-posterior TS at 0.16-0.24 and Algorithm 3 at
# 0.23-0.26 of the exact always-centre regret for d in {5, 9, 17}; at c = 3.54, the largest c
# with d = 33 inside a 64,000-episode budget, they end at 0.27-0.35). c, delta = 1/H and H = 5
# are fixed across the study; the family then needs K >= 4 c^2 m^2 H = 500 m^2, i.e. 32,000
# episodes at d = 17 and 128,000 at d = 33. beta = 4 / H = 1 / (2 s^2), s^2 the targets'
# variance at the optimum, for both Thompson agents, so that their ratio measures only what
# Algorithm 3 approximates (J = 20 Langevin steps for the exact posterior, gradient ascent for
# the vertex argmax).
LOWER_BOUND_GAP_SCALE = 5.0
LOWER_BOUND_HORIZON = 5
_D_AGENTS = """
  { agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = 2, inverse_temperature = 0.8, label = "Alg. 3 (J = 20, beta = 0.8)" },
  { agent = "lmc-lsvi-exact", lmc_sampler = "posterior", inverse_temperature = 0.8, label = "exact-posterior TS (beta = 0.8)" },
  { agent = "eps-greedy", ascent_steps = 2, label = "eps-greedy (0.1)" },
"""


def d_headroom_studies(budgets, dims, instances: int, gap_scale: float = LOWER_BOUND_GAP_SCALE,
                       horizon: int = LOWER_BOUND_HORIZON) -> str:
    """The "d-headroom" studies: one per budget K (the family scaled for it), d over ``dims``."""
    return "".join(f"""
[[study]]            # the exponent in d with headroom, K = {K}
name = "d-headroom"
episodes = {K}
mdp_seed = {{ range = [0, {instances}] }}
mdp = [{{ family = "lower-bound", feature_dim = {list(dims)}, horizon = {horizon}, budget_episodes = {K}, gap_scale = {gap_scale!r} }}]
agents = [{_D_AGENTS}]
""" for K in budgets)


def _assumptions(name: str, description: str, seeds: int, episodes: int, instances: int,
                 trap_episodes: int, theory: bool, d_part: str) -> str:
    theory_part = theory_study(TESTBED_RL_MDP, None, '["sqrt", "literal", "proof"]') if theory else ""
    return sweep_header(name, description, seeds, episodes, instances) + f"""
[[study]]            # t* and the start rule against Prop. C.3's t* and the certified argmax
name = "tstar"
mdp = [{{ {TESTBED_RL_MDP} }}]
agents = [{_TSTAR_AGENTS}]

[[study]]            # PL against a trap: gradient agents against certified ones on far-trap
name = "trap"
episodes = {trap_episodes}
mdp = [{{ {TRAP_MDP} }}]
agents = [{_TRAP_AGENTS}]
""" + theory_part + d_part


ASSUMPTIONS = _assumptions(
    "assumptions", "what Theorem C.10's assumptions buy on the RL test bed: t* against Prop. "
    "C.3's value and the start rule, K = 64,000; PL against a trap (far-trap), K = 8000; "
    "theory mode under each reading of beta_K, K = 64,000; the d-exponent with headroom on "
    "lower-bound (c = 5), K = 32,000 and 64,000", 4, 64000, 8, 8000, True,
    d_headroom_studies((32000, 64000), (5, 9, 17), 16))
# The smoke's d part runs at c = 1 (K >= 20 m^2 H), its shape only: c = 5 needs K >= 8000 at d = 9.
ASSUMPTIONS_SMOKE = _assumptions("assumptions-smoke", "the assumption study's shape in minutes",
                                 2, 500, 2, 300, False,
                                 d_headroom_studies((400,), (5, 9), 2, gap_scale=1.0))

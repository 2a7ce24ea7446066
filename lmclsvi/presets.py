"""Built-in sweeps, written in the sweep-file format itself (``sweepfile``), so each is also a
worked example of that format.

* ``smoke``: under a minute; for checks.
* ``demo``: what ``make demo`` runs (a minute or two on 2 cores): the RL test bed's T study
  at 2 instances x 2 seeds x 4000 episodes, Algorithm 3 against greedy, eps-greedy, the
  bandit-only control and random.
* ``quick``: under 10 minutes on 2 cores with 2 workers; every theory figure at small scale.
* ``paper``: the full study (sweeps over T, d and H for Algorithm 3 and every baseline, the
  t* ablation, chains vs burn-in, PL vs multimodal); its projected cost is printed first.
* ``scaling``: the study of Theorem C.10's exponents on ``pl-curved``, the PL family in
  the sqrt(T) regime of a fixed instance, with ``pl-bump`` for contrast (module docstring of
  ``synthetic_mdps.families.pl_curved``). ``scaling-smoke``: the same shape in minutes.
* ``corner-trap``: pl-quadratic's corner trap against ascent_init and beta (1 minute).
* ``testbed``: the regret study on an instance that can tell a good explorer from a policy
  that never explores: pl-curved with Bernoulli rewards and every optimum 0.7 away from the box
  centre the agents start at, 8 instances x 4 seeds per setting, K = 64,000 (the T study,
  every agent), theory mode under each reading of beta at K = 8000, and the d and H exponents
  on budget-scaled hard instances. ``testbed-smoke``: its shape in under 2 minutes of CPU.
  As an RL instance this test bed is
  a bandit in disguise (its diagnostics, ``synthetic_mdps.hardness``); it is kept as "a
  bandit-like instance".
* ``testbed-rl``: the T study on an RL instance, ``pl-rotated`` (the optimum depends on the
  state, the myopic policy and every fixed action lose about 10% of V*_1): Algorithm 3, the
  certified-argmax agent at J = 20 and 200, exact-posterior Thompson sampling (J = infinity),
  the bandit-only control, eps-greedy, greedy and random; 8 instances x 4 seeds, K = 64,000,
  exact-law sampler. ``testbed-rl-smoke``: its shape in minutes. ``testbed-rl-theory``:
  theory mode there under each reading of beta_K, K = 64,000.

* ``assumptions``: what Theorem C.10's two assumptions buy on the RL test bed: t* against
  Prop. C.3's value and the ascent's start rule, with the ascent's exact optimisation gap.
  ``assumptions-smoke``: its shape in minutes.

The scaling presets are written in ``presets_scaling``, the RL test bed's and the assumption
studies in ``presets_rl`` (their docstrings explain their choices).
"""

from __future__ import annotations

from .presets_rl import (ASSUMPTIONS, ASSUMPTIONS_SMOKE, TESTBED_RL, TESTBED_RL_MDP,
                         TESTBED_RL_REQUIRES, TESTBED_RL_SMOKE, TESTBED_RL_THEORY, RL_AGENTS,
                         sweep_header, theory_study)
from .presets_scaling import SCALING, SCALING_SMOKE
from .sweepfile import Sweep, load

SMOKE = """
name = "smoke"
seeds = 2
episodes = 60
[[study]]
name = "T"
mdp = [{ family = "pl-bump", n_states = 5, feature_dim = 4, horizon = 3 }]
agents = [{ agent = "lmc-lsvi", lmc_steps = 10, ascent_steps = 10 }, { agent = "random" }]
"""

# The bandit-like test bed's instance: pl-curved at d = 4 (one arc), S = 10, H = 5, Bernoulli
# rewards (so rewards stay in [0, 1], the theorem's setting) and every optimum about 0.7 from the
# box centre, where the agents start: the always-centre policy loses 6.2-9.4% of V*_1 per
# episode on mdp seeds 0-7 (0.198 per episode on average; tests/test_pl_curved.py checks >= 5%
# on each). As an RL instance it is a bandit in disguise (synthetic_mdps.hardness): a* is the
# same in every state, the myopic policy is optimal, and the best fixed action loses under 1%.
TESTBED_MDP = ('family = "pl-curved", feature_dim = 4, horizon = 5, optimum_offset = 0.7, '
               'reward_noise = "bernoulli"')
# beta = 1 / (2 s^2) (synthetic_mdps.noise: LMC's law is then the Bayesian posterior) with s^2 the
# targets' variance at the optimum: Bernoulli p(1 - p) = 0.24 plus the spread of V*_{h+1}(x'),
# under 1e-3, averaged over steps: s^2 = 0.244 on mdp seed 0, beta = 2.05, rounded to 2.
_TB_ALG3 = 'agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = 20, inverse_temperature = 2.0'
_TB_BASELINES = """
  { agent = "eps-greedy", ascent_steps = 20, label = "eps-greedy (0.1)" },
  { agent = "eps-greedy", ascent_steps = 20, epsilon = 0.0, label = "greedy (eps = 0)" },"""


def _testbed_t_study(more_agents: str = "", comment: str = "") -> str:
    """The test bed's T study: Algorithm 3 against the baselines that do not explore on
    purpose, then ``more_agents`` (TOML lines of agent entries)."""
    return f"""
[[study]]{comment}
name = "T"
mdp = [{{ {TESTBED_MDP} }}]
agents = [
  {{ {_TB_ALG3}, label = "Alg. 3 (beta = 2)" }},{_TB_BASELINES}{more_agents}
]
"""



QUICK = """
name = "quick"
description = "every theory figure at small scale"
seeds = 4
episodes = 800

[[study]]            # figure 1 and 5: regret against T, PL and multimodal families
name = "T"
mdp = [{ family = ["pl-bump", "multimodal"], horizon = 5 }]
agents = [
  { agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = 20, label = "lmc-lsvi (Alg. 3)" },
  { agent = "lsvi-ucb", ascent_steps = 20, ucb_scale = 0.01 },
  { agent = "eps-greedy", ascent_steps = 20 },
  { agent = "eps-ts", n_chains = 4, lmc_steps = 20, ascent_steps = 20 },
  { agent = "random" },
]

[[study]]            # figure 2: the exponent in d at fixed K and H
name = "d"
episodes = 400
mdp = [{ family = "pl-bump", feature_dim = [4, 8, 16], horizon = 5 }]
agents = [{ agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = 20, label = "lmc-lsvi (Alg. 3)" }]

[[study]]            # figure 2: the exponent in H at fixed K and d
name = "H"
episodes = 400
mdp = [{ family = "pl-bump", horizon = [3, 5, 10] }]
agents = [{ agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = 20, label = "lmc-lsvi (Alg. 3)" }]

[[study]]            # figure 3: the t* ablation against the certified argmax
name = "tstar"
episodes = 400
mdp = [{ family = "pl-bump", horizon = 5 }]
agents = [
  { agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = [0, 1, 3, 10, 30], ascent_init = "uniform", label = "lmc-lsvi" },
  { agent = "lmc-lsvi-exact", lmc_steps = 20 },
]

[[study]]            # figure 4: n parallel chains against one chain with a burn-in of n
name = "chains"
episodes = 400
mdp = [{ family = "pl-bump", horizon = 5 }]
agents = [
  { agent = "lmc-lsvi-optimistic", n_chains = [1, 4], lmc_steps = 5, ascent_steps = 20, label = "parallel" },
  { agent = "lmc-lsvi", lmc_steps = [5, 20], ascent_steps = 20, label = "burn-in" },
]
"""

PAPER = """
name = "paper"
description = "the full theory study"
seeds = 10
episodes = 4000

[[study]]            # theory mode needs the PL family (Prop. C.3's t* uses its constants)
name = "T-theory"
mdp = [{ family = "pl-bump", horizon = 10 }]
agents = [{ agent = "lmc-lsvi", mode = "theory", label = "lmc-lsvi theory" }]

[[study]]
name = "T"
mdp = [{ family = ["pl-bump", "multimodal", "random", "chain"], horizon = 10 }]
agents = [
  { agent = "lmc-lsvi", lmc_steps = 30, ascent_steps = 30, label = "lmc-lsvi (Alg. 3)" },
  { agent = "lmc-lsvi-exact", lmc_steps = 30 },
  { agent = "lsvi-ucb", ascent_steps = 30 },
  { agent = "eps-greedy", ascent_steps = 30 },
  { agent = "lmc-lsvi-optimistic", n_chains = 5, lmc_steps = 30, ascent_steps = 30 },
  { agent = "eps-ts", n_chains = 10, lmc_steps = 30, ascent_steps = 30 },
  { agent = "random" },
]

[[study]]
name = "d"
episodes = 2000
mdp = [{ family = "pl-bump", feature_dim = [4, 8, 16, 32], horizon = 10 }]
agents = [
  { agent = "lmc-lsvi", lmc_steps = 30, ascent_steps = 30, label = "lmc-lsvi (Alg. 3)" },
  { agent = "lsvi-ucb", ascent_steps = 30 },
  { agent = "eps-greedy", ascent_steps = 30 },
]

[[study]]
name = "H"
episodes = 2000
mdp = [{ family = "pl-bump", horizon = [5, 10, 20, 40] }]
agents = [
  { agent = "lmc-lsvi", lmc_steps = 30, ascent_steps = 30, label = "lmc-lsvi (Alg. 3)" },
  { agent = "lsvi-ucb", ascent_steps = 30 },
  { agent = "eps-greedy", ascent_steps = 30 },
]

[[study]]
name = "tstar"
episodes = 2000
mdp = [{ family = "pl-bump", horizon = 10 }]
agents = [
  { agent = "lmc-lsvi", lmc_steps = 30, ascent_steps = [0, 1, 2, 5, 10, 20, 50, 100], ascent_init = "uniform", label = "lmc-lsvi" },
  { agent = "lmc-lsvi-exact", lmc_steps = 30 },
]

[[study]]
name = "chains"
episodes = 2000
mdp = [{ family = "pl-bump", horizon = 10 }]
agents = [
  { agent = "lmc-lsvi-optimistic", n_chains = [1, 2, 4, 8], lmc_steps = 5, ascent_steps = 30, label = "parallel" },
  { agent = "lmc-lsvi", lmc_steps = [5, 10, 20, 40], ascent_steps = 30, label = "burn-in" },
]
"""

CORNER_TRAP = """
name = "corner-trap"
description = "pl-quadratic's corner trap against ascent_init and beta (pl_quadratic docstring)"
seeds = 4
episodes = 400
[[study]]
name = "trap"
mdp = [{ family = "pl-quadratic", horizon = 5 }]
agents = [
  { agent = "lmc-lsvi", lmc_sampler = "chain", lmc_steps = 20, ascent_steps = 20, inverse_temperature = [1.0, 10.0, 100.0], ascent_init = ["previous", "centre", "uniform"] },
  { agent = "lmc-lsvi", lmc_sampler = "chain", lmc_steps = 20, ascent_steps = 20, inverse_temperature = [1.0, 10.0, 100.0], ascent_init = "best-of-n", ascent_starts = 8 },
  { agent = "lmc-lsvi-exact", lmc_sampler = "chain", lmc_steps = 20 },
]
"""

TESTBED = sweep_header(
    "testbed", "the regret study on noisy far-optimum instances: T (every agent, K = 64,000), "
    "theory mode, d and H on budget-scaled hard instances", 4, 64000, 8) + "\n" + _testbed_t_study("""
  { agent = "random" },
  { agent = "lsvi-ucb", ascent_steps = 20, label = "lsvi-ucb (c = 0.05)" },
  { agent = "lmc-lsvi-optimistic", n_chains = 4, lmc_steps = 20, ascent_steps = 20, inverse_temperature = 2.0, label = "optimistic, 4 chains (beta = 2)" },
  { agent = "lmc-lsvi-exact", lmc_steps = 20, inverse_temperature = 2.0, label = "certified argmax (beta = 2)" },""",
                       "            # exponent in T and the crossover: Algorithm 3 first") + \
    theory_study(TESTBED_MDP, 8000, '["sqrt", "literal", "proof"]')

def _budget_studies(budgets, dims, horizons, instances="{ range = [0, 8] }"):
    """The d and H studies on ``lower-bound`` (its docstring): one study per budget K, with the
    family scaled for it (budget_episodes = episodes = K), so the reader sees the exponents
    at two budgets. beta = 4 / H ~ 1 / (2 s^2) with s^2 the targets' variance at the optimum
    (0.62, 1.5 and 3.3 at H = 5, 10, 20 on mdp seed 0: the goal transitions' spread of V*).
    One study per H (as the scaling presets do), so beta can follow H under one label."""
    agents = lambda H: (f'{{ agent = "lmc-lsvi", lmc_steps = 20, ascent_steps = 2, '
                        f'inverse_temperature = {4 / H!r}, label = "Alg. 3 (beta = 4/H)" }}, '
                        f'{{ agent = "eps-greedy", ascent_steps = 2, label = "eps-greedy (0.1)" }}')
    out = []
    for K in budgets:
        out.append(f"""
[[study]]            # exponent in d at fixed K = {K}, H = {horizons[0]}
name = "d"
episodes = {K}
mdp_seed = {instances}
mdp = [{{ family = "lower-bound", feature_dim = {list(dims)}, horizon = {horizons[0]}, budget_episodes = {K} }}]
agents = [{agents(horizons[0])}]
""")
        for H in horizons:
            out.append(f"""
[[study]]            # exponent in H at fixed K = {K}, d = {dims[0]}
name = "H"
episodes = {K}
mdp_seed = {instances}
mdp = [{{ family = "lower-bound", feature_dim = {dims[0]}, horizon = {H}, budget_episodes = {K} }}]
agents = [{agents(H)}]
""")
    return "".join(out)


TESTBED += _budget_studies((2000, 8000), (5, 9, 17), (5, 10, 20))

TESTBED_SMOKE = f"""
name = "testbed-smoke"
description = "the test bed's shape in under 2 minutes of CPU"
seeds = 2
episodes = 1000
mdp_seed = {{ range = [0, 2] }}
""" + _testbed_t_study() + theory_study(TESTBED_MDP, 300, '"sqrt"') + _budget_studies((400,), (5, 9), (5, 10), instances="{ range = [0, 2] }")

# What ``make demo`` runs: the RL test bed's T study at a small scale, with the agents that
# show what it tests (the learner, the two that do not explore on purpose, the one that ignores
# the future, and random).
DEMO = sweep_header(
    "demo", "Algorithm 3 against greedy, eps-greedy, the bandit-only control and random on the "
    "RL test bed's instances (pl-rotated, Bernoulli rewards)", 2, 4000, 2) + f"""
[[study]]
name = "T"
mdp = [{{ {TESTBED_RL_MDP} }}]
agents = [{"".join(line + chr(10) for line in RL_AGENTS.splitlines()
                   if "certified" not in line and "exact-posterior" not in line)}]
"""

PRESETS = {"smoke": SMOKE, "demo": DEMO, "quick": QUICK, "paper": PAPER, "scaling": SCALING,
           "scaling-smoke": SCALING_SMOKE, "corner-trap": CORNER_TRAP, "testbed": TESTBED,
           "testbed-smoke": TESTBED_SMOKE, "testbed-rl": TESTBED_RL,
           "testbed-rl-smoke": TESTBED_RL_SMOKE, "testbed-rl-theory": TESTBED_RL_THEORY,
           "assumptions": ASSUMPTIONS, "assumptions-smoke": ASSUMPTIONS_SMOKE}


def preset(name: str) -> Sweep:
    return load(PRESETS[name], where=f"preset {name}")

"""The scaling presets: ``scaling`` (Theorem C.10's exponents on ``pl-curved``, ``pl-bump``
for contrast) and ``scaling-smoke`` (the same shape in minutes), in the sweep-file format.

T is read along one run of K = 8000 episodes (the report fits
log-spaced episodes in [K/16, K]); tuned runs are prefix-consistent (chunking is fixed), so a
run of K contains the runs of every smaller K. Algorithm 3 runs tuned with fixed J = 20 LMC
steps and t* = 20 ascent steps (theory mode's J_k grows with kappa_k and k; its study is
capped and short). beta = 25 / H^2 (1 at H = 5) for Algorithm 3: the posterior spread must
match the value scale, which grows like H (chosen on a Bezier-curve prototype of pl-curved,
where at H = 20 beta = 1 trapped the agent, exponent 0.88 at K = 2000, and 1/16 gave 0.60; not
re-tuned on pl-curved); the tuned default "beta = 10" is also run at H = 5.
"""

# The scaling, scaling-smoke and corner-trap results committed under docs/ and in the README
# were drawn with the J-step chain, before the exact-law sampler (same law, other draws)
# became the default: these presets pin lmc_sampler = "chain" so that they reproduce them.
_ALG3 = 'agent = "lmc-lsvi", lmc_sampler = "chain", lmc_steps = 20, ascent_steps = 20'
_EPS = '{ agent = "eps-greedy", ascent_steps = 20, label = "eps-greedy (0.1)" }'


def _h_studies(horizons, episodes, agents_extra=""):
    """One study named "H" per horizon, so that beta = 25 / H^2 can follow H (the report
    buckets by label, so they form one exponent in H)."""
    out = []
    for H in horizons:
        out.append(f"""
[[study]]
name = "H"
episodes = {episodes}
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = {H} }}]
agents = [
  {{ {_ALG3}, inverse_temperature = {25 / H ** 2!r}, label = "Alg. 3 (beta = 25/H^2)" }},
  {_EPS},{agents_extra}
]
""")
    return "".join(out)


SCALING = f"""
name = "scaling"
description = "T, d and H exponents of Algorithm 3 on pl-curved (sqrt(T) regime), pl-bump for contrast"
seeds = 8
episodes = 8000

[[study]]            # exponent in T: one long run per agent; the baselines' rates are known
name = "T"
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = 5 }}]
agents = [
  {{ {_ALG3}, inverse_temperature = 1.0, label = "Alg. 3 (beta = 1)" }},
  {{ {_ALG3}, inverse_temperature = 10.0, label = "Alg. 3 (beta = 10)" }},
  {{ agent = "lmc-lsvi-optimistic", lmc_sampler = "chain", n_chains = 4, lmc_steps = 20, ascent_steps = 20, inverse_temperature = 1.0, label = "optimistic, 4 chains (beta = 1)" }},
  {{ agent = "lsvi-ucb", ascent_steps = 20, label = "lsvi-ucb (c = 0.05)" }},
  {_EPS},
  {{ agent = "eps-greedy", ascent_steps = 20, epsilon = 0.0, label = "greedy (eps = 0)" }},
  {{ agent = "random" }},
]

[[study]]            # contrast: pl-bump, where Algorithm 3's regret stops (README, quick preset)
name = "T"
mdp = [{{ family = "pl-bump", horizon = 5 }}]
agents = [{{ {_ALG3}, inverse_temperature = 1.0, label = "Alg. 3 (beta = 1)" }}, {_EPS}, {{ agent = "random" }}]

[[study]]            # exponent in d at fixed K and H: the hard part (m = (d - 1) // 3 arcs) grows with d
name = "d"
episodes = 2000
mdp = [{{ family = "pl-curved", feature_dim = [4, 8, 16, 32], horizon = 5 }}]
agents = [{{ {_ALG3}, inverse_temperature = 1.0, label = "Alg. 3 (beta = 1)" }}, {_EPS}]

[[study]]            # contrast: one arc (m = 1) whatever d; the extra coordinates are state coordinates
name = "d-one-arc"
episodes = 2000
mdp = [{{ family = "pl-curved", feature_dim = [8, 16, 32, 64], action_dim = 1, horizon = 5 }}]
agents = [{{ {_ALG3}, inverse_temperature = 1.0, label = "Alg. 3 (beta = 1)" }}]
{_h_studies((3, 5, 10, 20), 2000)}
[[study]]            # the same with beta fixed at 1 (25/H^2 over-explores at H = 20 on pl-curved)
name = "H-beta1"
episodes = 2000
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = [3, 5, 10, 20] }}]
agents = [{{ {_ALG3}, inverse_temperature = 1.0, label = "Alg. 3 (beta = 1)" }}]

[[study]]            # figure 3 on the new family
name = "tstar"
episodes = 2000
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = 5 }}]
agents = [
  {{ agent = "lmc-lsvi", lmc_sampler = "chain", lmc_steps = 20, ascent_steps = [0, 1, 3, 10, 30], ascent_init = "uniform", inverse_temperature = 1.0, label = "lmc-lsvi" }},
]

[[study]]            # figure 4 on the new family
name = "chains"
episodes = 2000
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = 5 }}]
agents = [
  {{ agent = "lmc-lsvi-optimistic", lmc_sampler = "chain", n_chains = [1, 4], lmc_steps = 5, ascent_steps = 20, inverse_temperature = 1.0, label = "parallel" }},
  {{ agent = "lmc-lsvi", lmc_sampler = "chain", lmc_steps = [5, 20], ascent_steps = 20, inverse_temperature = 1.0, label = "burn-in" }},
]

[[study]]            # theory mode under each reading of beta_K; J_k capped (recorded per episode)
name = "T-theory"
episodes = 1000
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = 5 }}]
agents = [{{ agent = "lmc-lsvi", lmc_sampler = "chain", mode = "theory", beta_rule = ["sqrt", "literal", "proof"], lmc_steps_max = 1000, label = "theory" }}]

# The certified-argmax agent last: its host callback makes it the slowest agent by far.
[[study]]
name = "tstar"
episodes = 2000
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = 5 }}]
agents = [{{ agent = "lmc-lsvi-exact", lmc_sampler = "chain", lmc_steps = 20, inverse_temperature = 1.0 }}]

[[study]]
name = "T"
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = 5 }}]
agents = [{{ agent = "lmc-lsvi-exact", lmc_sampler = "chain", lmc_steps = 20, inverse_temperature = 1.0, label = "lmc-lsvi-exact (beta = 1)" }}]
"""

SCALING_SMOKE = f"""
name = "scaling-smoke"
description = "the scaling study's shape in a few minutes"
seeds = 4
episodes = 3000

[[study]]
name = "T"
mdp = [{{ family = "pl-curved", feature_dim = 4, horizon = 5 }}, {{ family = "pl-bump", feature_dim = 4, horizon = 5 }}]
agents = [
  {{ {_ALG3}, inverse_temperature = 1.0, label = "Alg. 3 (beta = 1)" }},
  {_EPS},
  {{ agent = "random" }},
]

[[study]]
name = "d"
episodes = 300
mdp = [{{ family = "pl-curved", feature_dim = [4, 8], horizon = 5 }}]
agents = [{{ {_ALG3}, inverse_temperature = 1.0, label = "Alg. 3 (beta = 1)" }}]
{_h_studies((3, 5), 300)}"""

"""The paper's MuJoCo figures as ``lmclsvi train-sweep`` presets, written in the sweep-file
format (``pets.sweepfile``), so each is also a worked example of it.

Full presets, at the paper's budgets (``preset = "paper"``: Table 3 / Table 1 for the PETS
settings, MBPO's public per-environment configs for MBPO and PETS-MBPO, ``pets.hyperparameters``).
Where the paper is silent, the choice is said here and in the preset's description:

* ``fig1`` (PETS-MBPO vs MBPO, 5 seeds, "three continuous control tasks"): the paper does not
  name the tasks; we take the three of its PETS-MBPO/PETS-SAC table (Table 3): Hopper,
  HalfCheetah, Ant (Ant with MBPO's truncated observations, as MBPO trains it), each at MBPO's
  own budget (125k, 400k, 300k steps).
* ``fig2`` (PETS-SAC vs SAC, 5 seeds, three tasks): the same three tasks (full observations);
  the paper gives no SAC budget: 300k steps each.
* ``fig3`` (Walker2d, Ant, Humanoid; 8 seeds): GB-PETS-POMP (Adam ascent), GF-PETS-POMP (DBAS),
  POMP, and the baselines this package has (MBPO, SAC); the caption's other baselines are not
  implemented. 300k steps each (POMP's budgets are 150k-300k), truncated observations for Ant
  and Humanoid (POMP's).
* ``fig5a`` (PETS-MBPO on HalfCheetah, three values of n, 3 seeds): the paper does not give
  the three values; we take n = 1, 10 and 50 (50 is Table 3's HalfCheetah value), MBPO's
  HalfCheetah budget (400k).
* ``fig5b`` (n parallel chains vs one chain with a burn-in of n, Hopper, 3 seeds): the paper
  does not name the agent; we take PETS-MBPO, as in Figure 5a, with n = 10, MBPO's Hopper
  budget (125k).
* ``fig6`` (InvertedPendulum, Hopper, HalfCheetah; 8 seeds): PETS-POMP, POMP, MBPO, SAC at
  20k (InvertedPendulum, MBPO's config), 125k (Hopper) and 300k (HalfCheetah) steps.

Evaluation every 1000 steps with 10 episodes of the policy mean (a public fork's protocol,
REFERENCES.md), checkpoints every 10k steps.

``-reduced`` variants are sized for one 2-core machine in at most two hours each (``lmclsvi
train-sweep NAME-reduced --dry-run`` prints the projection from measured speeds): one short
task (InvertedPendulum-v5), small networks, a few seeds; they show the pipeline, not the
paper's effect sizes. The model-based ones keep MBPO's 100k model rollouts per round: with 10k
(an earlier version of these presets) MBPO showed no gain over SAC on InvertedPendulum, because
the 95% model share of each minibatch then comes from a buffer 10x smaller, each model
transition drawn ~61 times per round instead of ~6 (docs/deep-rl.md, MBPO section). With
these presets' 64x64 networks MBPO showed no lead even at 100k (fig1-reduced, 5 seeds). A preset that names an agent missing from ``pets.config.AGENTS`` (an
installation without it) is refused with one line.
"""
from __future__ import annotations

from .sweepfile import DeepSweep, load

__all__ = ["PRESETS", "preset"]

_EVAL = "eval_every = 1000\neval_episodes = 10\ncheckpoint_every = 10000\n"

FIG1 = f"""
name = "fig1"
description = "Figure 1: PETS-MBPO vs MBPO, 5 seeds, MBPO's budgets (tasks: Table 3's, chosen)"
seeds = 5
preset = "paper"
{_EVAL}
[[study]]
name = "Hopper"
env = "Hopper-v5"
agents = [{{ agent = "mbpo", label = "MBPO" }}, {{ agent = "pets-mbpo", label = "PETS-MBPO" }}]

[[study]]
name = "HalfCheetah"
env = "HalfCheetah-v5"
agents = [{{ agent = "mbpo", label = "MBPO" }}, {{ agent = "pets-mbpo", label = "PETS-MBPO" }}]

[[study]]
name = "Ant"
env = "AntTruncated-v5"
agents = [{{ agent = "mbpo", label = "MBPO" }}, {{ agent = "pets-mbpo", label = "PETS-MBPO" }}]
"""

FIG2 = f"""
name = "fig2"
description = "Figure 2: PETS-SAC vs SAC, 5 seeds, 300k steps (tasks and budget chosen)"
seeds = 5
preset = "paper"
steps = 300000
{_EVAL}
[[study]]
name = "tasks"
env = ["Hopper-v5", "HalfCheetah-v5", "Ant-v5"]
agents = [{{ agent = "sac", label = "SAC" }}, {{ agent = "pets-sac", label = "PETS-SAC" }}]
"""

_POMP_METHODS = """agents = [
  { agent = "pets-pomp", action_search = "adam", label = "GB-PETS-POMP" },
  { agent = "pets-pomp", action_search = "dbas", label = "GF-PETS-POMP" },
  { agent = "pomp", label = "POMP" },
  { agent = "mbpo", label = "MBPO" },
  { agent = "sac", label = "SAC" },
]"""

FIG3 = f"""
name = "fig3"
description = "Figure 3: PETS-POMP (GB, GF) vs POMP, MBPO, SAC; 8 seeds, 300k steps"
seeds = 8
preset = "paper"
steps = 300000
{_EVAL}
[[study]]
name = "tasks"
env = ["Walker2d-v5", "AntTruncated-v5", "HumanoidTruncated-v5"]
{_POMP_METHODS}
"""

FIG5A = f"""
name = "fig5a"
description = "Figure 5a: PETS-MBPO on HalfCheetah with n = 1, 10, 50 chains (values chosen); 3 seeds"
seeds = 3
preset = "paper"
{_EVAL}
[[study]]
name = "n"
env = "HalfCheetah-v5"
agents = [{{ agent = "pets-mbpo", label = "PETS-MBPO", n_chains = [1, 10, 50] }}]
"""

FIG5B = f"""
name = "fig5b"
description = "Figure 5b: n = 10 parallel chains vs one chain with a burn-in of 10, PETS-MBPO (chosen), Hopper; 3 seeds"
seeds = 3
preset = "paper"
{_EVAL}
[[study]]
name = "chains"
env = "Hopper-v5"
agents = [
  {{ agent = "pets-mbpo", n_chains = 10, label = "10 parallel chains" }},
  {{ agent = "pets-mbpo", n_chains = 1, burn_in = 10, label = "1 chain, burn-in 10" }},
]
"""

# Figure 6 pairs PETS-POMP (the GB variant) with the baselines: Figure 3's methods without GF.
_POMP_VS_BASELINES = _POMP_METHODS.replace(
    '  { agent = "pets-pomp", action_search = "dbas", label = "GF-PETS-POMP" },\n', ''
).replace("GB-PETS-POMP", "PETS-POMP")

FIG6 = f"""
name = "fig6"
description = "Figure 6: PETS-POMP vs POMP, MBPO, SAC on InvertedPendulum, Hopper, HalfCheetah; 8 seeds"
seeds = 8
preset = "paper"
{_EVAL}
[[study]]
name = "InvertedPendulum"
env = "InvertedPendulum-v5"
steps = 20000
{_POMP_VS_BASELINES}

[[study]]
name = "Hopper"
env = "Hopper-v5"
steps = 125000
{_POMP_VS_BASELINES}

[[study]]
name = "HalfCheetah"
env = "HalfCheetah-v5"
steps = 300000
{_POMP_VS_BASELINES}
"""

# The reduced variants: InvertedPendulum-v5, 64x64 networks, short budgets, few seeds.
_SMALL = """env = "InvertedPendulum-v5"
hidden = [64, 64]
eval_every = 500
eval_episodes = 5
checkpoint_every = 1000
"""
# The model-based reduced presets (MBPO's and POMP's model side) share these.
_SMALL_MBPO = _SMALL + """preset = "paper"
steps = 2500
learning_starts = 500
rollout_batch_size = 100000
model_hidden = [64, 64, 64, 64]
"""

FIG1_REDUCED = f"""
name = "fig1-reduced"
description = "reduced Figure 1: PETS-MBPO vs MBPO on InvertedPendulum-v5, 2500 steps, 64x64, 5 seeds"
seeds = 5
{_SMALL_MBPO}
[[study]]
name = "InvertedPendulum"
agents = [{{ agent = "mbpo", label = "MBPO" }}, {{ agent = "pets-mbpo", label = "PETS-MBPO" }}]
"""

FIG2_REDUCED = f"""
name = "fig2-reduced"
description = "reduced Figure 2: PETS-SAC vs SAC on InvertedPendulum-v5, 20k steps, 64x64, 5 seeds"
seeds = 5
preset = "paper"
steps = 20000
learning_starts = 1000
{_SMALL}
[[study]]
name = "InvertedPendulum"
agents = [{{ agent = "sac", label = "SAC" }}, {{ agent = "pets-sac", label = "PETS-SAC" }}]
"""

_POMP_REDUCED = """agents = [
  { agent = "pets-pomp", label = "PETS-POMP" },
  { agent = "pomp", label = "POMP" },
  { agent = "sac", label = "SAC" },
]"""

FIG3_REDUCED = f"""
name = "fig3-reduced"
description = "reduced Figure 3: PETS-POMP vs POMP and SAC on InvertedPendulum-v5, 2500 steps, 64x64, 2 seeds"
seeds = 2
{_SMALL_MBPO}
[[study]]
name = "InvertedPendulum"
{_POMP_REDUCED}
"""

FIG5A_REDUCED = f"""
name = "fig5a-reduced"
description = "reduced Figure 5a: PETS-MBPO with n = 1, 5, 10 chains on InvertedPendulum-v5, 2500 steps, 64x64, 3 seeds"
seeds = 3
{_SMALL_MBPO}
[[study]]
name = "n"
agents = [{{ agent = "pets-mbpo", label = "PETS-MBPO", n_chains = [1, 5, 10] }}]
"""

FIG5B_REDUCED = f"""
name = "fig5b-reduced"
description = "reduced Figure 5b: 5 parallel chains vs one with a burn-in of 5, PETS-MBPO on InvertedPendulum-v5, 2500 steps, 64x64, 3 seeds"
seeds = 3
{_SMALL_MBPO}
[[study]]
name = "chains"
agents = [
  {{ agent = "pets-mbpo", n_chains = 5, label = "5 parallel chains" }},
  {{ agent = "pets-mbpo", n_chains = 1, burn_in = 5, label = "1 chain, burn-in 5" }},
]
"""

FIG6_REDUCED = FIG3_REDUCED.replace('"fig3-reduced"', '"fig6-reduced"').replace(
    "reduced Figure 3", "reduced Figure 6")

# Exploration: tasks where an agent that stops exploring never sees the reward (pets.envs).
# SAC's entropy, PETS-SAC's Thompson actions (Adam and DBAS searches) and the ε-uniform control
# (eps-sac: a uniform random action with the same probability ε = 0.4 as PETS-SAC's Thompson
# action) at SAC's defaults with 64x64 networks, 10 seeds each. MountainCar at 40k steps (40
# episodes of 999 steps): the flag is +100 behind a hill that only a push sustained over
# many steps climbs; SparseReacher at 20k steps (400 episodes of 50): a reward a random arm
# finds now and then, which the agent must learn to reach again. DBAS draws M = 200 samples for
# 5 iterations, not Algorithm 2's 1000 for 15: these tasks have 1 and 2 action dimensions, not
# MuJoCo's 3-17, and the full search made DBAS the study's bottleneck. About 2 hours on 2 cores
# with 2 workers for the 80 runs.
_EXPLORATION_AGENTS = """agents = [
  { agent = "sac", label = "SAC" },
  { agent = "eps-sac", label = "eps-uniform SAC" },
  { agent = "pets-sac", action_search = "adam", label = "PETS-SAC (Adam)" },
  { agent = "pets-sac", action_search = "dbas", dbas_samples = 200, dbas_iterations = 5, label = "PETS-SAC (DBAS)" },
]"""

EXPLORATION = f"""
name = "exploration"
description = "Exploration: SAC, eps-uniform SAC, PETS-SAC (Adam, DBAS) on MountainCarContinuous-v0 (40k steps) and SparseReacher-v5 (20k steps), 64x64, 10 seeds"
seeds = 10
steps = 40000
learning_starts = 1000
hidden = [64, 64]
epsilon = 0.4
eval_every = 2000
eval_episodes = 10
checkpoint_every = 5000

[[study]]
name = "MountainCar"
env = "MountainCarContinuous-v0"
{_EXPLORATION_AGENTS}

[[study]]
name = "SparseReacher"
env = "SparseReacher-v5"
steps = 20000
eval_every = 1000
{_EXPLORATION_AGENTS}
"""

# The same grid at a size a test runs in minutes: both exploration tasks, 2 seeds.
EXPLORATION_SMOKE = f"""
name = "exploration-smoke"
description = "Exploration smoke test: the exploration agents on MountainCarContinuous-v0 and SparseReacher-v5, 1500 steps, 32x32, 1 seed"
seeds = 1
steps = 1500
learning_starts = 1000
hidden = [32, 32]
n_chains = 2
dbas_samples = 64
dbas_iterations = 3
epsilon = 0.4
eval_every = 500
eval_episodes = 1
checkpoint_every = 500

[[study]]
name = "tasks"
env = ["MountainCarContinuous-v0", "SparseReacher-v5"]
{_EXPLORATION_AGENTS}
"""


def _toml(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(map(_toml, value)) + "]"
    return repr(value)


def _all_arms_but(*keep: str) -> tuple[str, ...]:
    """The labels of ``pets.calibration.ARMS`` other than ``keep`` (to skip them)."""
    from .calibration import ARMS
    return tuple(label for label, _ in ARMS if label not in keep)


def _arm_entries(skip=()) -> str:
    from .calibration import ARMS
    rows = [", ".join([f"{k} = {_toml(v)}" for k, v in fields.items()] + [f"label = {_toml(label)}"])
            for label, fields in ARMS if label not in skip]
    return "agents = [\n" + "".join(f"  {{ {r} }},\n" for r in rows) + "]"


# The exploration study across MountainCar engine powers (pets.calibration, docs/deep-rl.md):
# every arm of pets.calibration.ARMS (SAC, the OU positive control, eps-uniform, held
# eps-uniform, PETS-SAC with Adam and DBAS, PETS-SAC with one chain per episode) at three powers
# where the OU control's first-episode flag rate, measured without learning, spans about 90%
# (0.0022) to 20% (0.0010); the eps = 0.8 variant at the middle (calibration) level only. Same
# SAC hyperparameters for every arm (64x64, SAC's defaults); 20 seeds, 30k steps (30 episodes
# of 999 steps), evaluations of 5 episodes every 5k steps. Outcomes: paper_figures.
# exploration_outcomes (first-hit survival, any-hit fraction with Wilson intervals).
POWER_LEVELS = (0.0022, 0.0015, 0.0010)
CALIBRATION_LEVEL = 0.0015


def _power_studies() -> str:
    out = []
    for power in POWER_LEVELS:
        skip = () if power == CALIBRATION_LEVEL else ("eps-uniform 0.8",)
        out.append(f'[[study]]\nname = "power-{power:.4f}"\npower = {power!r}\n'
                   f"{_arm_entries(skip)}\n")
    return "\n".join(out)


_POWER_HEADER = """seeds = 20
env = "MountainCarContinuous-v0"
steps = 30000
learning_starts = 1000
hidden = [64, 64]
eval_every = 5000
eval_episodes = 5
checkpoint_every = 5000
"""

EXPLORATION_POWER = f"""
name = "exploration-power"
description = "Exploration across MountainCar engine powers 0.0022 / 0.0015 / 0.0010: SAC, SAC + OU (positive control), eps-uniform, held eps-uniform, PETS-SAC (Adam, DBAS), PETS-SAC one chain per episode; 64x64, 30k steps, 20 seeds"
{_POWER_HEADER}
{_power_studies()}"""

# The study's gate: the positive control alone at the easiest level, its 20 seeds at the study's
# settings (the same run ids as in exploration-power, so the study reuses them). If SAC + OU
# solves fewer than 80% of seeds there, the study cannot tell arms apart at this budget.
_POSITIVE_CONTROL = "SAC + OU (0.15, 0.3)"
EXPLORATION_POWER_GATE = f"""
name = "exploration-power-gate"
description = "The exploration-power study's gate: SAC + OU (the positive control) at engine power {max(POWER_LEVELS)}, 64x64, 30k steps, 20 seeds"
{_POWER_HEADER}
[[study]]
name = "power-{max(POWER_LEVELS):.4f}"
power = {max(POWER_LEVELS)!r}
{_arm_entries(_all_arms_but(_POSITIVE_CONTROL))}
"""

# The same arms at a size a test runs in minutes: one level, 1 seed, 1500 steps, 32x32, 2 chains.
EXPLORATION_POWER_SMOKE = f"""
name = "exploration-power-smoke"
description = "Exploration-power smoke test: every arm at power 0.0022, 1500 steps, 32x32, 2 chains, 1 seed"
seeds = 1
env = "MountainCarContinuous-v0"
steps = 1500
learning_starts = 1000
hidden = [32, 32]
n_chains = 2
eval_every = 500
eval_episodes = 1
checkpoint_every = 500

[[study]]
name = "power-0.0022"
power = 0.0022
{_arm_entries()}
"""

# The theory side's RL test bed as a deep task (pets.envs "LinearMDPTestbed-v0": pl-rotated
# instance 0, Bernoulli rewards, 5-step episodes): SAC, the OU positive control and PETS-SAC
# (Adam) at the exploration arms' settings (pets.calibration.ARMS, 64x64), 10 seeds, 10k steps
# (2000 episodes). Every evaluation scores the deterministic policy by its exact regret
# (pets.loop.evaluate), which paper_figures.testbed_deep draws beside Algorithm 3's exact
# regret on the same instance and episodes.
_TESTBED_ARMS = ("SAC", "SAC + OU (0.15, 0.3)", "PETS-SAC (Adam)")


def _testbed_deep(name: str, description: str, seeds: int, steps: int, every: int,
                  hidden: str) -> str:
    skip = _all_arms_but(*_TESTBED_ARMS)
    return f"""
name = "{name}"
description = "{description}"
seeds = {seeds}
env = "LinearMDPTestbed-v0"
steps = {steps}
learning_starts = 500
hidden = {hidden}
eval_every = {every}
eval_episodes = 1
checkpoint_every = {every * 4}

[[study]]
name = "testbed"
{_arm_entries(skip)}
"""


TESTBED_DEEP = _testbed_deep(
    "testbed-deep", "The RL test bed (pl-rotated, Bernoulli rewards) as a deep task: SAC, SAC + "
    "OU, PETS-SAC (Adam), 64x64, 10k steps = 2000 episodes, 10 seeds, scored by exact regret",
    10, 10000, 500, "[64, 64]")
TESTBED_DEEP_SMOKE = _testbed_deep(
    "testbed-deep-smoke", "testbed-deep smoke test: 1 seed, 800 steps, 32x32", 1, 800, 200,
    "[32, 32]")

PRESETS = {"fig1": FIG1, "fig2": FIG2, "fig3": FIG3, "fig5a": FIG5A, "fig5b": FIG5B,
           "fig6": FIG6, "fig1-reduced": FIG1_REDUCED, "fig2-reduced": FIG2_REDUCED,
           "fig3-reduced": FIG3_REDUCED, "fig5a-reduced": FIG5A_REDUCED,
           "fig5b-reduced": FIG5B_REDUCED, "fig6-reduced": FIG6_REDUCED,
           "exploration": EXPLORATION, "exploration-smoke": EXPLORATION_SMOKE,
           "exploration-power": EXPLORATION_POWER,
           "exploration-power-smoke": EXPLORATION_POWER_SMOKE,
           "exploration-power-gate": EXPLORATION_POWER_GATE, "testbed-deep": TESTBED_DEEP,
           "testbed-deep-smoke": TESTBED_DEEP_SMOKE}


def preset(name: str) -> DeepSweep:
    """The preset ``name`` as a ``DeepSweep`` (a one-line ``SweepFileError`` if it names an
    agent this installation does not have)."""
    return load(PRESETS[name], where=f"preset {name}")

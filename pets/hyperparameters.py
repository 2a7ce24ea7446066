"""The paper's hyperparameters, per agent and environment: what ``preset = "paper"`` sets
(App. B.2 and the base agents' published configs). The sweeps that reproduce figures are
``pets.sweep_presets``; the theory side's sweeps are ``lmclsvi.presets``.

Each row of the deep-agent table names its preset here (``pets.agents.DeepAgent.paper``): a
function ``preset(env) -> (overrides {field: value}, sources {field: "table / default"})``
(``pets.config.paper_preset(agent, env)`` looks it up; a ValueError names an env the paper
has no values for). The paper gives ε, n (posterior samples), gradient-ascent steps and the
ascent learning rate η':

* the PETS-SAC table (Table 3; its caption placement is ambiguous, REFERENCES.md says it may
  be PETS-MBPO's): HalfCheetah 0.8 / 50 / 100 / 0.01, Ant 0.4 / - / 40 / 0.01,
  Hopper 0.4 / - / 40 / 0.01;
* the PETS-POMP table (Table 1), used for the environments Table 3 does not list:
  InvertedPendulum 0.6 / - / 40 / 0.002, Walker2d 0.3 / - / 100 / 0.01,
  Humanoid 0.8 / - / 100 / 0.05 (and HalfCheetah 0.8 / 50 / 100 / 0.01, Ant 0.3 / 10 / 60
  / 0.05, Hopper 0.8 / 10 / 50 / 0.005 for completeness).

Blank cells ("-") are missing in the paper: n is filled with ``DEFAULT_N_CHAINS = 10`` (the
value the paper gives for Ant and Hopper in Table 1). ε stays constant: the paper does not
describe a decay (a public fork decays it; use ``epsilon_decay_until`` for that). The DBAS
settings are Algorithm 2's M = 1000, q = 0.9 and 15 iterations (the middle of "10-20").
The truncated-observation variants take their base environment's row.

MBPO and PETS-MBPO (``MBPO_PAPER``) take MBPO's public per-environment configs
(``jannerm/mbpo``, ``examples/config/<env>/0.py``; REFERENCES.md): SAC updates per step G,
target entropy, rollout schedule, model retrain frequency, epoch length, model width, the
model buffer's retained epochs and the budget. Humanoid's config says schedule (20, 300, 1,
20) and 5 retained epochs (a description elsewhere says k_max 25; we follow the config file), and
MBPO trains it on truncated observations (``HumanoidTruncated-v5``; Ant likewise).
InvertedPendulum's config: epochs of 250 steps, G = 10, target entropy -0.05, k = 1, 500
initial exploration steps, 20k steps. PETS-MBPO's Thompson / chain values come from the
table whose caption is ambiguous (Table 3 above): its HalfCheetah, Ant and Hopper rows
are read as PETS-MBPO's (it is most likely that system's table; the PETS-SAC
preset reads it the same way, so both agents get identical PETS values); the other
environments take Table 1's rows, as for PETS-SAC.

POMP and PETS-POMP (``POMP_PAPER``) take POMP's published training values (REFERENCES.md,
"POMP as published": G = 10, 5000 start steps, real ratio 0.05, 100k rollouts of length 1
every 250 steps, 25 for Humanoid, H = 4 planning and policy-loss steps, 3 for Humanoid) and
the budgets of the PETS fork of POMP's code (Hopper, Walker2d, HalfCheetah, Ant 250k,
Humanoid 201k; InvertedPendulum, not listed there, MBPO's 20k). PETS-POMP's ε, n, ascent
steps and learning rate are Table 1's (the PETS-POMP table) for every environment, blanks
n = 10. Not in our references, left at their defaults: the per-environment maximum
line-search step (POMP "10-50"; ``plan_step_max`` 10) and the target entropy (-|A|).
"""
from __future__ import annotations

from typing import NamedTuple, Optional

__all__ = ["PRESETS", "DEFAULT_N_CHAINS", "Row", "PAPER_TABLES", "MBPO_PAPER", "POMP_PAPER",
           "none", "pets_sac", "epsilon_only", "mbpo", "pets_mbpo", "pomp", "pets_pomp"]

DEFAULT_N_CHAINS = 10
PRESETS = ("paper",)


class Row(NamedTuple):
    """One column of a paper table: ε, n (None = blank), ascent steps, ascent lr."""

    epsilon: float
    n_chains: Optional[int]
    n_grad_steps: int
    grad_lr: float


PAPER_TABLES: dict[str, dict[str, Row]] = {
    "table1-pets-pomp": {
        "InvertedPendulum": Row(0.6, None, 40, 0.002),
        "Walker2d": Row(0.3, None, 100, 0.01),
        "HalfCheetah": Row(0.8, 50, 100, 0.01),
        "Ant": Row(0.3, 10, 60, 0.05),
        "Humanoid": Row(0.8, None, 100, 0.05),
        "Hopper": Row(0.8, 10, 50, 0.005),
    },
    "table3-pets-sac": {
        "HalfCheetah": Row(0.8, 50, 100, 0.01),
        "Ant": Row(0.4, None, 40, 0.01),
        "Hopper": Row(0.4, None, 40, 0.01),
    },
}

_MBPO_COMMON = {"real_ratio": 0.05, "rollout_batch_size": 100_000, "ensemble_size": 7,
                "elites": 5}
MBPO_PAPER: dict[str, dict] = {
    "Hopper": {"gradient_steps": 20, "target_entropy": -1.0, "rollout_schedule": (20, 150, 1, 15),
               "model_train_freq": 250, "epoch_length": 1000, "steps": 125_000},
    "Walker2d": {"gradient_steps": 20, "target_entropy": -3.0,
                 "rollout_schedule": (20, 150, 1, 1), "model_train_freq": 250,
                 "epoch_length": 1000, "steps": 300_000},
    "HalfCheetah": {"gradient_steps": 40, "target_entropy": -3.0,
                    "rollout_schedule": (20, 150, 1, 1), "model_train_freq": 250,
                    "epoch_length": 1000, "steps": 400_000},
    "Ant": {"gradient_steps": 20, "target_entropy": -4.0, "rollout_schedule": (20, 100, 1, 25),
            "model_train_freq": 250, "epoch_length": 1000, "steps": 300_000},
    "Humanoid": {"gradient_steps": 20, "target_entropy": -2.0,
                 "rollout_schedule": (20, 300, 1, 20), "model_train_freq": 1000,
                 "epoch_length": 1000, "model_retain_epochs": 5,
                 "model_hidden": (400, 400, 400, 400), "steps": 300_000},
    "InvertedPendulum": {"gradient_steps": 10, "target_entropy": -0.05,
                         "rollout_schedule": (1, 15, 1, 1), "model_train_freq": 250,
                         "epoch_length": 250, "learning_starts": 500, "steps": 20_000},
}

DBAS_PAPER = {"dbas_samples": 1000, "dbas_quantile": 0.9, "dbas_iterations": 15}

# POMP as published (REFERENCES.md, "POMP as published"): 10 updates per step, 5000 start
# steps, real ratio 0.05, 100k model rollouts of length 1 every 250 steps (25 for Humanoid),
# ensemble 7 / 5, H = 4 (3 for Humanoid) for the planner and the policy loss. Budgets: the
# PETS fork's per-environment steps (REFERENCES.md); InvertedPendulum is not listed there,
# so it takes MBPO's 20k.
_POMP_COMMON = {"gradient_steps": 10, "learning_starts": 5000, "real_ratio": 0.05,
                "rollout_batch_size": 100_000, "model_train_freq": 250,
                "rollout_schedule": (0, 1, 1, 1), "ensemble_size": 7, "elites": 5,
                "plan_horizon": 4, "actor_horizon": 4}
POMP_PAPER: dict[str, dict] = {
    "Hopper": {"steps": 250_000},
    "Walker2d": {"steps": 250_000},
    "HalfCheetah": {"steps": 250_000},
    "Ant": {"steps": 250_000},
    "Humanoid": {"steps": 201_000, "plan_horizon": 3, "actor_horizon": 3,
                 "rollout_schedule": (0, 1, 25, 25), "model_hidden": (400, 400, 400, 400)},
    "InvertedPendulum": {"steps": 20_000},
}


def _base(env: str) -> str:
    name = env.split("-")[0]
    return name.replace("Truncated", "")


def none(env: str) -> tuple[dict, dict]:
    """SAC's row: an empty preset (its defaults are the usual ones)."""
    return {}, {}


def pets_sac(env: str) -> tuple[dict, dict]:
    """PETS-SAC: ε, n, ascent steps and learning rate of Table 3 where it lists ``env``, else
    of Table 1, and Algorithm 2's DBAS settings."""
    base = _base(env)
    table = "table3-pets-sac" if base in PAPER_TABLES["table3-pets-sac"] else "table1-pets-pomp"
    if base not in PAPER_TABLES[table]:
        raise ValueError(f"no paper preset for env {env!r}")
    row = PAPER_TABLES[table][base]
    over = {"epsilon": row.epsilon, "n_grad_steps": row.n_grad_steps, "grad_lr": row.grad_lr,
            "n_chains": row.n_chains or DEFAULT_N_CHAINS, **DBAS_PAPER}
    src = {k: table for k in ("epsilon", "n_grad_steps", "grad_lr")}
    src["n_chains"] = table if row.n_chains else f"default {DEFAULT_N_CHAINS} (blank in {table})"
    src.update({k: "Algorithm 2" for k in DBAS_PAPER})
    return over, src


def epsilon_only(env: str) -> tuple[dict, dict]:
    """eps-sac: PETS-SAC's ε alone, so that both take as many ε actions."""
    over, src = pets_sac(env)
    return {"epsilon": over["epsilon"]}, {"epsilon": src["epsilon"]}


def mbpo(env: str) -> tuple[dict, dict]:
    """MBPO: ``MBPO_PAPER``'s row of ``env``."""
    base = _base(env)
    if base not in MBPO_PAPER:
        raise ValueError(f"no MBPO preset for env {env!r}")
    over = {**_MBPO_COMMON, **MBPO_PAPER[base]}
    return over, {k: f"MBPO config {base}" for k in over}


def pets_mbpo(env: str) -> tuple[dict, dict]:
    """PETS-MBPO: MBPO's row and PETS-SAC's Thompson and chain values."""
    over, src = mbpo(env)
    pets_over, pets_src = pets_sac(env)
    return {**over, **pets_over}, {**src, **pets_src}


def pomp(env: str) -> tuple[dict, dict]:
    """POMP: ``POMP_PAPER``'s row of ``env``."""
    base = _base(env)
    if base not in POMP_PAPER:
        raise ValueError(f"no POMP preset for env {env!r}")
    over = {**_POMP_COMMON, **POMP_PAPER[base]}
    return over, {k: f"POMP paper {base}" for k in over}


def pets_pomp(env: str) -> tuple[dict, dict]:
    """PETS-POMP: POMP's row, Table 1's (the PETS-POMP table's) ε, n, ascent steps and
    learning rate, and Algorithm 2's DBAS settings."""
    over, src = pomp(env)
    base = _base(env)
    row = PAPER_TABLES["table1-pets-pomp"][base]  # Table 1 is PETS-POMP's
    over.update({"epsilon": row.epsilon, "n_grad_steps": row.n_grad_steps,
                 "grad_lr": row.grad_lr, "n_chains": row.n_chains or DEFAULT_N_CHAINS,
                 **DBAS_PAPER})
    src.update({k: "table1-pets-pomp" for k in ("epsilon", "n_grad_steps", "grad_lr")})
    src["n_chains"] = ("table1-pets-pomp" if row.n_chains
                       else f"default {DEFAULT_N_CHAINS} (blank in table1-pets-pomp)")
    src.update({k: "Algorithm 2" for k in DBAS_PAPER})
    return over, src

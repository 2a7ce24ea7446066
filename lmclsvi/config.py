"""``AgentConfig``: which agent, in which mode, with which constants (frozen, validated).

Theory mode fixes every constant to the paper's (Theorem C.10, Lemma C.5, Prop. C.3; see
``theory``); setting a tuned-only field in theory mode is an error rather than silently
ignored. Tuned mode takes each constant as a parameter, ``None`` meaning "the paper's rule".
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Union

from lab import validation as v
from .action_search import INITS, METHODS, ActionSearchConfig
from .agents import AGENT_KINDS, AGENTS
from .theory import BETA_RULES
from lab.validation import ConfigError  # lmclsvi.ConfigError, the one class

MODES = ("theory", "tuned")
LMC_SAMPLERS = ("exact-law", "chain", "posterior")
# The samplers that run J steps of Eq. 11 from a warm start with a step size (the posterior
# draw has neither, so eta_k, J_k and the stability limit do not apply to it).
STEP_SAMPLERS = ("exact-law", "chain")
# Fields that theory mode sets itself (the paper's constants).
THEORY_FIXED = ("regularization", "lmc_step_size", "lmc_steps", "inverse_temperature",
                "ascent_steps", "ascent_step_size")
# The fields that shape the compiled program (runner): every other field only changes the
# numbers passed to it (backward_pass.Constants), so configs differing only there share one program.
# The ascent's start rule, step and Adam's step are numbers of the program (backward_pass.Constants):
# only "best-of-n" with several starts changes its shapes.
PROGRAM_FIELDS = ("agent", "lmc_sampler", "n_chains", "ascent_method", "ascent_starts")
# What tuned mode uses for a field left at None (theory mode uses the paper's rules instead).
TUNED_DEFAULTS = {"regularization": 1.0, "inverse_temperature": 10.0, "ascent_steps": 50}
# ``ascent_steps = PROP_C3`` in tuned mode: t* by Prop. C.3's rule for the instance's L / mu
# (the theory mode's t*), with every other constant tuned.
PROP_C3 = "prop-c3"


@dataclasses.dataclass(frozen=True)
class AgentConfig:
    """One agent's settings. ``None`` means the paper's rule for that constant, except where
    a field says what tuned mode uses instead.

    Attributes:
        agent: one of ``AGENTS``; ``lmc-lsvi`` is Algorithm 3.
        mode: "theory" (the paper's constants) or "tuned" (every constant a parameter).
        regularization: lambda of Eq. 17 (> 0); None: 1 (the theory value, in both modes).
        lmc_step_size: eta (> 0); None: eta_k = 1 / (4 lambda_max(Lambda_h^k)) (Thm. C.10).
        lmc_steps: J (integer >= 1); None: J_k = ceil(2 kappa_k log(4 H K d)) (Thm. C.10).
        lmc_sampler: how the J LMC steps of lines 6-9 are drawn, for every LMC agent:
            "exact-law" (the default) draws w^{k,J} from the J-step chain's exact Gaussian law
            given the warm start (``lmc.exact_run``: one eigendecomposition of Lambda_h^k, a
            cost that does not depend on J); "chain" runs the J steps of Eq. 11
            (``lmc.run``). Same law (tested, and ``lmclsvi check``), different draws;
            "posterior" is J = infinity: a fresh draw from the target law N(w_hat, (2 beta
            Lambda)^-1) every episode (``lmc.posterior_draw``; exact-posterior Thompson
            sampling; no warm start, the step size and J play no part). The
            default is exact-law because under the paper's rule J_k grows with kappa_k, i.e.
            with k, so the chain makes every episode slower than the last, and theory
            mode's J_k (thousands) costs it what J = 1 does.
        lmc_steps_max: cap on J_k under the paper's rule (integer >= 1); an episode that
            hits it is recorded (``diagnostics['lmc_capped']``).
        inverse_temperature: beta (> 0); None: the theory beta_K (``theory.inverse_temperature``)
            in theory mode, 10 in tuned mode.
        delta: failure probability of Thm. C.10, in (1/(2 sqrt(2 e pi)), 1) (the paper's range).
        beta_rule: how theory mode reads "1/beta_K = O~(H sqrt(d))" (see ``theory``):
            "sqrt" (1/sqrt(beta) = H sqrt(d) C_delta), "literal" (1/beta = H sqrt(d) C_delta)
            or "proof" (1/sqrt(beta) = 10 H sqrt(d) C_delta + 8/3, the proof's value).
        ascent_method: "gradient" (projected gradient ascent, Eq. 24) or "adam".
        ascent_steps: t* (integer >= 0), or "prop-c3" in tuned mode: Prop. C.3's t* per step
            for the instance's L / mu, capped at ascent_steps_max (needs the family's PL
            constants, like theory mode); None: Prop. C.3's t* in theory mode (often 0, see
            ``theory``), 50 in tuned mode.
        ascent_steps_max: cap on the Prop. C.3 t* (integer >= 0).
        ascent_step_size: gradient step (> 0); None: 1/L from the family's analytic L;
            1.0 is the paper's unit step of Eq. 24.
        ascent_init: "centre", "uniform", "previous" (last episode's action) or "best-of-n".
        ascent_starts: starts per state for "best-of-n" (integer >= 1).
        adam_learning_rate: Adam's step (> 0), for ascent_method="adam".
        n_chains: parallel LMC chains (integer >= 1): the n of Thm. C.11 for
            ``lmc-lsvi-optimistic``, the posterior samples of ``eps-ts``.
        epsilon: exploration probability of ``eps-greedy`` / ``eps-ts``, in [0, 1].
        ucb_scale: c in beta_UCB = c d H sqrt(log(3 d H K)) for ``lsvi-ucb`` (> 0).
    """

    agent: str = "lmc-lsvi"
    mode: str = "tuned"
    regularization: Optional[float] = None
    lmc_step_size: Optional[float] = None
    lmc_steps: Optional[int] = None
    lmc_sampler: str = "exact-law"
    lmc_steps_max: int = 100_000
    inverse_temperature: Optional[float] = None
    delta: float = 0.5
    beta_rule: str = "sqrt"
    ascent_method: str = "gradient"
    ascent_steps: Union[int, str, None] = None
    ascent_steps_max: int = 1000
    ascent_step_size: Optional[float] = None
    ascent_init: str = "previous"
    ascent_starts: int = 1
    adam_learning_rate: float = 0.05
    n_chains: int = 1
    epsilon: float = 0.1
    ucb_scale: float = 0.05

    def __post_init__(self):
        v.choice("", "agent", self.agent, AGENTS)
        v.choice("", "mode", self.mode, MODES)
        v.choice("", "ascent_method", self.ascent_method, METHODS)
        v.choice("", "ascent_init", self.ascent_init, INITS)
        v.choice("", "beta_rule", self.beta_rule, BETA_RULES)
        v.choice("", "lmc_sampler", self.lmc_sampler, LMC_SAMPLERS)
        v.positive("", "regularization", self.regularization, optional=True)
        v.positive("", "lmc_step_size", self.lmc_step_size, optional=True)
        v.integer("", "lmc_steps", self.lmc_steps, 1, optional=True)
        v.integer("", "lmc_steps_max", self.lmc_steps_max, 1)
        v.positive("", "inverse_temperature", self.inverse_temperature, optional=True)
        lo = 1.0 / (2.0 * math.sqrt(2.0 * math.e * math.pi))
        v.in_range("", "delta", self.delta, lo, 1.0, lo_open=True, hi_open=True,
                   shown=f"({lo:.4f}, 1)", why="(Theorem C.10)")
        t_star = self.ascent_steps
        if t_star != PROP_C3 and t_star is not None and not (
                isinstance(t_star, int) and not isinstance(t_star, bool) and t_star >= 0):
            raise ConfigError(f"ascent_steps must be an integer >= 0, {PROP_C3!r} (Prop. C.3's "
                              f"t*) or None, got {t_star!r}")
        v.integer("", "ascent_steps_max", self.ascent_steps_max, 0)
        v.positive("", "ascent_step_size", self.ascent_step_size, optional=True)
        v.integer("", "ascent_starts", self.ascent_starts, 1)
        if self.ascent_init != "best-of-n" and self.ascent_starts != 1:
            raise v.ConfigError(f"ascent_starts must be 1 unless ascent_init is 'best-of-n', "
                                f"got {self.ascent_starts}")
        v.positive("", "adam_learning_rate", self.adam_learning_rate)
        v.integer("", "n_chains", self.n_chains, 1)
        v.in_range("", "epsilon", self.epsilon, 0, 1)
        v.positive("", "ucb_scale", self.ucb_scale)
        if self.mode == "theory":
            for name in THEORY_FIXED:
                if getattr(self, name) is not None:
                    raise v.ConfigError(f"{name} is fixed by mode='theory' (the paper's "
                                        f"constant); use mode='tuned' to set it")
            if self.ascent_method != "gradient":
                raise v.ConfigError("ascent_method must be 'gradient' in mode='theory' "
                                    "(Prop. C.3 is about gradient ascent)")

    @property
    def prop_c3_ascent(self) -> bool:
        """Whether t* follows Prop. C.3's rule (theory mode, or ``ascent_steps="prop-c3"``)."""
        return self.mode == "theory" or self.ascent_steps == PROP_C3

    def tuned(self, name: str):
        """Tuned mode's value of ``name``: the field, or ``TUNED_DEFAULTS[name]`` if None."""
        value = getattr(self, name)
        return TUNED_DEFAULTS[name] if value is None else value

    def program_config(self) -> "AgentConfig":
        """This config with every field outside ``PROGRAM_FIELDS`` at its default: all that
        the compiled program of a run depends on (the rest are its arguments)."""
        fields = {name: getattr(self, name) for name in PROGRAM_FIELDS}
        if self.ascent_starts > 1:
            fields["ascent_init"] = "best-of-n"
        return AgentConfig(**fields)

    def search_config(self) -> ActionSearchConfig:
        """The action-search settings of this config (t* is passed per step)."""
        return ActionSearchConfig(method=self.ascent_method, num_steps=0,
                                  step_size=self.ascent_step_size, init=self.ascent_init,
                                  n_starts=self.ascent_starts,
                                  learning_rate=self.adam_learning_rate)

    def replace(self, **changes) -> "AgentConfig":
        return dataclasses.replace(self, **changes)


def check_theory_applies(mdp, cfg: AgentConfig) -> None:
    """Refuse theory mode, or ``ascent_steps="prop-c3"``, where Prop. C.3's t* does not
    exist: a family without analytic PL constants (``mdp.feature_map.claims_pl``). Needs no
    planning, so a sweep file checks it before any store is created;
    ``runner.resolve_constants`` checks it again for the API."""
    ascends = AGENT_KINDS[cfg.agent].ascends
    if cfg.ascent_steps == PROP_C3 and not mdp.feature_map.claims_pl and ascends:
        raise ConfigError(
            f"ascent_steps={PROP_C3!r} needs a family with analytic PL constants (one whose "
            f"features claim PL), got {mdp.family!r}; give ascent_steps an integer >= 0")
    if cfg.mode == "theory" and not mdp.feature_map.claims_pl and ascends:
        raise ConfigError(
            f"mode='theory' needs Prop. C.3's t*, i.e. a family with analytic PL constants "
            f"(pl-bump, pl-quadratic, pl-curved), got {mdp.family!r}; use mode='tuned' with "
            f"ascent_steps")

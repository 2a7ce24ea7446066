"""Observation noise on rewards, the same for every family: ``reward_noise``.

The MDP's reward is ``r_h(x, a) = phi(x, a)^T theta_h``; what an agent *observes* after acting
can be that mean plus noise, set by one option every family takes (``make(...,
reward_noise=SPEC)``, a sweep file's ``reward_noise = "SPEC"``, ``--reward-noise SPEC``):

* ``"none"`` (the default): the observed reward is the mean, as before;
* ``"bernoulli"``: the observed reward is 1 with probability phi^T theta_h, else 0. Since
  phi^T theta_h is in [0, 1] this is a valid reward law with the same mean, rewards stay in
  {0, 1}, and the MDP is still a linear MDP with bounded rewards: the setting Theorem C.10 is
  stated for (per-step rewards in [0, 1], targets r + V in [0, H], which is what Lemma C.5's
  C_delta uses). Its noise variance is p(1 - p) <= 1/4;
* ``"gaussian:SIGMA"``: the mean plus N(0, SIGMA^2), SIGMA >= 0 finite. Unbounded rewards are
  NOT covered by the theorem as stated (bounded rewards); its self-normalised concentration
  step holds for SIGMA-sub-Gaussian noise with the range replaced by SIGMA, so the rate reads
  over, the constant C_delta does not. ``gaussian:0`` observes the mean, like ``none``.

Regret stays the exact expected regret V*_1 - V^pi_1: noise with mean zero leaves every V* and
V^pi unchanged (they are computed from theta, never from observed rewards).

The noise draws come from their own key stream (``noise_key``: the episode key folded with
``NOISE_STREAM``), so transitions are drawn with the same keys with and without noise, and a
run with ``none`` draws nothing new: it keeps its bits.

Tuned beta from SIGMA. LMC at inverse temperature beta on L(w) = sum (y - phi^T w)^2 +
lambda ||w||^2 samples from exp(-beta L), a Gaussian with covariance (2 beta Lambda)^-1; the
Bayesian posterior of w under target noise of variance s^2 is (s^-2 Lambda)^-1 = s^2
Lambda^-1. They agree at beta = 1 / (2 s^2) (``posterior_inverse_temperature``), with s^2 the
variance of the targets r + V_{h+1}(x') given (x, a): the reward noise (SIGMA^2; p(1 - p) <= 1/4
for Bernoulli) plus the transitions' spread of V_{h+1}.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .errors import InvalidMDPError

KINDS = ("none", "bernoulli", "gaussian")
# fold_in constant of the noise key stream ("nois"), far from the small integers episode and
# step keys are folded with.
NOISE_STREAM = 0x6E6F6973
SPEC_HELP = "'none', 'bernoulli' or 'gaussian:SIGMA' with SIGMA a finite number >= 0"


class RewardNoise(NamedTuple):
    """A parsed ``reward_noise`` spec: kind in ``KINDS``, sigma (gaussian only, else 0)."""

    kind: str
    sigma: float = 0.0

    @property
    def spec(self) -> str:
        """The canonical spec string (what ``LinearMDP.params`` records)."""
        return f"gaussian:{self.sigma!r}" if self.kind == "gaussian" else self.kind

    def variance_bound(self) -> float:
        """An upper bound on the observation noise variance: 0, 1/4 or SIGMA^2."""
        return {"none": 0.0, "bernoulli": 0.25, "gaussian": self.sigma ** 2}[self.kind]


NONE = RewardNoise("none")


def parse(spec) -> RewardNoise:
    """``"none" | "bernoulli" | "gaussian:SIGMA"`` -> ``RewardNoise``; anything else is one
    ``InvalidMDPError`` line naming ``reward_noise`` and what it accepts."""
    if isinstance(spec, RewardNoise):
        spec = spec.spec
    if not isinstance(spec, str):
        raise InvalidMDPError(f"reward_noise must be {SPEC_HELP}, got {spec!r}")
    text = spec.strip().lower()
    if text in ("none", "bernoulli"):
        return RewardNoise(text)
    kind, colon, value = text.partition(":")
    if kind == "gaussian" and colon:
        try:
            sigma = float(value)
        except ValueError:
            sigma = float("nan")
        if math.isfinite(sigma) and sigma >= 0:
            return RewardNoise("gaussian", sigma)
        raise InvalidMDPError(f"reward_noise: SIGMA of 'gaussian:SIGMA' must be a finite number "
                              f">= 0, got {value.strip()!r}")
    raise InvalidMDPError(f"reward_noise must be {SPEC_HELP}, got {spec!r}")


def posterior_inverse_temperature(target_variance: float) -> float:
    """beta = 1 / (2 s^2): LMC's law exp(-beta L) is the Bayesian posterior of w under target
    noise of variance s^2 (module docstring). s^2 > 0."""
    if not (target_variance > 0 and math.isfinite(target_variance)):
        raise ValueError(f"target_variance must be a finite number > 0, got {target_variance!r}")
    return 1.0 / (2.0 * target_variance)

"""LMC-LSVI (Algorithm 3 of PETS, Appendix C) and its baselines on continuous-action linear MDPs.

    import lmclsvi, synthetic_mdps as sm
    mdp = sm.make("pl-bump", seed=0)
    cfg = lmclsvi.AgentConfig(agent="lmc-lsvi", mode="theory")
    res = lmclsvi.run(mdp, cfg, n_episodes=2000, seeds=[0, 1, 2])
    res.regret, res.cumulative_regret, res.diagnostics

The public names load on first use (PEP 562), so importing the package imports no JAX and
leaves ``jax_enable_x64`` alone; the JAX modules of the theory side switch float64 on through
``lmclsvi.jax64``, the one place that does. The error classes are the experiment layer's
(``lab.validation``), re-exported here for users of the theory side.
"""

from __future__ import annotations

import importlib

# public name -> the submodule that defines it
_EXPORTS = {
    "AGENTS": "config", "MODES": "config", "AgentConfig": "config",
    "ConfigError": "lab.validation", "InputError": "lab.validation",
    "UsageError": "lab.validation",
    "RunResult": "runner", "SamplerDivergedError": "runner", "run": "runner",
    "run_instances": "runner",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'lmclsvi' has no attribute {name!r}")
    module = _EXPORTS[name]
    module = module if "." in module else f"{__name__}.{module}"
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value   # later lookups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))

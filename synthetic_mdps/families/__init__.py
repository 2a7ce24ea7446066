"""The MDP families. Each module defines NAME, PARAMS (name -> Param) and make(rng, params)."""

from . import (chain, far_trap, lower_bound, multimodal, pl_bump, pl_curved, pl_quadratic,
               pl_rotated, random_linear)

# Append only: a family's position seeds its instances (registry.make), so reordering would
# change every stored instance.
REGISTRY = {module.NAME: module
            for module in (pl_bump, multimodal, chain, random_linear, pl_quadratic, pl_curved,
                           lower_bound, pl_rotated, far_trap)}

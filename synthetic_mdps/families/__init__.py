"""The built-in MDP families: one module a family, each with NAME, PARAMS (name -> Param) and
make(rng, params), listed in ``REGISTRY``; and the modules that hold what several families
share (``HELPERS``), which are not families:

* ``margin``: the reward margin between good and bad coordinates that certifies PL
  (``pl-bump``, ``pl-quadratic``, ``pl-curved``);
* ``softmax_anchors``: softmax mixtures of simplex anchors (``multimodal``, ``random``).
"""

from . import (chain, far_trap, lower_bound, multimodal, pl_bump, pl_curved, pl_quadratic,
               pl_rotated, random_linear)

# Append only: a family's position seeds its instances (registry.make), so reordering would
# change every stored instance.
REGISTRY = {module.NAME: module
            for module in (pl_bump, multimodal, chain, random_linear, pl_quadratic, pl_curved,
                           lower_bound, pl_rotated, far_trap)}
# The modules of this folder that are not families.
HELPERS = ("margin", "softmax_anchors")

"""JAX for the theory side, in float64: the one place ``jax_enable_x64`` is switched on.

The theory side needs float64 (DESIGN.md: the Gram matrices Λ_h^k are ill-conditioned, and the
exactness tests compare against a naive recomputation to 1e-12). Every module of ``lmclsvi`` and
``proofs_check`` that computes with JAX takes ``jax`` and ``jnp`` from here::

    from lmclsvi.jax64 import jax, jnp

so no theory module can build an array before x64 is on, whatever the import order. Nothing else
in the code base touches the flag. Importing the package ``lmclsvi`` itself loads no JAX (its
``__init__`` is lazy), so ``lab.validation`` can be shared with ``pets`` without switching
the deep side to float64; ``pets`` never imports this module.

It also turns on JAX's persistent compilation cache (``lab.jax_cache``: where it lives, how
to turn it off), so a second process compiles nothing that an earlier one compiled.
"""

import jax

from lab.jax_cache import compilation_cache_dir, enable

jax.config.update("jax_enable_x64", True)
enable()

import jax.numpy as jnp  # noqa: E402  (after the switch, so jnp defaults are float64 from the start)

__all__ = ["jax", "jnp", "compilation_cache_dir"]

"""JAX's persistent compilation cache, for every process of the project (theory and deep side).

A second process then compiles nothing that an earlier one compiled: the theory side's
``runner`` programs take every number as an argument, so one program serves a whole sweep; the
deep side's agents compile the same programs for every run of a setting, so a resumed run, a
sweep worker's next job or a new seed of the same setting (26-82 s of compilation per setting
on a 2-core CPU) loads them instead. Cached programs give the same bits as fresh ones (tests:
``tests/test_algorithm3.py``, ``tests/test_pets_precision.py``).

The directory is ``$LMCLSVI_JAX_CACHE`` if set, else ``$XDG_CACHE_HOME/lmclsvi/jax``
(``~/.cache/lmclsvi/jax``); ``LMCLSVI_JAX_CACHE=off`` (or ``0``, ``none``, ``false``, empty)
turns it off. This module imports JAX only inside ``enable`` and never touches
``jax_enable_x64`` (``lmclsvi.jax64`` is the one place that does), so the deep side can use it.
"""

from __future__ import annotations

import os

__all__ = ["compilation_cache_dir", "enable"]

# Cache every program that takes a noticeable time to compile, not only those over JAX's 1 s.
MIN_COMPILE_SECONDS = 0.2


def compilation_cache_dir() -> str | None:
    """Where compiled programs persist across processes, or None when turned off."""
    value = os.environ.get("LMCLSVI_JAX_CACHE")
    if value is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        return os.path.join(base, "lmclsvi", "jax")
    return None if value.strip().lower() in ("", "0", "off", "none", "false") else value


def enable() -> str | None:
    """Turn the cache on for this process unless it is turned off or already configured
    (a directory set by the user's own ``jax.config`` wins). Returns the directory in use,
    or None. Call it before the first compilation; calling it again does nothing."""
    import jax

    if jax.config.jax_compilation_cache_dir is not None:
        return jax.config.jax_compilation_cache_dir
    directory = compilation_cache_dir()
    if directory is not None:
        jax.config.update("jax_compilation_cache_dir", directory)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    return directory

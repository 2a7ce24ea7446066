"""The deep side computes in float32, bit for bit the same whether ``jax_enable_x64`` is on.

The theory side switches ``jax_enable_x64`` on for the whole process (``lmclsvi.jax64``), so
a process that imported it first would otherwise trace the deep side's programs with 64-bit
defaults: Python-scalar constants (``log 2π``), library internals (optax's Adam bias
correction ``1 - b^t`` is computed in the default float type), integer draws
(``jax.random.randint`` without a dtype is int64) and ``jnp.zeros`` without a dtype all
change, and with them every number of a run. Explicit dtypes in our own code fix only the
first kind; the rest is fixed at the root here: every deep-side program is traced, and every
eager JAX operation of a run is executed, with x64 off (``float32_mode``), which is exactly
what a process without the theory side does.

* ``jit(fn, **kw)`` — ``jax.jit(fn, **kw)`` whose calls (tracing and argument conversion
  included) run in ``float32_mode``; the deep side's only way to compile a program.
* ``float32_mode()`` — the context manager (``jax.enable_x64(False)``); ``pets.train.train``
  and ``pets.loop.evaluate.evaluate`` run inside it.

The environment boundary is float32 too: ``pets.envs.Env`` returns float32 observations,
actions reach it as float32, and the replay stores float32 (rewards are cast where the
replay is filled; returns are summed in Python floats from the environment's own reward).
``tests/test_pets_precision.py`` runs a short training in two processes, x64 on and off,
and compares every stored number bit for bit.
"""
from __future__ import annotations

import functools

import jax

__all__ = ["float32_mode", "jit"]


def float32_mode():
    """Context manager: JAX with 64-bit types off, whatever the process-wide setting."""
    return jax.enable_x64(False)


def jit(fn=None, **jit_kwargs):
    """``jax.jit`` whose every call runs in ``float32_mode`` (usable as a decorator).

    The wrapper keeps ``lower`` (for cost analysis), likewise in float32 mode.
    """
    if fn is None:
        return functools.partial(jit, **jit_kwargs)
    compiled = jax.jit(fn, **jit_kwargs)

    @functools.wraps(fn)
    def call(*args, **kwargs):
        with float32_mode():
            return compiled(*args, **kwargs)

    def lower(*args, **kwargs):
        with float32_mode():
            return compiled.lower(*args, **kwargs)

    call.lower = lower
    call.jitted = compiled
    return call

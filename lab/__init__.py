"""The experiment layer that both sides share: what turns a config into runs and results.

* ``validation``: the one error family (``ConfigError``, ``InputError``, ``UsageError``), the
  range checks and the command-line option generator that every config uses;
* ``grid``: the generic half of sweep files (TOML in, grids counted before they are expanded);
* ``sweepfile``: the sweep-file skeleton (the two passes, studies, labels, seeds);
* ``sweep``: the settings class both sides' sweeps derive from, ``load_sweep``,
  claim-run-release and ``SweepCommand``, the skeleton of both sweep commands;
* ``executor``: jobs out to local worker processes or Ray, results back to one writer;
* ``store``: the SQLite results file (WAL, ``meta``, claims, read snapshots, the refusals) and
  ``Store``, the base of each side's store; it names no side's tables;
* ``cli``: the ``lmclsvi`` command's ``main`` (subcommands from entry points) and
  ``run_program``, the one skeleton of every command line (one-line errors, exit codes);
* ``jax_cache``: JAX's persistent compilation cache for every process;
* ``faults``: signals, interrupted writes, full disks: the failures that come from the machine.

It imports neither side: ``lmclsvi`` (Algorithm 3 and the theory sweeps) and ``pets`` (the deep
agents and their sweeps) import it, never each other's internals (``tests/test_imports.py``
checks the direction). It imports neither JAX nor numpy at module level, so the deep side does
not get the theory side's float64.
"""

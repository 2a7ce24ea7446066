"""The environment loop's parts: one step, the hooks that observe the state, the sinks.

``pets.train`` builds a run and drives the loop; per environment step t it calls

1. ``core.act`` (the agent's acting rule, ``pets.agents``), ``core.env_step`` and
   ``core.learn``: each takes the ``state.LoopState`` and returns the next one
   (``_replace``); the growing containers (replay buffer, generators, the list of
   training episodes) are updated in place;
2. the hooks, in this order, once step t + 1 is done: ``metrics_log.MetricsLog`` (a row of
   training metrics every ``log_every`` steps), ``evaluate.Evaluator`` (every
   ``eval_every`` steps, and the final one; ``evaluate.evaluate`` plays one evaluation's
   episodes), ``checkpointing.Checkpointer`` (every ``checkpoint_every`` steps);
3. the sinks that the steps' outputs go to (``sinks.Sinks``): the store
   (``store_sink``), TensorBoard (``board``) and the progress bar (``progress``).

A non-finite number raises ``core.NonFinite`` (step, what); ``pets.train`` marks the run
failed and reports it as one ``Diverged`` line. A package rather than modules beside
``pets.train``: its small modules are one thing, the loop, and read as such.
"""

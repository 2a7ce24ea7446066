"""Deep-RL side: SAC, MBPO and POMP, the PETS layer over each (PETS-SAC, PETS-MBPO, GB- and
GF-PETS-POMP; the paper's Algorithm 1), and the eps-sac control (SAC taking a uniform action at
PETS-SAC's ε) on Gymnasium MuJoCo v5.

Modules (each importable alone):

* ``envs`` — Gymnasium MuJoCo v5 tasks and the truncated-observation Ant / Humanoid,
  SeedSequence seeding, terminations apart from truncations, exact save / restore;
* ``replay`` — preallocated numpy replay buffer sampling ``(G, B)`` minibatches at once;
* ``networks`` — tanh-Gaussian actor, twin critic (flax, float32);
* ``precision`` — ``jit`` / ``float32_mode``: the same bits whether ``jax_enable_x64`` is on;
* ``learner`` — the ``Learner`` protocol of a base learner (init, update on minibatches,
  sample and mean action, target values; the optional ``Planner`` part) and its factory;
* ``sac`` — SAC as ``init(key)`` / ``update(state, batches) -> (state, metrics)``, a
  ``Learner``;
* ``langevin`` — ``n`` Langevin twin critics as one ensemble (stacked parameters, every
  chain updated every step in one program), noisy Adam, burn-in, Eq. 8's prior;
* ``thompson`` — the ε-Thompson-sampling action: Adam ascent or DBAS (EM Gaussian mixture);
* ``presets`` — the paper's per-environment hyperparameters, one function per agent row;
* ``agents`` — the deep-agent table: one row per agent (how it acts, its learner's factory,
  whether it has chains, a model round, ε actions, which settings enter its run id, its
  figure label and paper preset);
* ``config`` — ``TrainConfig``, ``make_config`` (defaults < preset < fields), run identity;
* ``checkpoint`` — ``save`` / ``load`` of the loop's one ``LoopState`` NamedTuple;
* ``train`` / ``loop`` / ``results`` / ``cli`` — the environment loop (divergence caught, a
  final evaluation always) and its state (``loop.state``), step, hooks (metrics, the
  deterministic evaluation ``loop.evaluate``, checkpoints) and sinks
  (store, TensorBoard, progress bar), the SQLite tables and every query of them, ``train``
  command;
* ``dynamics`` / ``termination`` / ``mbpo`` — MBPO's ensemble, termination rules, rollouts;
* ``d3p`` / ``pomp`` — POMP's D3P planner and the agent over SAC + MBPO's model, a
  ``Planner`` (PETS-POMP adds the Thompson layer in ``train``);
* ``diversity`` — Figure 4's rollouts from one state;
* ``sweepfile`` / ``sweep_presets`` / ``sweep`` / ``cli_sweep`` — deep studies as TOML grids,
  the paper's figures as presets, run by the shared executors (``lmclsvi train-sweep``);
  ``sweep_results`` — a sweep's evaluation curves (``lmclsvi results export --train-sweep``).
* ``timings`` / ``cost`` — the wall-clock records of evaluations and model rounds, and the
  cost model of a sweep's dry run (stored speeds, calibration, projection).
"""

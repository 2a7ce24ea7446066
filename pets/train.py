"""The environment loop of every deep agent: the only place that holds mutable state.

``train(config) -> TrainResult`` runs one seed. What an agent does is its row of the
deep-agent table (``pets.agents.DEEP_AGENTS``); per environment step t (0-based,
``pets.loop.core``):

1. act — for t < ``learning_starts`` uniformly at random on the box; afterwards by the
   agent's acting rule: a policy sample (SAC, MBPO; Algorithm 1), with probability ε_t
   (``thompson.epsilon_at``) the Thompson-sampling action (``ThompsonActor``: a uniformly
   chosen Langevin chain, maximised by Adam or DBAS; PETS-SAC, PETS-MBPO), the D3P plan
   (POMP; PETS-POMP's Thompson action gets it as one more start), or with probability ε_t
   a uniform action (eps-sac; counted as ``thompson_actions``);
2. step the environment; store ``(x, a, r, x', terminated)`` (a truncation only resets);
3. once the buffer holds ``learning_starts`` transitions: MBPO's model round when one is
   due (model-based agents), one jitted update of the base learner of ``gradient_steps``
   steps over pre-sampled minibatches (POMP's policy loss goes through the model), and
   with the PETS layer one jitted update of the Langevin ensemble: ``burn_in`` steps of
   every chain (or of ``chains_per_step`` random ones), each on its own minibatch.

Then the hooks (``pets.loop``): a row of metrics every ``log_every`` steps, an evaluation
every ``eval_every`` steps (``pets.loop.evaluate``; POMP's plan too, 5 D3P iterations from
the mean), a checkpoint every ``checkpoint_every`` steps holding the whole ``LoopState``
(``pets.loop.state``, written by ``pets.checkpoint``); their outputs go to the store,
TensorBoard and the progress bar.
``resume=True`` continues from the latest checkpoint and gives the same numbers as the
uninterrupted run (on CPU).

A final evaluation always runs at the last step, whatever ``eval_every`` is (a resumed run
with a larger budget redoes it at its new last step). Divergence is caught, not stored: a
non-finite action, episode return, logged loss, evaluation return or parameter (checked
before every checkpoint) stops the run with ``Diverged`` (one line: the step, what was
non-finite, the likely settings), the run is marked ``failed`` in the store and the last
good checkpoint is kept.

Randomness: one ``np.random.SeedSequence(seed)`` whose children seed the training
environment, the evaluation environments, the numpy generator (random warm-up actions, the
ε coin, minibatch indices) and the JAX key (network init, policy samples, searches); a
fifth child seeds the model side (model-based agents). An agent with ``own_rng``
(PETS-POMP, eps-sac) draws its ε coin, chain minibatches and uniform actions from a
generator of its own (``LoopState.pets_rng``), so that with ε = 0 it is its base agent bit
for bit. The run's config lives in ``pets.config``.
"""
from __future__ import annotations

import functools
from pathlib import Path
from typing import NamedTuple, Optional

import jax
import numpy as np

from lab import faults, jax_cache, validation as v

from . import checkpoint
from .checkpoint import to_numpy
from .config import (AGENTS, TrainConfig, checkpoint_path, config_from_json, make_config,
                     run_id_of)
from .envs import Env, seed_int
from .langevin import LangevinCritics
from .loop import core
from .loop.board import Board
from .loop.checkpointing import Checkpointer
from .loop.core import Parts
from .loop.state import LoopState
from .loop.evaluate import Evaluator, evaluate
from .loop.metrics_log import MetricsLog
from .loop.progress import ProgressBar
from .loop.sinks import Sinks
from .loop.store_sink import StoreSink
from .mbpo import MBPO
from .precision import float32_mode
from .replay import ReplayBuffer, check_memory
from .results import Store
from .thompson import ThompsonActor
from .timings import Timings

__all__ = ["AGENTS", "TrainConfig", "TrainResult", "Diverged", "train", "make_config", "run_id_of",
           "checkpoint_path", "evaluate", "config_from_json", "load_agent", "load_dynamics"]


class TrainResult(NamedTuple):
    """What a finished run returns (everything is also in the store).

    Attributes:
      run_id: the store's key of the run.
      steps: environment steps done.
      evals: [(step, mean return, std return)].
      episode_returns: [(step, training episode return)].
      learner_state: the base learner's final state (numpy leaves; SAC's and POMP's
        ``pets.sac.TrainState``).
      langevin_state: final LangevinState or None.
      thompson_actions: how many actions were Thompson-sampling ones.
      model_state: final ``pets.mbpo.ModelState`` (MBPO agents) or None.
    """

    run_id: str
    steps: int
    evals: list
    episode_returns: list
    learner_state: object
    langevin_state: object
    thompson_actions: int
    model_state: object = None


@functools.lru_cache(maxsize=16)
def _pets_layer(base, langevin_cfg, thompson_cfg):
    """The Langevin critics and the Thompson actor over the learner ``base``; cached like
    the learner itself (its row's factory caches it), so that runs with equal configs share
    compiled programs (jit caches live on the objects), e.g. the seeds of one sweep."""
    critics = LangevinCritics(langevin_cfg, base)
    return critics, ThompsonActor(thompson_cfg, base, critics)


@functools.lru_cache(maxsize=16)
def _model_side(mbpo_cfg, dynamics_cfg, base, env_name, capacity):
    """The (static) MBPO model side; cached like ``_pets_layer``."""
    return MBPO(mbpo_cfg, dynamics_cfg, base, env_name, capacity)


def _pets_rng(cfg: TrainConfig) -> Optional[np.random.Generator]:
    """PETS-POMP's and eps-sac's own generator (the ε coin; the chains' minibatches, the
    uniform actions): a child of the run's SeedSequence that no other stream uses, so that
    POMP's and SAC's streams are untouched (with ε = 0 each is its base agent bit for bit)."""
    if not cfg.kind.own_rng:
        return None
    return np.random.default_rng(np.random.SeedSequence(cfg.seed, spawn_key=(100,)))


def _agents_of(cfg: TrainConfig, env: Env):
    """The (static) agent objects of a run: its row's learner, and the PETS layer (critics,
    Thompson actor) for rows with chains, else None, None."""
    base = cfg.kind.learner(cfg, env.obs_dim, env.act_dim)
    if not cfg.kind.chains:
        return base, None, None
    return (base, *_pets_layer(base, cfg.langevin, cfg.thompson))


def load_agent(config: TrainConfig, path: Optional[Path] = None):
    """The agent objects and states of a run's checkpoint (``checkpoint_path`` by default).

    Returns:
      (base, critics, thompson_actor, learner_state, ens_state, step): the base learner (the
      row's ``pets.learner.Learner``); critics, actor and ens_state are None without the
      PETS layer.
    """
    path = Path(path) if path is not None else checkpoint_path(config)
    state = checkpoint.load(path, run_id_of(config))
    spec_env = Env(config.env, 0)
    base, critics, actor = _agents_of(config, spec_env)
    spec_env.close()
    return base, critics, actor, state.learner_state, state.ens_state, state.step


def load_dynamics(config: TrainConfig, path: Optional[Path] = None):
    """The ensemble's DynamicsState of a model-based run's checkpoint (POMP's planner)."""
    from .mbpo import from_disk

    path = Path(path) if path is not None else checkpoint_path(config)
    ck = checkpoint.read(path)
    if ck.get("run_id") != run_id_of(config) or ck.get("model") is None:
        raise v.ConfigError(f"checkpoint {path} holds no model of run {run_id_of(config)}")
    return from_disk(ck["model"]).dynamics


def _fresh(cfg: TrainConfig, base, critics, env: Env, np_seq, jax_seq) -> LoopState:
    """The loop state of step 0."""
    rng = np.random.default_rng(np_seq)
    key = jax.random.PRNGKey(seed_int(jax_seq))  # raw uint32 key: pickles as an array
    key, k_sac, k_ens = jax.random.split(key, 3)
    return LoopState(
        step=0, learner_state=base.init(k_sac),
        ens_state=critics.init(k_ens) if critics is not None else None, key=key, rng=rng,
        buffer=ReplayBuffer(min(cfg.buffer_size, cfg.steps), env.obs_dim, env.act_dim),
        env_state=None, obs=env.reset(), ep_ret=0.0, ep_len=0, n_ts=0, evals=[],
        ep_returns=[], pets_rng=_pets_rng(cfg))


class Diverged(v.ConfigError):
    """Training produced a non-finite number: a setting (a learning rate, β) made it diverge.

    A ConfigError, so the command line reports it in one line like any bad setting.
    """


_LIKELY = ("likely a learning rate too large (--critic-lr, --actor-lr, --alpha-lr, "
           "--chain-lr) or, for the chains, --inverse-temperature too small")


def train(config: TrainConfig, resume: bool = False, store=None,
          stop_at: Optional[int] = None, timings: Optional[Timings] = None) -> TrainResult:
    """Run (or resume) one training run; see the module docstring.

    Runs in ``pets.precision.float32_mode``: the same numbers, bit for bit, whether the
    process has ``jax_enable_x64`` on (the theory side imported) or not. Turns on JAX's
    persistent compilation cache (``lab.jax_cache``; ``LMCLSVI_JAX_CACHE=off`` turns it
    off), so the programs of a setting compile once per machine, not once per process.

    ``store``: where the rows go instead of ``Store(config.store)`` (an object with its
    methods; ``pets.sweep`` passes one that records them for the sweep process to write).
    ``stop_at``: stop after that many steps (a multiple of ``checkpoint_every``, so its
    checkpoint holds the run), without the final evaluation; resuming continues exactly.
    ``timings``: a ``pets.timings.Timings`` that gets the wall seconds of every evaluation
    and model round, for ``pets.cost.calibrate``; no number of the run depends on it.

    Raises:
      Diverged (a ConfigError): a non-finite number appeared; the run is marked failed.
      ConfigError: a checkpoint of another run, or --tensorboard without tensorboardX.
    """
    jax_cache.enable()      # before the first compilation: a later process loads, not compiles
    with float32_mode():
        return _train(config, resume, store, stop_at, timings)


class _Run(NamedTuple):
    """A run ready to loop: its parts, state at the start, hooks and sinks."""

    run_id: str
    parts: Parts
    state: LoopState
    end: int
    sinks: Sinks
    log: MetricsLog
    evaluator: Evaluator
    checkpointer: Checkpointer


def _start(cfg: TrainConfig, resume: bool, store, stop_at: Optional[int],
           timings: Optional[Timings], env: Env, root: np.random.SeedSequence,
           seqs: tuple) -> _Run:
    """Build the agents, open the sinks and make the state of the first step (step 0, or
    the checkpoint's when resuming); ``seqs``: the evaluation, numpy and JAX children of
    the run's SeedSequence ``root``."""
    run_id = run_id_of(cfg)
    eval_seq, np_seq, jax_seq = seqs
    base, critics, actor = _agents_of(cfg, env)
    ckpt = checkpoint_path(cfg)
    if stop_at is not None and not (cfg.checkpoint_every and stop_at % cfg.checkpoint_every == 0):
        raise v.ConfigError(f"stop_at must be a multiple of checkpoint_every="
                            f"{cfg.checkpoint_every}, got {stop_at!r}")
    end = cfg.steps if stop_at is None else min(stop_at, cfg.steps)
    store = StoreSink(Store(cfg.store) if store is None else store, run_id)
    store.start(cfg)
    board = Board(cfg.tensorboard, run_id)
    resuming = resume and (ckpt.exists() or checkpoint.previous(ckpt).exists())
    if resuming:
        s = checkpoint.load(ckpt, run_id, env, start_over=f"rerun without --resume to start "
                            f"run {run_id} over (or delete {ckpt})")
        # A larger budget than the interrupted run's: allocate what the uninterrupted run
        # would have (capacity min(buffer_size, steps) keeps short runs small).
        s.buffer.grow(min(cfg.buffer_size, cfg.steps))
    else:
        s = _fresh(cfg, base, critics, env, np_seq, jax_seq)
    model = None
    if cfg.kind.model_round:  # MBPO (pets.mbpo); its seed is a new child: the others stay as SAC's
        model = _model_side(cfg.mbpo, cfg.dynamics, base, cfg.env, min(cfg.buffer_size, cfg.steps))
        if s.model is None:
            s = s._replace(model=model.init(root.spawn(1)[0]))
    sinks = Sinks(store, board, ProgressBar(cfg, s.step))
    evaluator = Evaluator(cfg, base, eval_seq, sinks, None if timings is None else timings.evals)
    if resuming:  # the shorter run's final evaluation is redone at the end
        store.resumed(s.step, not evaluator.due(s.step) and s.step < cfg.steps)
    parts = Parts(cfg, cfg.kind, env, base, critics, actor, model,
                  None if timings is None else timings.rounds)
    return _Run(run_id, parts, s, end, sinks, MetricsLog(cfg, sinks, s.step), evaluator,
                Checkpointer(cfg, run_id, ckpt, env, store, s.step if resuming else None))


def _result(r: _Run, steps: int, s: LoopState) -> TrainResult:
    return TrainResult(r.run_id, steps, s.evals, s.ep_returns, to_numpy(s.learner_state),
                       to_numpy(s.ens_state) if r.parts.kind.chains else None, s.n_ts, s.model)


def _train(cfg: TrainConfig, resume: bool, store, stop_at: Optional[int],
           timings: Optional[Timings] = None) -> TrainResult:
    """``train``'s body (in float32 mode): the loop over the steps, then the hooks."""
    root = np.random.SeedSequence(cfg.seed)
    env_seq, *seqs = root.spawn(4)
    env = Env(cfg.env, env_seq, cfg.sparse_threshold, cfg.power)
    try:
        check_memory(f"run {run_id_of(cfg)}", cfg.env, min(cfg.buffer_size, cfg.steps),
                     env.obs_dim, env.act_dim)
    except v.ConfigError:
        env.close()
        raise
    r = _start(cfg, resume, store, stop_at, timings, env, root, tuple(seqs))
    s, start, metrics = r.state, r.state.step, {}
    try:
        for t in range(start, r.end):
            faults.raise_pending()     # a signal whose exception a finalizer swallowed
            s, action = core.act(r.parts, s, t)
            s, episode = core.env_step(r.parts, s, t, action)
            if episode is not None:
                r.sinks.episode(episode)
            s, learned = core.learn(r.parts, s, t)
            metrics = metrics if learned is None else learned
            s = s._replace(step=t + 1)
            r.sinks.progress.advance()
            r.log(s, metrics)
            if r.evaluator.due(s.step):
                s = r.evaluator(s, s.step)
            if r.checkpointer.due(s.step):
                r.checkpointer(s)
        if r.end < cfg.steps:          # stopped at a checkpoint (a sweep's segment)
            return _result(r, max(r.end, start), s)
        # The final evaluation, whatever eval_every is (after the last checkpoint, which
        # therefore never holds it: a resumed longer run evaluates at its own last step).
        final = max(cfg.steps, start)
        if not (s.evals and s.evals[-1][0] == final):
            s = r.evaluator(s, final)
        r.sinks.store.progress(final, "done")
    except core.NonFinite as err:
        r.sinks.store.progress(r.checkpointer.last_good or 0, "failed")
        raise Diverged(f"training diverged at step {err.step}: non-finite {err.what}, "
                       f"{_LIKELY}; {r.checkpointer.kept()}") from None
    except KeyboardInterrupt as err:   # Ctrl-C or SIGTERM (lab.faults): say what is kept
        r.checkpointer.interrupted(err, s.step)
        raise
    finally:
        env.close()
        r.sinks.close()
    return _result(r, final, s)

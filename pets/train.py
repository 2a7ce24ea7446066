"""The environment loop of SAC and PETS-SAC: the only place that holds mutable state.

``train(config) -> TrainResult`` runs one seed. Per environment step t (0-based):

1. act — for t < ``learning_starts`` uniformly at random on the box; afterwards PETS-SAC,
   with probability ε_t (``thompson.epsilon_at``), takes the Thompson-sampling action
   (``ThompsonActor``: a uniformly chosen Langevin chain, maximised by Adam or DBAS), and
   otherwise, like SAC, a sample of the policy (Algorithm 1); eps-sac, with the same ε_t,
   takes a uniformly random action instead of the Thompson one (counted as ``thompson_actions``);
2. step the environment; store ``(x, a, r, x', terminated)`` (a truncation only resets);
3. once the buffer holds ``learning_starts`` transitions: one jitted SAC update of
   ``gradient_steps`` steps over pre-sampled minibatches, and for PETS-SAC one jitted
   update of the Langevin ensemble: ``burn_in`` steps of every chain (or of
   ``chains_per_step`` random ones), each on its own minibatch.

POMP and PETS-POMP (``pets.pomp``) run MBPO's model side, act with the D3P planner (the
Thompson action of PETS-POMP gets D3P's action as one more start) and update with POMP's
policy loss through the model (``update(state, batches, dynamics)``); PETS-POMP's ε coin and
chain minibatches come from a generator of their own (``LoopState.pets_rng``), so that with
ε = 0 it is POMP bit for bit; eps-sac's coin and uniform actions come from the same kind of
generator, so that with ε = 0 it is SAC bit for bit. POMP's evaluations plan too (5 D3P
iterations from the mean).

A final evaluation always runs at the last step, whatever ``eval_every`` is (a resumed run
with a larger budget redoes it at its new last step). Divergence is caught, not stored: a
non-finite action, episode return, logged loss, evaluation return or parameter (checked
before every checkpoint) stops the run with ``Diverged`` (one line: the step, what was
non-finite, the likely settings), the run is marked ``failed`` in the store and the last
good checkpoint is kept.

Randomness: one ``np.random.SeedSequence(seed)`` whose children seed the training
environment, the evaluation environments, the numpy generator (random warm-up actions, the
ε coin, minibatch indices) and the JAX key (network init, policy samples, searches).

Evaluation every ``eval_every`` steps (``pets.evaluation``). Checkpoints every
``checkpoint_every`` steps hold the whole ``LoopState`` (``pets.checkpoint``);
``resume=True`` continues from the latest one and gives the same numbers as the
uninterrupted run (on CPU). The run's config lives in ``pets.config``, TensorBoard scalars
in ``pets.board``.
"""
from __future__ import annotations

import functools
import time
from pathlib import Path
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from . import checkpoint
from lab import faults, jax_cache, validation as v
from .board import Board
from .checkpoint import LoopState, to_numpy
from .agents import ActInputs
from .config import (AGENTS, TrainConfig, checkpoint_path, config_from_json, jsonable, make_config,
                     run_id_of)
from .envs import Env, seed_int
from .evaluation import eval_seed, evaluate
from .langevin import LangevinCritics
from .mbpo import MBPO, mix
from .pomp import POMPAgent
from .precision import float32_mode, jit
from .replay import ReplayBuffer, check_memory
from .sac import SAC
from .store import Store
from .thompson import ThompsonActor, epsilon_at

__all__ = ["AGENTS", "TrainConfig", "TrainResult", "Diverged", "train", "make_config", "run_id_of",
           "checkpoint_path", "evaluate", "config_from_json", "load_agent", "load_dynamics"]


class TrainResult(NamedTuple):
    """What a finished run returns (everything is also in the store).

    Attributes:
      run_id: the store's key of the run.
      steps: environment steps done.
      evals: [(step, mean return, std return)].
      episode_returns: [(step, training episode return)].
      sac_state: final SAC TrainState (numpy leaves).
      langevin_state: final LangevinState or None.
      thompson_actions: how many actions were Thompson-sampling ones.
      model_state: final ``pets.mbpo.ModelState`` (MBPO agents) or None.
    """

    run_id: str
    steps: int
    evals: list
    episode_returns: list
    sac_state: object
    langevin_state: object
    thompson_actions: int
    model_state: object = None


@functools.lru_cache(maxsize=16)
def _base_agent(sac_cfg, obs_dim, act_dim, pomp=None):
    """SAC, or POMP for ``pomp = (POMPConfig, DynamicsConfig, env)`` (``_pomp_args``);
    cached apart from the PETS layer, so that runs differing only in PETS settings share
    the base agent's compiled programs (POMP's planner is the costly one)."""
    if pomp is None:
        return SAC(sac_cfg, obs_dim, act_dim)
    return POMPAgent(sac_cfg, obs_dim, act_dim, *pomp)


@functools.lru_cache(maxsize=16)
def _agents(sac_cfg, langevin_cfg, thompson_cfg, obs_dim, act_dim, pomp=None):
    """The (static) agent objects; cached so that runs with equal configs share compiled
    programs (jit caches live on the objects), e.g. the seeds of one sweep."""
    base = _base_agent(sac_cfg, obs_dim, act_dim, pomp)
    if langevin_cfg is None:
        return base, None, None
    critics = LangevinCritics(langevin_cfg, base)
    return base, critics, ThompsonActor(thompson_cfg, base, critics)


@functools.lru_cache(maxsize=16)
def _model_side(mbpo_cfg, dynamics_cfg, base, env_name, capacity):
    """The (static) MBPO model side; cached like ``_agents``."""
    return MBPO(mbpo_cfg, dynamics_cfg, base, env_name, capacity)


def _pomp_args(cfg: TrainConfig):
    return (cfg.pomp, cfg.dynamics, cfg.env) if cfg.kind.learner == "pomp" else None


def _pets_rng(cfg: TrainConfig) -> Optional[np.random.Generator]:
    """PETS-POMP's and eps-sac's own generator (the ε coin; the chains' minibatches, the
    uniform actions): a child of the run's SeedSequence that no other stream uses, so that
    POMP's and SAC's streams are untouched (with ε = 0 each is its base agent bit for bit)."""
    if not cfg.kind.own_rng:
        return None
    return np.random.default_rng(np.random.SeedSequence(cfg.seed, spawn_key=(100,)))


def _agents_of(cfg: TrainConfig, env: Env):
    """``_agents`` of a run: the PETS layer only for agents with chains."""
    chains = cfg.kind.chains
    return _agents(cfg.sac, cfg.langevin if chains else None, cfg.thompson if chains else None,
                   env.obs_dim, env.act_dim, _pomp_args(cfg))


def load_agent(config: TrainConfig, path: Optional[Path] = None):
    """The agent objects and states of a run's checkpoint (``checkpoint_path`` by default).

    Returns:
      (base, critics, thompson_actor, sac_state, ens_state, step): the base learner (SAC or
      POMP); critics, actor and ens_state are None without the PETS layer.
    """
    path = Path(path) if path is not None else checkpoint_path(config)
    state = checkpoint.load(path, run_id_of(config))
    spec_env = Env(config.env, 0)
    base, critics, actor = _agents_of(config, spec_env)
    spec_env.close()
    return base, critics, actor, state.sac_state, state.ens_state, state.step


def load_dynamics(config: TrainConfig, path: Optional[Path] = None):
    """The ensemble's DynamicsState of a model-based run's checkpoint (POMP's planner)."""
    from .mbpo import from_disk

    path = Path(path) if path is not None else checkpoint_path(config)
    ck = checkpoint.read(path)
    if ck.get("run_id") != run_id_of(config) or ck.get("model") is None:
        raise v.ConfigError(f"checkpoint {path} holds no model of run {run_id_of(config)}")
    return from_disk(ck["model"]).dynamics


def _fresh(cfg: TrainConfig, sac, critics, env: Env, np_seq, jax_seq) -> LoopState:
    """The loop state of step 0."""
    rng = np.random.default_rng(np_seq)
    key = jax.random.PRNGKey(seed_int(jax_seq))  # raw uint32 key: pickles as an array
    key, k_sac, k_ens = jax.random.split(key, 3)
    return LoopState(
        step=0, sac_state=sac.init(k_sac),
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


@jit
def _all_finite(tree) -> jax.Array:
    return jnp.all(jnp.array([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)]))


def train(config: TrainConfig, resume: bool = False, store=None,
          stop_at: Optional[int] = None, timings: Optional[list] = None) -> TrainResult:
    """Run (or resume) one training run; see the module docstring.

    Runs in ``pets.precision.float32_mode``: the same numbers, bit for bit, whether the
    process has ``jax_enable_x64`` on (the theory side imported) or not. Turns on JAX's
    persistent compilation cache (``lab.jax_cache``; ``LMCLSVI_JAX_CACHE=off`` turns it
    off), so the programs of a setting compile once per machine, not once per process.

    ``store``: where the rows go instead of ``Store(config.store)`` (an object with its
    methods; ``pets.sweep`` passes one that records them for the sweep process to write).
    ``stop_at``: stop after that many steps (a multiple of ``checkpoint_every``, so its
    checkpoint holds the run), without the final evaluation; resuming continues exactly.
    ``timings``: a list that gets the wall seconds of every evaluation (``("eval", step,
    s, [(episode steps, s)])``) and model round (``MBPO.round``'s entries), for
    ``pets.sweep.calibrate``; no number of the run depends on it.

    Raises:
      Diverged (a ConfigError): a non-finite number appeared; the run is marked failed.
      ConfigError: a checkpoint of another run, or --tensorboard without tensorboardX.
    """
    jax_cache.enable()      # before the first compilation: a later process loads, not compiles
    with float32_mode():
        return _train(config, resume, store, stop_at, timings)


def _train(config: TrainConfig, resume: bool, store, stop_at: Optional[int],
           timings: Optional[list] = None) -> TrainResult:
    """``train``'s body (in float32 mode)."""
    cfg = config
    run_id = run_id_of(cfg)
    root = np.random.SeedSequence(cfg.seed)
    env_seq, eval_seq, np_seq, jax_seq = root.spawn(4)
    env = Env(cfg.env, env_seq, cfg.sparse_threshold)
    try:
        check_memory(f"run {run_id}", cfg.env, min(cfg.buffer_size, cfg.steps), env.obs_dim,
                     env.act_dim)
    except v.ConfigError:
        env.close()
        raise
    kind = cfg.kind
    pets, model_based, pomp = kind.chains, kind.model_round, kind.learner == "pomp"
    sac, critics, actor = _agents_of(cfg, env)

    ckpt = checkpoint_path(cfg)
    if stop_at is not None and not (cfg.checkpoint_every and stop_at % cfg.checkpoint_every == 0):
        raise v.ConfigError(f"stop_at must be a multiple of checkpoint_every="
                            f"{cfg.checkpoint_every}, got {stop_at!r}")
    end = cfg.steps if stop_at is None else min(stop_at, cfg.steps)
    store = Store(cfg.store) if store is None else store
    store.start_run(run_id, run_id.rsplit("-", 1)[1], cfg.agent, cfg.env, cfg.seed,
                    jsonable(cfg))
    board = Board(cfg.tensorboard, run_id)

    def periodic(step: int) -> bool:
        return bool(cfg.eval_every) and step % cfg.eval_every == 0

    resuming = resume and (ckpt.exists() or checkpoint.previous(ckpt).exists())
    if resuming:
        s = checkpoint.load(ckpt, run_id, env, start_over=f"rerun without --resume to start "
                            f"run {run_id} over (or delete {ckpt})")
        # A larger budget than the interrupted run's: allocate what the uninterrupted run
        # would have (capacity min(buffer_size, steps) keeps short runs small).
        s.buffer.grow(min(cfg.buffer_size, cfg.steps))
        store.truncate_after(run_id, s.step)
        if not periodic(s.step) and s.step < cfg.steps:
            store.delete_eval(run_id, s.step)  # the shorter run's final one; redone at the end
    else:
        s = _fresh(cfg, sac, critics, env, np_seq, jax_seq)
    start = s.step
    # The loop's mutable locals, unpacked once (written back into a LoopState to save).
    sac_state, ens_state, key, rng, buffer = s.sac_state, s.ens_state, s.key, s.rng, s.buffer
    obs, ep_ret, ep_len, n_ts, evals, ep_returns = (s.obs, s.ep_ret, s.ep_len, s.n_ts,
                                                    s.evals, s.ep_returns)
    pets_rng = s.pets_rng
    coin_rng = rng if pets_rng is None else pets_rng  # the ε coin and the chains' batches
    last_good = start if resuming else None
    model, mstate = None, s.model
    if model_based:  # MBPO (pets.mbpo); its seed is a new child: the others stay as SAC's
        model = _model_side(cfg.mbpo, cfg.dynamics, sac, cfg.env, min(cfg.buffer_size, cfg.steps))
        if mstate is None:
            mstate = model.init(root.spawn(1)[0])

    def sample(num_batches: int, batch_size: int, gen: np.random.Generator = rng):
        """Minibatches for SAC and the chains: MBPO's real/model mix, or the replay buffer."""
        if model_based:
            return mix(cfg.mbpo, gen, buffer, mstate.buffer, num_batches, batch_size)
        return buffer.sample(gen, num_batches, batch_size)

    from tqdm.auto import tqdm

    bar = tqdm(total=cfg.steps, initial=start, disable=not cfg.progress, unit="step",
               desc=f"{cfg.agent} {cfg.env} s{cfg.seed}", mininterval=1.0, dynamic_ncols=True)
    last_metrics, t_log, s_log = {}, time.perf_counter(), start
    k_chains, burn_in = cfg.langevin.chains, cfg.langevin.burn_in
    B, G = cfg.sac.batch_size, cfg.sac.gradient_steps

    def diverged(step: int, what: str) -> Diverged:
        store.set_progress(run_id, last_good or 0, "failed")
        kept = (f"last good checkpoint (step {last_good}) kept at {ckpt}" if last_good
                else "no checkpoint was written")
        return Diverged(f"training diverged at step {step}: non-finite {what}, {_LIKELY}; "
                        f"{kept}")

    def evaluation(step: int) -> None:
        act = None
        if pomp:  # D3P from the policy mean; its elite draws from a child of the eval seed
            seq = eval_seed(eval_seq, step)
            base = jax.random.PRNGKey(seed_int(np.random.SeedSequence(
                seq.entropy, spawn_key=seq.spawn_key + (1,))))
            count = iter(range(1 << 30))
            act = lambda o: sac.plan(jax.random.fold_in(base, next(count)),  # noqa: E731
                                     sac_state, mstate.dynamics, o, True)[0]
        t0, lengths = time.perf_counter(), None if timings is None else []
        rets = evaluate(sac, sac_state.actor_params, cfg.env, eval_seed(eval_seq, step),
                        cfg.eval_episodes, act, lengths, cfg.sparse_threshold)
        if timings is not None:
            timings.append(("eval", step, time.perf_counter() - t0, lengths))
        if not np.all(np.isfinite(rets)):
            raise diverged(step, "evaluation return")
        evals.append((step, float(np.mean(rets)), float(np.std(rets))))
        store.log_eval(run_id, step, rets)
        board.scalars(step, {"eval/mean_return": np.mean(rets)})
        bar.set_postfix(ret=f"{ep_ret:.0f}", eval=f"{np.mean(rets):.0f}", refresh=False)

    done = start
    try:
        for t in range(start, end):
            faults.raise_pending()     # a signal whose exception a finalizer swallowed
            # 1. act
            if t < cfg.learning_starts:
                action = rng.uniform(-1.0, 1.0, env.act_dim).astype(np.float32)
            else:
                key, k_act = jax.random.split(key)
                action, explored = kind.act(k_act, ActInputs(
                    sac, actor, sac_state, ens_state, mstate.dynamics if pomp else None, obs,
                    coin_rng, epsilon_at(cfg.thompson, t), env.act_dim))
                n_ts += explored
                action = np.asarray(action)
                if not np.all(np.isfinite(action)):
                    raise diverged(t, "action (the policy's or a chain's parameters)")
            # 2. step; truncation resets but is not stored (it does not change the target)
            next_obs, reward, term, trunc = env.step(action)
            buffer.add(obs, action, reward, next_obs, term)
            ep_ret, ep_len = ep_ret + reward, ep_len + 1
            obs = next_obs
            if term or trunc:
                if not np.isfinite(ep_ret):
                    raise diverged(t + 1, "training episode return")
                ep_returns.append((t + 1, ep_ret))
                store.log_metrics(run_id, t + 1, {"train/episode_return": ep_ret,
                                                  "train/episode_length": ep_len})
                board.scalars(t + 1, {"train/episode_return": ep_ret})
                bar.set_postfix(ret=f"{ep_ret:.0f}", refresh=False)
                obs, ep_ret, ep_len = env.reset(), 0.0, 0
            # 3. learn
            if len(buffer) >= cfg.learning_starts:
                if model_based and (t + 1 - cfg.learning_starts) % cfg.mbpo.model_train_freq == 0:
                    mstate, _ = model.round(mstate, sac_state, buffer, t + 1, timings)
                aux = (mstate.dynamics,) if pomp else ()  # POMP's policy loss needs the model
                sac_state, last_metrics = sac.update_donated(sac_state, sample(G, B), *aux)
                if pets:
                    batches = sample(burn_in * k_chains, B, coin_rng)
                    batches = jax.tree.map(
                        lambda x: x.reshape((burn_in, k_chains) + x.shape[1:]), batches)
                    ens_state, lm = critics.update_donated(ens_state, sac_state, batches)
                    last_metrics = {**last_metrics, **lm}
                if model_based and mstate.metrics:  # the last round's, checkpointed with it
                    last_metrics = {**last_metrics, **mstate.metrics}
            done = t + 1
            bar.update(1)

            if done % cfg.log_every == 0 and last_metrics:
                now = time.perf_counter()
                row = {k: float(val) for k, val in last_metrics.items()}
                bad = sorted(k for k, val in row.items() if not np.isfinite(val))
                if bad:
                    raise diverged(done, bad[0])
                row["steps_per_sec"] = (done - s_log) / max(now - t_log, 1e-9)
                if kind.epsilon:
                    row["epsilon"] = epsilon_at(cfg.thompson, t)
                    row["thompson_actions"] = n_ts
                store.log_metrics(run_id, done, row)
                board.scalars(done, row)
                t_log, s_log = now, done
            if periodic(done):
                evaluation(done)
            if cfg.checkpoint_every and done % cfg.checkpoint_every == 0:
                if not bool(_all_finite((sac_state, ens_state))):
                    raise diverged(done, "network parameters")
                checkpoint.save(ckpt, run_id, LoopState(
                    done, sac_state, ens_state, key, rng, buffer, None, obs, ep_ret, ep_len,
                    n_ts, evals, ep_returns, mstate, pets_rng), env)
                last_good = done
                store.set_progress(run_id, done, "running")
        if end < cfg.steps:            # stopped at a checkpoint (a sweep's segment)
            return TrainResult(run_id, max(end, start), evals, ep_returns, to_numpy(sac_state),
                               to_numpy(ens_state) if pets else None, n_ts, mstate)
        # The final evaluation, whatever eval_every is (after the last checkpoint, which
        # therefore never holds it: a resumed longer run evaluates at its own last step).
        final = max(cfg.steps, start)
        if not (evals and evals[-1][0] == final):
            evaluation(final)
        store.set_progress(run_id, final, "done")
    except KeyboardInterrupt as err:   # Ctrl-C or SIGTERM (lab.faults): say what is kept
        # The file, not last_good: the signal may land after a checkpoint's rename and
        # before last_good is updated.
        last_good = checkpoint.header_step(ckpt) or last_good
        err.kept = (f"run {run_id} stopped at step {done}; " + (
            f"its checkpoint of step {last_good} is kept at {ckpt} (rows logged after it are "
            f"redone), rerun with --resume to continue from it" if last_good is not None
            else f"no checkpoint was written yet (checkpoint_every={cfg.checkpoint_every}), "
                 f"rerun to start it over"))
        raise
    finally:
        bar.close()
        board.close()
        env.close()
        store.close()
    return TrainResult(run_id, final, evals, ep_returns, to_numpy(sac_state),
                       to_numpy(ens_state) if pets else None, n_ts, mstate)

"""Run a deep-RL sweep (``pets.sweepfile``) into the store, resumably, on the theory side's
executors (``lab.executor``).

A run is a chain of jobs, one per checkpoint interval: job ``i`` resumes the run from its
checkpoint (bytes carried in the job), trains ``checkpoint_every`` steps (``train(...,
stop_at=...)``) and returns what it logged (``Recorder``: the store calls, not applied) and
its new checkpoint. Only the sweep process writes: it applies the rows in one transaction
(``pets.results.Store.replay``), then replaces the checkpoint file atomically. Locally it then
sends the next job; on Ray a run is one task that goes on to the next interval itself
(``next_job``) and streams each interval's result back as it ends (``lab.executor``). So

* killing the sweep (even ``kill -9``) loses at most one interval per run in flight: the next
  sweep resumes each run from its file (rows logged after it are deleted and redone by
  ``train``'s resume, identically), and a resumed run equals an uninterrupted one bit for bit
  on CPU (``train``'s checkpoint holds the whole loop state);
* workers need no shared file system and never touch the store (Ray on a cluster: each run
  is one remote call with the run's CPU and GPU request);
* finished runs (status done with at least the asked steps) and diverged ones (failed) are
  skipped; two sweep processes on one store split the runs through claim rows.

Checkpoints live in ``CHECKPOINTS`` beside the store, one file per run id.
"""
from __future__ import annotations

import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple, Optional

from lab.executor import PREALLOCATE, check_executor, execute
from lab.sweep import StoreArg, opened, run_claimed
from lab.validation import ConfigError

from .sweepfile import DeepSweep, RunSpec

__all__ = ["Recorder", "Job", "JobResult", "checkpoint_dir_for", "plan", "Plan", "run_sweep",
           "check_budget", "work", "next_job", "ray_resources"]


def checkpoint_dir_for(store: str | Path) -> Path:
    """``results/lmclsvi.sqlite`` -> ``results/lmclsvi-checkpoints``."""
    store = Path(store)
    return store.with_name(store.stem + "-checkpoints")


class Recorder:
    """Stands in for ``pets.results.Store`` in a worker: records the calls ``train`` makes."""

    def __init__(self):
        self.ops: list[tuple[str, tuple]] = []

    def _record(name):
        def method(self, *args):
            self.ops.append((name, args))
        method.__name__ = name
        return method

    start_run = _record("start_run")
    truncate_after = _record("truncate_after")
    delete_eval = _record("delete_eval")
    log_metrics = _record("log_metrics")
    log_eval = _record("log_eval")
    set_progress = _record("set_progress")
    del _record

    def close(self) -> None:
        pass


class Job(NamedTuple):
    """One checkpoint interval of one run: its spec's fields and seed, and where it starts
    (checkpoint bytes; in the sweep process, until the job is handed out, the file's path)."""

    run_id: str
    fields: tuple
    seed: int
    checkpoint: Optional[bytes | Path]


def _loaded(job: Job) -> Job:
    """``job`` with its checkpoint file read and checked (just before a worker gets it): a
    file that fails its check is refused in one line, and the run resumes from the previous
    checkpoint if that one passes (``pets.checkpoint.resume_bytes``)."""
    from . import checkpoint as ck
    if isinstance(job.checkpoint, Path):
        blob, _ = ck.resume_bytes(job.checkpoint, f"delete it to train run {job.run_id} again "
                                                  f"from step 0, then rerun the same command")
        return job._replace(checkpoint=blob)
    return job


class JobResult(NamedTuple):
    run_id: str
    ops: list
    checkpoint: Optional[bytes]
    steps: int
    done: bool
    error: Optional[str]
    seconds: float


def _config(fields: tuple, seed: int, checkpoint_dir: str):
    from .config import make_config
    return make_config(**dict(fields), seed=seed, store=os.devnull,
                       checkpoint_dir=checkpoint_dir, progress=False)


def work(job: Job) -> JobResult:
    """Train one interval of ``job``'s run in a private folder; return its rows and checkpoint.

    Touches no store and no shared file (runs on any worker: this process, a spawned one, a
    Ray node). A run that diverges returns its rows (status failed) and the one-line error.
    """
    from . import checkpoint as ck
    from .config import checkpoint_path
    from .train import Diverged, train

    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="pets-job-") as tmp:
        cfg = _config(job.fields, job.seed, tmp)
        path = checkpoint_path(cfg)
        step = 0
        if job.checkpoint is not None:
            path.write_bytes(job.checkpoint)
            step = ck.step_of(job.checkpoint, path)
        stop_at = (step // cfg.checkpoint_every + 1) * cfg.checkpoint_every
        recorder = Recorder()
        error = None
        try:
            result = train(cfg, resume=job.checkpoint is not None, store=recorder,
                           stop_at=stop_at if stop_at < cfg.steps else None)
            steps = result.steps
        except Diverged as err:
            error, steps = " ".join(str(err).split()), step
        new = path.read_bytes() if path.exists() else None
    changed = new if new != job.checkpoint else None
    return JobResult(job.run_id, recorder.ops, changed, steps,
                     error is not None or steps >= cfg.steps, error, time.perf_counter() - start)


def next_job(job: Job, result: JobResult) -> Optional[Job]:
    """The run's next interval as a worker holding ``job`` sees it (its checkpoint bytes:
    the new one, or the old one if the interval wrote none); None when the run is done.
    The same rule as ``run_sweep``'s, which reads the checkpoint back from its file."""
    if result.done:
        return None
    return job._replace(checkpoint=result.checkpoint if result.checkpoint is not None
                        else job.checkpoint)


@dataclasses.dataclass
class Plan:
    """What a sweep has left: ``todo`` (run id -> spec) and the rest by state."""

    sweep: DeepSweep
    todo: dict[str, RunSpec]
    done: list[str]
    failed: list[str]
    steps_done: dict[str, int]


def _identity_settings(cfg) -> dict:
    from .config import jsonable
    d = jsonable(cfg)
    return {k: d[k] for k in ("eval_every", "eval_episodes", "log_every")}


def plan(sweep: DeepSweep, status: dict[str, tuple[str, int, dict]]) -> Plan:
    """Split the sweep's runs by what the store says (``Store.run_status``).

    A run stored with other evaluation or logging settings is refused (its rows would mix two
    protocols); one stored done with fewer steps is extended (``train`` resumes it to the
    larger budget exactly as an uninterrupted longer run).
    """
    todo, done, failed, steps = {}, [], [], {}
    for rid, spec in sweep.unique().items():
        cfg = spec.config()
        if rid in status:
            state, n, stored = status[rid]
            steps[rid] = n
            mine = _identity_settings(cfg)
            theirs = {k: stored.get(k) for k in mine}
            if mine != theirs:
                key = next(k for k in mine if mine[k] != theirs[k])
                raise ConfigError(f"run {rid} ({spec.label}, seed {spec.seed}) is in the store with "
                                  f"{key}={theirs[key]!r}, this sweep asks {key}={mine[key]!r}; "
                                  f"use the same setting or another --store")
            if state == "failed":
                failed.append(rid)
                continue
            if state == "done" and n >= cfg.steps:
                done.append(rid)
                continue
        todo[rid] = spec
    return Plan(sweep, todo, done, failed, steps)


def check_budget(the_plan: Plan) -> None:
    """Refuse up front (ConfigError, one line) a run whose replay buffer this machine's
    memory cannot hold (``pets.replay.check_memory``); each environment is made once, for
    its dimensions."""
    from .envs import Env
    from .replay import check_memory

    dims: dict[str, tuple[int, int]] = {}
    for rid, spec in the_plan.todo.items():
        cfg = spec.config()
        if cfg.env not in dims:
            env = Env(cfg.env, 0)
            dims[cfg.env] = (env.obs_dim, env.act_dim)
            env.close()
        check_memory(f"run {rid} ({spec.label}, seed {spec.seed})", cfg.env,
                     min(cfg.buffer_size, cfg.steps), *dims[cfg.env])


def run_sweep(sweep: DeepSweep, store: StoreArg, executor: str = "local",
              workers: int = 1, address: str | None = None, cpus_per_run: float = 1.0,
              gpus_per_run: Optional[float] = None, progress: bool = True,
              on_result=None) -> Plan:
    """Train every unfinished run of ``sweep`` into ``store`` (a ``pets.results.Store`` open
    for writing, or its path); returns the plan it ran.

    Runs are claimed first (``lab.sweep.run_claimed``): a run another live sweep process on
    the store has claimed is left to it. ``gpus_per_run`` None: 1 GPU per run where the Ray
    cluster has GPUs, else none.
    """
    from .results import Store

    check_executor(executor, workers, address)
    with opened(store, Store) as db:
        db.add_to_sweep([(s.sweep, s.label, s.seed, s.study, s.run_id, s.config().steps)
                         for s in sweep.runs])
        the_plan = plan(sweep, db.run_status())

        def resources(job: Job) -> dict:        # asked when Ray runs: after it starts
            return ray_resources(cpus_per_run, _gpus(gpus_per_run))

        def run(mine: dict) -> None:
            _train_runs(db, the_plan, mine, executor, workers, address, resources, progress,
                        on_result)
        run_claimed(db, the_plan.todo, run)
    return the_plan


def _train_runs(store, the_plan: Plan, mine: dict, executor, workers, address, resources,
                progress, on_result) -> None:
    """Train the runs ``mine`` (run id -> spec, claimed by this process) of ``the_plan``:
    each job's rows go to ``store``, then its checkpoint to its file; ``resources(job)`` is a
    run's Ray request."""
    from tqdm.auto import tqdm

    from . import checkpoint as ck

    ckdir = checkpoint_dir_for(store.path)
    jobs = []
    for rid, spec in mine.items():
        path = ckdir / f"{rid}.pkl"
        jobs.append(Job(rid, spec.fields, spec.seed, path if path.exists() else None))
    total = sum(mine[j.run_id].config().steps for j in jobs)
    bar = tqdm(total=total, disable=not progress, unit="step", dynamic_ncols=True,
               desc=f"train-sweep {the_plan.sweep.name} ({len(jobs)} runs)")
    reached = {j.run_id: the_plan.steps_done.get(j.run_id, 0) for j in jobs}
    bar.update(sum(reached.values()))

    def written(job: Job, result: JobResult) -> Optional[Job]:
        store.replay(result.ops)                          # rows first, then the file
        if result.checkpoint is not None:                 # atomic; the old one kept
            ck.write_file(ckdir / f"{result.run_id}.pkl", result.checkpoint)
        bar.update(max(result.steps - reached[job.run_id], 0))
        reached[job.run_id] = max(reached[job.run_id], result.steps)
        if on_result is not None:
            on_result(job, result)
        if result.error is not None:
            print(f"run {result.run_id} failed: {result.error}", file=sys.stderr)
        if result.done:
            store.release([result.run_id])
            return None
        path = ckdir / f"{result.run_id}.pkl"            # read again when handed out
        return job._replace(checkpoint=path if path.exists() else None)

    try:
        execute(jobs, work, written, executor, workers, address, resources, _loaded,
                chain=next_job)
    finally:
        bar.close()


def ray_resources(cpus: float, gpus: float) -> dict:
    """A run's Ray request. Runs with a GPU start their workers with JAX's memory
    preallocation off: runs sharing a GPU (``gpus < 1``) would otherwise find 75% of it held
    by the first, and Ray reuses worker processes between tasks (a remote function given its
    GPUs through ``options`` keeps Ray's unlimited ``max_calls``), so an idle worker that
    trained an interval still holds its memory when the next interval starts in another."""
    ask = {"num_cpus": cpus, "num_gpus": gpus}
    if gpus > 0:
        ask["runtime_env"] = {"env_vars": {PREALLOCATE: "false"}}
    return ask


def _gpus(asked: Optional[float]) -> float:
    if asked is not None:
        return asked
    import ray
    return 1.0 if ray.cluster_resources().get("GPU", 0) > 0 else 0.0

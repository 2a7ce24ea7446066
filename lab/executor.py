"""The executors of every sweep: jobs out to workers, results back to the one process that
writes the store.

Both sides' sweeps run through ``execute``: the theory side's ``lmclsvi sweep`` (one job per
task, all its seeds vmapped; ``lmclsvi.sweep``) and the deep side's ``lmclsvi train-sweep``
(one chain of jobs per run, each job one checkpoint interval; ``pets.sweep``). A job is any
picklable value and ``work(job)`` a picklable top-level function that computes its result
without touching the store; ``on_result(job, result)`` runs here, in the calling process,
writes the result and returns the run's next job (or None when it is done). So the store has
exactly one writer whatever the executor, and a killed sweep loses at most the jobs in flight.

Executors:

* ``local`` (default): ``workers`` processes (spawned, so each has its own JAX runtime;
  ``workers=1`` runs in this process). With more than one, JAX's GPU memory preallocation is
  off in them (``XLA_PYTHON_CLIENT_PREALLOCATE=false`` unless set): each process would
  otherwise take 75% of an accelerator's memory at start and the second one would fail;
  on a CPU the variable changes nothing;
* ``ray``: Ray remote calls on a cluster (``ray start --head`` on one machine, ``--address``
  from any other; without an address a local Ray instance with ``workers`` CPUs starts), each
  with the ``resources`` it asks for (``num_cpus``, ``num_gpus``). Given ``chain``, a whole
  chain is one Ray task: a streaming generator that runs ``work``, ``chain``, ``work``, ...
  in the worker and yields every result as it is made, so each result still reaches
  ``on_result`` here (the one writer) as soon as it exists, while the chain keeps its worker,
  its resources and its process's compiled programs from its first job to its last. A
  killed sweep process takes its tasks with it (Ray tasks share their owner's fate). A
  killed worker costs only its job in flight: Ray re-runs a plain task, and a chain is
  started again from the last result this process received (``_ray_chains``).

It imports neither JAX nor numpy (the deep side must not get the theory side's float64).
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import multiprocessing
import os
from typing import Any, Callable, Iterable, Optional

from . import faults
from .validation import ConfigError, choice, integer

__all__ = ["EXECUTORS", "PREALLOCATE", "check_executor", "execute"]

EXECUTORS = ("local", "ray")
# Processes that share one accelerator must not each preallocate most of its memory.
PREALLOCATE = "XLA_PYTHON_CLIENT_PREALLOCATE"


def check_executor(executor: str, workers: int, address: str | None) -> None:
    """Refuse an executor setting that would be ignored or fail later (one line each)."""
    choice("", "executor", executor, EXECUTORS)
    integer("", "workers", workers, 1)
    if address is not None and executor != "ray":
        raise ConfigError(f"address is for the ray executor only (got executor {executor!r}); "
                          f"add --executor ray or drop --address")


def execute(jobs: Iterable, work: Callable[[Any], Any],
            on_result: Callable[[Any, Any], Optional[Any]], executor: str = "local",
            workers: int = 1, address: str | None = None,
            resources: Callable[[Any], dict] | None = None,
            prepare: Callable[[Any], Any] | None = None,
            chain: Callable[[Any, Any], Optional[Any]] | None = None) -> int:
    """Run ``jobs`` (and every follow-up job ``on_result`` returns) to completion.

    Args:
      jobs: the first job of every chain.
      work: ``work(job) -> result``, run by a worker (this process, a spawned one, Ray).
      on_result: ``on_result(job, result) -> next job or None``, run in this process as each
        result comes back (in completion order).
      resources: ``resources(job) -> {"num_cpus": c, "num_gpus": g}`` for the Ray executor
        (default one CPU).
      prepare: ``prepare(job) -> what work receives``, applied just before a job is handed to
        a worker (e.g. reading a checkpoint file into the job), so that jobs waiting for a
        worker hold nothing large; local processes get at most ``workers`` jobs at a time.
      chain: ``chain(job, result) -> next job or None`` as the worker sees them (``prepare``d
        jobs), the same rule as ``on_result``'s; for the Ray executor only, which then runs
        each chain as one task (``on_result``'s return value marks only where this process
        is in the chain). The local executor keeps one call per job.
    Returns: the number of jobs run.
    """
    check_executor(executor, workers, address)
    runner = {"local": _local, "ray": _ray}[executor]
    pending = list(jobs)
    if not pending:
        return 0
    if executor == "ray" and chain is not None:
        runner = functools.partial(_ray_chains, chain=chain)
    return runner(pending, work, on_result, workers, address, resources,
                  prepare or (lambda job: job))


def _local(pending, work, on_result, workers, address, resources, prepare) -> int:
    del address, resources
    done = 0
    if workers <= 1:
        while pending:
            job = pending.pop(0)
            follow = on_result(job, work(prepare(job)))
            done += 1
            faults.raise_pending()                 # a signal whose exception was swallowed
            if follow is not None:
                pending.insert(0, follow)          # finish one run before starting the next
        return done
    context = multiprocessing.get_context("spawn")     # JAX is not fork-safe
    os.environ.setdefault(PREALLOCATE, "false")          # the spawned workers inherit it
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                  initializer=_worker_start)
    try:
        futures = {}
        while pending or futures:
            while pending and len(futures) < workers:   # a follow-up goes first: its run is open
                job = pending.pop(0)
                futures[pool.submit(work, prepare(job))] = job
            ready, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
            for future in ready:
                job = futures.pop(future)
                follow = on_result(job, future.result())
                done += 1
                faults.raise_pending()
                if follow is not None:
                    pending.insert(0, follow)
    except BaseException:
        # Interrupted (SIGINT / SIGTERM) or a failed write: the jobs in flight are lost
        # anyway. Without this the interpreter's exit would wait for them to finish (the
        # pool joins its workers), which a SIGTERM sent to this process alone never ends.
        processes = list((getattr(pool, "_processes", None) or {}).values())
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(timeout=5)
        # Shut down cleanly now that they are gone (else the exit warns of leaked semaphores).
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    return done


def _worker_start() -> None:
    """A local worker's first acts. It ignores SIGINT: a Ctrl-C in a terminal reaches the
    whole process group, and the sweep process, which says what was kept, terminates its
    workers itself (``_local``); a worker interrupted on its own would print its traceback
    ("Process SpawnProcess-1: ...") over that one line. And tqdm's write lock becomes a thread
    lock: tqdm makes a process-shared one (a semaphore) on its first bar, even a disabled one,
    and a worker terminated mid-job leaves it for the exit to warn about."""
    import signal
    import threading
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import tqdm
    except ImportError:                    # pragma: no cover - tqdm is a dependency
        return
    tqdm.tqdm.set_lock(threading.RLock())


def _ray_init(workers, address):
    """Ray, connected (or a local instance started); whether it was started here."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("the ray executor needs the 'distributed' extra: "
                           "pip install 'lmclsvi[distributed]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        kwargs = {"address": address} if address else {"num_cpus": max(workers, 1)}
        ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
    return ray, started_here


def _run_chain(work, chain, job):
    """A chain in one Ray task: every result, in order, as soon as it is made."""
    while job is not None:
        result = work(job)
        yield result
        job = chain(job, result)


# How many times a chain whose worker died (kill -9, a lost node) is started again.
RESTARTS = 3


def _lost_worker_errors(ray) -> tuple:
    """Ray's errors for a task whose worker or node died (not an error of ``work`` itself)."""
    names = ("WorkerCrashedError", "NodeDiedError", "ObjectLostError", "OwnerDiedError")
    return tuple(getattr(ray.exceptions, n) for n in names if hasattr(ray.exceptions, n))


def _ray_chains(pending, work, on_result, workers, address, resources, prepare, chain) -> int:
    """Each chain one streaming task, with Ray's own retry off (``max_retries=0``): Ray would
    replay a generator from its first job, redoing every interval the chain had already
    streamed back. A chain whose worker dies is started again here instead, from this
    process's latest job (``on_result``'s, whose checkpoint is the last one written), so only
    the job in flight is redone, and no result reaches ``on_result`` twice: a dead chain's
    results were either received before it died or are lost with it."""
    ray, started_here = _ray_init(workers, address)
    remote = ray.remote(_run_chain)
    ask = resources or (lambda job: {"num_cpus": 1})
    lost = _lost_worker_errors(ray)

    def start(job):
        return remote.options(num_returns="streaming", max_retries=0, **ask(job)).remote(
            work, chain, prepare(job))

    done = 0
    try:
        # generator -> [chain index, this process's view of the chain's current job]
        at = {start(job): [i, job] for i, job in enumerate(pending)}
        restarts = [0] * len(pending)
        while at:
            ready, _ = ray.wait(list(at), num_returns=1)
            for gen in ready:
                try:
                    result = ray.get(next(gen))
                except StopIteration:          # the chain's last result came before
                    del at[gen]
                    continue
                except lost as err:
                    i, job = at.pop(gen)
                    if job is None:             # it died after its last result: nothing lost
                        continue
                    restarts[i] += 1
                    if restarts[i] > RESTARTS:
                        raise RuntimeError(f"a chain's worker died {restarts[i]} times "
                                           f"({type(err).__name__}); giving up") from None
                    at[start(job)] = [i, job]
                    continue
                at[gen][1] = on_result(at[gen][1], result)
                done += 1
    finally:
        if started_here:
            ray.shutdown()
    return done


def _ray(pending, work, on_result, workers, address, resources, prepare) -> int:
    ray, started_here = _ray_init(workers, address)
    # Ray re-runs a task whose worker died (up to RESTARTS times); its result still comes
    # back once, through its one ObjectRef, so on_result never sees a job twice.
    remote = ray.remote(max_retries=RESTARTS)(work)
    ask = resources or (lambda job: {"num_cpus": 1})
    done = 0
    try:
        refs = {remote.options(**ask(job)).remote(prepare(job)): job for job in pending}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                job = refs.pop(ref)
                follow = on_result(job, ray.get(ref))
                done += 1
                if follow is not None:
                    refs[remote.options(**ask(follow)).remote(prepare(follow))] = follow
    finally:
        if started_here:
            ray.shutdown()
    return done


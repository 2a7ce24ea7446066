"""Run a sweep into the store: skip what is finished, run the rest, commit each task atomically.

Executors (``run_sweep(..., executor=...)``):

* ``local`` (default): tasks across ``workers`` processes (spawned, so each has its own JAX
  runtime; ``workers=1`` runs in this process), every task's seeds vmapped in one program;
  the tasks that share a compiled program go to one worker together, which compiles it once
  (a group larger than the number of workers is dealt over them: ``program_jobs``).
* ``ray``: the same tasks as Ray remote calls on a cluster (``ray start --head`` on one
  machine, ``--address`` from any other; without an address a local Ray instance starts).

The executors are ``lab.executor``'s, shared with the deep side's ``lmclsvi train-sweep``.
Only this process writes to the store, as each task comes back, so a killed sweep loses at
most the tasks in flight and a resumed one holds exactly what an uninterrupted one would.
Two sweep processes on one store split its tasks through per-task claim rows
(``lab.sweep.run_claimed``): neither runs what the other has claimed, and a killed one's claims lapse.
"""

from __future__ import annotations

from typing import Callable

from tqdm.auto import tqdm

from lab.executor import EXECUTORS, check_executor, execute
from lab.store import package_version
from lab.sweep import StoreArg, opened, run_claimed
from lab.validation import ConfigError

from .results import RunRecord, Store
from .sweepfile import Sweep, Task

__all__ = ["EXECUTORS", "check_executor", "execute_task", "program_groups",
           "program_jobs",
           "pending_tasks", "run_sweep", "projected_cost", "check_budget"]


def execute_task(task: Task) -> list[RunRecord]:
    """Run one task (all its instances and seeds in one program) and return one record per
    (instance, seed)."""
    from .runner import run, run_instances   # imported here: workers import JAX once, lazily

    cfg = task.make_config()
    if task.batch:
        results = run_instances(task.make_mdps(), cfg, task.n_episodes, task.seeds,
                                progress=False)
    else:
        results = [run(task.make_mdp(), cfg, task.n_episodes, task.seeds, progress=False)]
    records = []
    for result, mdp_params, run_hash in zip(results, task.instance_params(), task.config_hashes):
        for i, seed in enumerate(task.seeds):
            diagnostics = {name: value[i] for name, value in result.diagnostics.items()
                           if getattr(value, "ndim", 0) >= 1}
            diagnostics.update({name: value for name, value in result.diagnostics.items()
                                if getattr(value, "ndim", 0) == 0})
            records.append(RunRecord(
                run_hash, seed, task.sweep, task.label, task.family, mdp_params,
                task.agent_config, mdp_params["n_states"], result.feature_dim,
                mdp_params["action_dim"], result.horizon, task.n_episodes,
                result.v_star, result.gap_bound, result.seconds / len(task.seeds),
                package_version(), result.regret[i], diagnostics))
    return records


def _chain_task(job: tuple[tuple[Task, ...], int]) -> list[RunRecord]:
    """``execute_task`` of task ``i`` of a chain ``job = (tasks, i)``."""
    chain, i = job
    return execute_task(chain[i])


def program_groups(tasks: list[Task]) -> list[list[Task]]:
    """``tasks`` grouped by the compiled program they run (``runner.program_key``), groups in
    the order of their first task."""
    from .runner import program_key

    groups: dict = {}
    for t in tasks:
        key = (program_key(t.make_mdp(), t.make_config()), len(t.batch))
        groups.setdefault(key, []).append(t)
    return list(groups.values())


def program_jobs(tasks: list[Task], workers: int) -> list[list[Task]]:
    """The jobs of a sweep: each program group (``program_groups``) dealt round-robin into
    up to ``workers`` jobs, so that a study whose agents all share one program (a grid over
    t*, say) keeps every worker busy instead of queueing on one, at the price of compiling
    that program once per job rather than once. Round-robin mixes the grid's cheap and
    costly settings in every job. Jobs in the groups' order, a group's jobs together."""
    jobs = []
    for group in program_groups(tasks):
        n = max(1, min(int(workers), len(group)))
        jobs.extend(group[i::n] for i in range(n))
    return jobs


def pending_tasks(sweep: Sweep, store: Store) -> list[Task]:
    """Tasks with at least one seed not yet stored (a task is stored all-or-nothing)."""
    done = store.finished()
    return [t for t in sweep.tasks
            if any((h, s) not in done for h in t.config_hashes for s in t.seeds)]


def run_sweep(sweep: Sweep, store: StoreArg, executor: str = "local", workers: int = 1,
              address: str | None = None, progress: bool = True,
              on_task: Callable[[Task], None] | None = None) -> int:
    """Run every pending task of ``sweep`` into ``store`` (a ``Store`` open for writing, or
    its path); return the number of tasks run.

    Tasks are claimed first (``lab.sweep.run_claimed``): a task that another live sweep
    process on the same store has claimed is left to it, so two processes split the work and
    every run is computed and stored once. The executors are ``lab.executor``'s (one job per
    compiled program: the tasks that share it, run one after the other; this process writes
    the store, task by task).
    """
    check_executor(executor, workers, address)
    with opened(store, Store) as store:
        todo = pending_tasks(sweep, store)
        if not todo:
            return 0

        def run(mine: dict) -> None:
            with tqdm(total=len(mine), disable=not progress, unit="task",
                      desc=f"sweep {sweep.name} ({sweep.n_runs} runs, "
                           f"{len(sweep.tasks) - len(mine)} tasks stored or claimed)") as bar:
                def stored(job: tuple[tuple[Task, ...], int], records: list[RunRecord]):
                    """Store the job's task; the next task of its chain is the follow-up
                    job, which the executor hands to the next free worker first (so the
                    worker that compiled the chain's program usually runs it)."""
                    chain, i = job
                    store.add_task(records)
                    bar.update(1)
                    if on_task is not None:
                        on_task(chain[i])
                    return (chain, i + 1) if i + 1 < len(chain) else None
                # One chain of tasks per job of ``program_jobs``, one task per call, so an
                # interrupted sweep loses only the tasks in flight.
                chains = [(tuple(job), 0) for job in program_jobs(list(mine.values()), workers)]
                execute(chains, _chain_task, stored, executor, workers, address)
        return len(run_claimed(store, {t.config_hash: t for t in todo}, run))


def _value_limit() -> int:
    """The largest value (BLOB) SQLite stores, in bytes (SQLITE_MAX_LENGTH, 10^9 by default)."""
    import sqlite3
    db = sqlite3.connect(":memory:")
    try:
        return db.getlimit(sqlite3.SQLITE_LIMIT_LENGTH)
    finally:
        db.close()


def check_budget(tasks: list[Task], store_path) -> None:
    """Refuse up front, in one line with the size, a sweep that this machine cannot hold:
    a task whose curves exceed its memory (``runner.check_memory``), a run whose stored
    curves exceed the largest value SQLite stores, or pending tasks whose stored curves
    exceed the free disk at the store. Before anything runs: a budget of 10^18 episodes
    would otherwise pass, start and never be stored."""
    import shutil
    from pathlib import Path

    from lab.faults import human_bytes
    from .runner import check_memory, curve_bytes
    limit, total = _value_limit(), 0
    for t in tasks:
        H, K = int(t.mdp_params["horizon"]), t.n_episodes
        what = f"sweep task {t.label} on {t.family}"
        check_memory(what, H, K, len(t.seeds))
        if curve_bytes(H, K) > limit:
            raise ConfigError(f"{what}: K={K:,} episodes makes one run's stored curves "
                              f"{human_bytes(curve_bytes(H, K))} (at H={H}), more than the "
                              f"{human_bytes(limit)} SQLite stores in one value; at most "
                              f"K={limit // curve_bytes(H, 1):,} episodes per run fit")
        total += len(t.seeds) * curve_bytes(H, K)
    folder = next(a for a in (Path(store_path).absolute().parent,
                              *Path(store_path).absolute().parents) if a.exists())
    free = shutil.disk_usage(folder).free
    if total > free:
        raise ConfigError(f"the {len(tasks)} tasks to run store {human_bytes(total)} of "
                          f"per-episode curves, more than the {human_bytes(free)} free at "
                          f"{folder}; free space, or split the sweep into several sweeps "
                          f"(fewer studies, episodes or seeds each) on stores with room")


def projected_cost(sweep: Sweep) -> str:
    """A rough projection: seed-episodes and an hours estimate from a per-step cost model.

    Model (measured on this 2-core machine, tuned lmc-lsvi): about 0.7 ms per seed-episode at
    S=20, H=10, J=20, t*=20, scaling with H (S t* + J); plus ~10 s of compilation per task.
    """
    seconds, seed_episodes = 0.0, 0
    for t in sweep.tasks:
        cfg, p = t.agent_config, t.mdp_params
        H, S = p.get("horizon", 10), p.get("n_states", 20)
        t_star = cfg.get("ascent_steps")
        t_star = 200 if t_star == "prop-c3" else (t_star or 20)      # Prop. C.3: ~100-300
        steps = t_star * S + (cfg.get("lmc_steps") or 200) * cfg.get("n_chains", 1)
        per_episode = 0.7e-3 * (H / 10) * steps / (20 * 20 + 20)
        seconds += 10.0 + per_episode * t.n_episodes * t.n_runs
        seed_episodes += t.n_episodes * t.n_runs
    return (f"{len(sweep.tasks)} tasks, {sweep.n_runs} runs, {seed_episodes:,} seed-episodes; "
            f"projected ~{seconds / 3600:.1f} h on one worker of this 2-core machine "
            f"(theory-mode J_k can make it much longer)")

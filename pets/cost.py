"""What a deep sweep costs: measured speeds per setting and the projection of its runs.

``lmclsvi train-sweep NAME --dry-run`` (``pets.cli_sweep``) projects every unfinished run's
wall time (``projection``) and prints it (``format_projection``): from the store's logged
steps/s for the same setting (``stored_speeds``, keyed by ``speed_key``), else for the same
agent and task, in seconds; with ``--calibrate``, a setting the store knows nothing of is
timed by a short calibration run on this machine (``calibrate`` -> ``Calibration``) priced
by ``run_cost`` -> ``Cost``. The calibration reads the run's ``pets.timings`` records
(``EvalTiming``, ``ModelRoundTiming``).
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import time
from typing import Callable, NamedTuple, Optional

from lab.validation import ConfigError

from .sweep import Plan, Recorder
from .sweepfile import RunSpec
from .timings import Timings

__all__ = ["speed_key", "stored_speeds", "Calibration", "calibrate", "Cost", "run_cost",
           "ProjectedRun", "projection", "format_projection"]


def speed_key(config) -> str:
    """A run's config without what does not change its speed (seed, budget, plumbing)."""
    from .config import jsonable
    d = jsonable(config)
    for k in ("seed", "steps", "eval_every", "eval_episodes", "log_every", "checkpoint_every",
              "checkpoint_dir", "store", "tensorboard", "progress"):
        d.pop(k, None)
    return json.dumps(d, sort_keys=True)


def stored_speeds(speeds: list[tuple[str, float]]) -> dict[str, float]:
    """``Store.speeds()`` rows -> speed key -> steps/s (the median of the runs')."""
    from .config import config_from_json
    by_key: dict[str, list[float]] = {}
    for cfg_json, sps in speeds:
        try:
            key = speed_key(config_from_json(json.loads(cfg_json)))
        except (ConfigError, TypeError, ValueError):     # a run of an older config layout
            continue
        by_key.setdefault(key, []).append(sps)
    return {k: sorted(v)[len(v) // 2] for k, v in by_key.items()}


class Calibration(NamedTuple):
    """What a short calibration run of one setting measured on this machine (seconds).

    Attributes:
      step_s: one learning step (act, env step, updates), evaluations and model rounds
        excluded (the calibration's last logging window, less what ran inside it).
      compile_s: the rest of the calibration's wall time: building the agents, compiling
        every program, the random warm-up. Agents are cached per process
        (``pets.train._agents``), so a sweep pays it once per setting and worker process.
      eval_s: one evaluation of ``eval_episodes`` episodes, each counted at the environment's
        time limit (the calibration's last evaluation's seconds per step x episodes x limit):
        a trained policy's episodes run to the limit, the calibration's barely trained one's
        end early, so its own wall time would be far too low; an upper bound where trained
        episodes end early too.
      fit_s: one model refit per training row and epoch (0 for model-free agents): a refit
        runs ``ceil(rows / batch)`` minibatches per epoch (``pets.dynamics``).
      epochs: the epochs of the calibration's last refit (early stopping decides them).
      rollout_s: one round of ``rollout_batch_size`` model rollouts per unit of rollout
        length k (0 for model-free agents).
    """

    step_s: float
    compile_s: float
    eval_s: float
    fit_s: float = 0.0
    epochs: int = 0
    rollout_s: float = 0.0

    @property
    def steps_per_sec(self) -> float:
        return 1.0 / self.step_s if self.step_s > 0 else float("nan")


def _calibration_fields(spec: RunSpec, steps: int) -> tuple[dict, int, int]:
    """(the calibration run's fields, its warm-up steps, its logging window)."""
    cfg = spec.config()
    window = max(steps // 2, 1)
    warm = min(cfg.learning_starts, max(cfg.sac.batch_size, 256))
    warm = -(-warm // window) * window                # on a logging boundary
    fields = {**dict(spec.fields), "learning_starts": warm, "steps": warm + 2 * window,
              "eval_every": window, "eval_episodes": cfg.eval_episodes, "log_every": window,
              "checkpoint_every": 0, "buffer_size": max(cfg.buffer_size, warm)}
    if cfg.kind.model_round:
        fields["model_train_freq"] = window
    return fields, warm, window


def calibrate(spec: RunSpec, steps: int = 300) -> Calibration:
    """Time ``spec``'s run on ``steps`` learning steps (two logging windows) after a short
    random warm-up, writing nothing (a ``Recorder`` for the store, no checkpoints).

    It evaluates at the end of the warm-up and of each window with the run's own
    ``eval_episodes``; model-based agents refit and roll out at each of these steps too
    (``model_train_freq`` = the window), with the run's rollout batch, so the last refit is
    at the largest data size. The first window and the first evaluation and round hold the
    compilation; the last of each are the steady costs (``Calibration``).
    """
    from .config import make_config
    from .envs import Env
    from .train import train

    cfg = spec.config()
    fields, warm, window = _calibration_fields(spec, steps)
    timings = Timings()
    with tempfile.TemporaryDirectory(prefix="pets-calibrate-") as tmp:
        recorder = Recorder()
        start = time.perf_counter()
        train(make_config(**fields, seed=spec.seed, store=os.devnull, checkpoint_dir=tmp,
                          progress=False), store=recorder, timings=timings)
        total = time.perf_counter() - start
    sps = [(args[1], args[2]["steps_per_sec"]) for name, args in recorder.ops
           if name == "log_metrics" and "steps_per_sec" in args[2]]
    end = warm + 2 * window
    if not sps or sps[-1][0] != end:
        nan = float("nan")
        return Calibration(nan, nan, nan)
    evals = {e.step: e.seconds for e in timings.evals}
    episodes_of = {e.step: e.episodes for e in timings.evals}
    rounds = timings.rounds
    # The last window (end - window, end]: the evaluation at its start and the round at its
    # end ran inside it (an evaluation follows the log of its step, a round precedes it).
    inside = evals.get(end - window, 0.0) + sum(r.fit_seconds + r.rollout_seconds
                                                for r in rounds if r.step == end)
    step_s = max(window / sps[-1][1] - inside, 0.0) / window
    env = Env(cfg.env, 0)
    limit = env.max_episode_steps
    env.close()
    # The last evaluation: its episodes' seconds per step, and the rest (making its
    # environment), which does not grow with the episodes' length.
    episodes = episodes_of.get(end) or [(1, 0.0)]
    eval_step_s = sum(t for _, t in episodes) / max(sum(n for n, _ in episodes), 1)
    made = max(evals.get(end, 0.0) - sum(t for _, t in episodes), 0.0)
    eval_s = made + eval_step_s * cfg.eval_episodes * limit
    fit_s = epochs = rollout_s = 0.0
    if cfg.kind.model_round and rounds:
        last = rounds[-1]
        fit_s, epochs = last.fit_seconds / max(last.rows * last.epochs, 1), last.epochs
        rollout_s = last.rollout_seconds / max(last.length, 1)
    steady = (2 * window * step_s
              + sum(made + eval_step_s * sum(n for n, _ in e) for e in episodes_of.values())
              + sum(fit_s * r.rows * r.epochs + rollout_s * r.length for r in rounds))
    return Calibration(step_s, max(total - steady, 0.0), eval_s, fit_s, int(epochs), rollout_s)


class Cost(NamedTuple):
    """A run's projected wall seconds by part (``projection``); compilation is the
    setting's (``Calibration.compile_s``), paid once per worker process that runs it."""

    train: float
    evals: float
    model: float

    @property
    def total(self) -> float:
        return self.train + self.evals + self.model


def run_cost(cfg, done: int, cal: Calibration) -> Cost:
    """What ``cfg``'s run costs from step ``done`` to ``cfg.steps`` at the calibration's
    speeds: learning steps x ``step_s`` (the random warm-up is not counted: an env step
    each), evaluations left x ``eval_s``, and for model-based agents every refit left at its
    data size N (its training rows x the calibration's epochs x ``fit_s``) plus its rollouts
    (the scheduled k x ``rollout_s``)."""
    from .mbpo import rollout_length

    learning = max(cfg.steps - max(done, cfg.learning_starts), 0)
    every = cfg.eval_every
    n_evals = (cfg.steps // every - done // every) if every else 0
    if not (every and cfg.steps % every == 0) and cfg.steps > done:
        n_evals += 1                                     # the final evaluation
    model = 0.0
    if cfg.kind.model_round and cal.fit_s > 0:
        freq, ls = cfg.mbpo.model_train_freq, cfg.learning_starts
        cap = min(cfg.buffer_size, cfg.steps)
        first = ls + -(-max(done + 1 - ls, 0) // freq) * freq        # the first round left
        for r in range(first, cfg.steps + 1, freq):
            n = min(r, cap)
            rows = n - min(int(n * cfg.dynamics.holdout_ratio), cfg.dynamics.max_holdout)
            model += cal.fit_s * rows * cal.epochs + cal.rollout_s * rollout_length(cfg.mbpo, r)
    return Cost(learning * cal.step_s, n_evals * cal.eval_s, model)


class ProjectedRun(NamedTuple):
    """One unfinished run of a projection.

    Attributes:
      spec: its RunSpec.
      left: its steps left.
      cost: its projected ``Cost``, or None (no speed known).
      source: where the speed came from: "stored", "calibrated" or "unknown".
      compile_s: its setting's compilation seconds (calibrated settings), or None.
    """

    spec: RunSpec
    left: int
    cost: Optional[Cost]
    source: str
    compile_s: Optional[float]


def _agent_env(key: str) -> tuple:
    d = json.loads(key)
    return d.get("agent"), d.get("env")


def projection(the_plan: Plan, speeds: dict[str, float], calibrate_steps: int = 0,
               measure: Optional[Callable] = None) -> list[ProjectedRun]:
    """A ``ProjectedRun`` per unfinished run, from what is known without training:

    * "stored": the store's logged steps/s for the same speed key (the run's windows include
      its evaluations and model rounds, not its compilation);
    * "similar": else the median logged steps/s of the store's runs of the same agent on the
      same task with other fields (a network size, a batch: the coarse model of a setting
      never run);
    * "calibrated": else, when ``calibrate_steps`` > 0, a short timed run once per speed key
      (``measure(spec, steps) -> Calibration``, default ``calibrate``: it compiles and
      trains, so it takes minutes);
    * "unknown": else.
    """
    measure = measure or calibrate
    similar: dict[tuple, list[float]] = {}
    for key, sps in speeds.items():
        similar.setdefault(_agent_env(key), []).append(sps)
    out, measured = [], {}
    for rid, spec in the_plan.todo.items():
        cfg = spec.config()
        done = the_plan.steps_done.get(rid, 0)
        left = cfg.steps - done
        key = speed_key(cfg)
        cost, compile_s = None, None
        like = similar.get((cfg.agent, cfg.env))
        if key in speeds or (like and calibrate_steps == 0):
            source = "stored" if key in speeds else "similar"
            sps = speeds[key] if key in speeds else sorted(like)[len(like) // 2]
            if sps > 0:
                cost = Cost(left / sps, 0.0, 0.0)
        elif calibrate_steps > 0:
            if key not in measured:
                measured[key] = measure(spec, calibrate_steps)
            cal, source = measured[key], "calibrated"
            if cal.step_s > 0 and all(map(math.isfinite, cal[:3])):
                cost, compile_s = run_cost(cfg, done, cal), cal.compile_s
        else:
            source = "unknown"
        out.append(ProjectedRun(spec, left, cost, source, compile_s))
    return out


def _hours(seconds: Optional[float]) -> str:
    if seconds is None:
        return "?"
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"


def format_projection(rows: list[ProjectedRun], workers: int, calibrate_steps: int = 0) -> str:
    """The dry run's table: one line per setting (its seeds together): steps left, speed,
    projected time per run and what it is made of, where the speed came from; then the
    total, compilation included, on ``workers`` workers."""
    groups: dict[str, list[ProjectedRun]] = {}
    for row in rows:
        groups.setdefault(row.spec.label, []).append(row)
    lines = [f"  {'label':<44} {'env':<21} {'runs':>4} {'steps left':>10} {'steps/s':>8} "
             f"{'per run':>9}  {'of which evals / model':>22}  speed"]
    for i, (label, group) in enumerate(groups.items()):
        if i == 100:
            lines.append(f"  ... and {len(groups) - 100} more settings")
            break
        spec, left, cost, source, compile_s = group[0]
        sps = f"{left / cost.train:.1f}" if cost and cost.train > 0 else "?"
        parts = f"{_hours(cost.evals)} / {_hours(cost.model)}" if cost else ""
        extra = f", compile {compile_s:.0f} s" if compile_s is not None else ""
        lines.append(f"  {label[:44]:<44} {spec.config().env:<21} {len(group):>4} {left:>10,} "
                     f"{sps:>8} {_hours(cost.total if cost else None):>9}  {parts:>22}  "
                     f"{source}{extra}")
    known = [r for r in rows if r.cost is not None]
    unknown = len(rows) - len(known)
    if not known:
        lines.append(f"projected: unknown ({unknown} runs, no stored speed; --calibrate "
                     f"measures one)")
        return "\n".join(lines)
    runs = sum(r.cost.total for r in known)
    # Agents are cached per process: a setting compiles once in each worker that runs it.
    compiles = sum(g[0].compile_s * min(workers, len(g)) for g in groups.values()
                   if g[0].compile_s is not None)
    evals, model = sum(r.cost.evals for r in known), sum(r.cost.model for r in known)
    how = ("the store's logged steps/s for the same settings, else for the same agent and task "
           "(\"similar\"; compilation not included)")
    if calibrate_steps:
        how += (f", else a {calibrate_steps}-step calibration at this machine's present load "
                f"(evaluations counted at the time limit: an upper bound; refits at the "
                f"calibration's epochs, which small data sets need more of); not foreseen: "
                f"another load, or workers beyond the cores")
    lines.append(f"projected: {_hours(runs + compiles)} for {len(known)} runs (evaluations "
                 f"{_hours(evals)}, model rounds {_hours(model)}, compilation "
                 f"{_hours(compiles)}), ~{_hours((runs + compiles) / workers)} with {workers} "
                 f"worker(s)"
                 + (f"; {unknown} runs without a known speed (--calibrate measures them)"
                    if unknown else "")
                 + f". Speeds: {how}")
    return "\n".join(lines)

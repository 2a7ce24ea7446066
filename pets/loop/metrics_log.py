"""The hook that logs a row of training metrics every ``log_every`` steps."""
from __future__ import annotations

import time

import numpy as np

from ..thompson import epsilon_at
from .core import NonFinite
from .state import LoopState

__all__ = ["MetricsLog"]


class MetricsLog:
    """Rows of the last update's metrics (losses, α, the model round's), with the steps per
    second since the last row and, for agents with ε actions, ε and their count."""

    def __init__(self, cfg, sinks, start: int):
        self.cfg, self.sinks = cfg, sinks
        self.t_log, self.s_log = time.perf_counter(), start

    def __call__(self, s: LoopState, metrics: dict) -> None:
        """After step ``s.step``; ``metrics``: the last update's (empty before the first).
        Raises NonFinite naming the first non-finite metric."""
        done, cfg = s.step, self.cfg
        if done % cfg.log_every != 0 or not metrics:
            return
        now = time.perf_counter()
        row = {k: float(val) for k, val in metrics.items()}
        bad = sorted(k for k, val in row.items() if not np.isfinite(val))
        if bad:
            raise NonFinite(done, bad[0])
        row["steps_per_sec"] = (done - self.s_log) / max(now - self.t_log, 1e-9)
        if cfg.kind.epsilon:
            row["epsilon"] = epsilon_at(cfg.thompson, done - 1)
            row["thompson_actions"] = s.n_ts
        self.sinks.metrics(done, row)
        self.t_log, self.s_log = now, done

"""TensorBoard as a sink of the loop (tensorboardX, in the ``deep`` extra); a no-op without a
directory."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from lab import validation as v

from .core import Episode

__all__ = ["Board"]


class Board:
    """Scalars of one run under ``logdir/run_id``; does nothing when ``logdir`` is None."""

    def __init__(self, logdir: Optional[str], run_id: str):
        self.writer = None
        if logdir:
            try:
                from tensorboardX import SummaryWriter
            except ImportError:
                raise v.ConfigError("TrainConfig.tensorboard needs the tensorboardX package "
                                    "(pip install 'lmclsvi[deep]')") from None
            self.writer = SummaryWriter(str(Path(logdir) / run_id))

    def scalars(self, step: int, values: dict) -> None:
        if self.writer is not None:
            for k, val in values.items():
                self.writer.add_scalar(k, float(val), step)

    def episode(self, ep: Episode) -> None:
        self.scalars(ep.step, {"train/episode_return": ep.ret})

    def metrics(self, step: int, row: dict) -> None:
        self.scalars(step, row)

    def evaluation(self, step: int, returns, ep_ret: float) -> None:
        self.scalars(step, {"eval/mean_return": np.mean(returns)})

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()

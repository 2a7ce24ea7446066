"""Optional TensorBoard scalars (tensorboardX, in the ``deep`` extra); a no-op without a directory."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

from lab import validation as v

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

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()

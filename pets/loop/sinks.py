"""Where the loop's outputs go: the store, TensorBoard and the progress bar, in this order."""
from __future__ import annotations

from typing import NamedTuple

from .board import Board
from .core import Episode
from .progress import ProgressBar
from .store_sink import StoreSink

__all__ = ["Sinks"]


class Sinks(NamedTuple):
    """The run's three sinks; each output goes to every one of them."""

    store: StoreSink
    board: Board
    progress: ProgressBar

    def episode(self, ep: Episode) -> None:
        """A finished training episode."""
        for sink in self:
            sink.episode(ep)

    def metrics(self, step: int, row: dict) -> None:
        """A row of training metrics at ``step``."""
        for sink in self:
            sink.metrics(step, row)

    def evaluation(self, step: int, returns, ep_ret: float) -> None:
        """An evaluation's episode returns at ``step`` (``ep_ret``: the training episode's
        return so far, for the bar)."""
        for sink in self:
            sink.evaluation(step, returns, ep_ret)

    def close(self) -> None:
        """The bar, the board, then the store (whose close may commit)."""
        try:
            self.progress.close()
            self.board.close()
        finally:
            self.store.close()

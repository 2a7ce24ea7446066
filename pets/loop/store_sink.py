"""The results store as a sink of the loop: a run's rows, through the store object's methods.

The store object is ``pets.results.Store`` or anything with its methods (``pets.sweep``'s
``Recorder``, which records the calls for the sweep process to apply).
"""
from __future__ import annotations

from ..config import jsonable
from .core import Episode

__all__ = ["StoreSink"]


class StoreSink:
    """The rows of run ``run_id`` in ``store``."""

    def __init__(self, store, run_id: str):
        self.store, self.run_id = store, run_id

    def start(self, cfg) -> None:
        """The run's row (its config, status running)."""
        self.store.start_run(self.run_id, self.run_id.rsplit("-", 1)[1], cfg.agent, cfg.env,
                             cfg.seed, jsonable(cfg))

    def resumed(self, step: int, redo_eval: bool) -> None:
        """Resuming at ``step``: rows logged after it are redone; ``redo_eval``: so is the
        evaluation at ``step`` (a shorter run's final one, redone at the new last step)."""
        self.store.truncate_after(self.run_id, step)
        if redo_eval:
            self.store.delete_eval(self.run_id, step)

    def episode(self, ep: Episode) -> None:
        self.store.log_metrics(self.run_id, ep.step, {"train/episode_return": ep.ret,
                                                      "train/episode_length": ep.length})

    def metrics(self, step: int, row: dict) -> None:
        self.store.log_metrics(self.run_id, step, row)

    def evaluation(self, step: int, returns, ep_ret: float) -> None:
        self.store.log_eval(self.run_id, step, returns)

    def progress(self, step: int, status: str) -> None:
        """The run's steps done and status ("running", "done" or "failed")."""
        self.store.set_progress(self.run_id, step, status)

    def close(self) -> None:
        self.store.close()

"""The progress bar as a sink of the loop (tqdm; ``TrainConfig.progress``)."""
from __future__ import annotations

import numpy as np

from .core import Episode

__all__ = ["ProgressBar"]


class ProgressBar:
    """Steps done of ``cfg.steps``, with the last training and evaluation returns."""

    def __init__(self, cfg, start: int):
        from tqdm.auto import tqdm

        self.bar = tqdm(total=cfg.steps, initial=start, disable=not cfg.progress, unit="step",
                        desc=f"{cfg.agent} {cfg.env} s{cfg.seed}", mininterval=1.0,
                        dynamic_ncols=True)

    def advance(self) -> None:
        self.bar.update(1)

    def episode(self, ep: Episode) -> None:
        self.bar.set_postfix(ret=f"{ep.ret:.0f}", refresh=False)

    def metrics(self, step: int, row: dict) -> None:
        pass

    def evaluation(self, step: int, returns, ep_ret: float) -> None:
        self.bar.set_postfix(ret=f"{ep_ret:.0f}", eval=f"{np.mean(returns):.0f}", refresh=False)

    def close(self) -> None:
        self.bar.close()

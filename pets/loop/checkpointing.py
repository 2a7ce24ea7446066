"""The checkpoint hook: the whole ``LoopState`` every ``checkpoint_every`` steps
(``pets.checkpoint.save``), and what a stopped run left (the last good checkpoint)."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import jax
import jax.numpy as jnp

from .. import checkpoint
from ..precision import jit
from .core import NonFinite
from .state import LoopState

__all__ = ["Checkpointer"]


@jit
def _all_finite(tree) -> jax.Array:
    return jnp.all(jnp.array([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)]))


class Checkpointer:
    """Checkpoints of run ``run_id`` at ``path``; ``last_good``: the step of the last one
    written (the resumed one's, None before the first)."""

    def __init__(self, cfg, run_id: str, path: Path, env, store_sink,
                 last_good: Optional[int]):
        self.cfg, self.run_id, self.path, self.env = cfg, run_id, path, env
        self.store, self.last_good = store_sink, last_good

    def due(self, step: int) -> bool:
        return bool(self.cfg.checkpoint_every) and step % self.cfg.checkpoint_every == 0

    def __call__(self, s: LoopState) -> None:
        """Save ``s`` (after checking that every parameter is finite: NonFinite if not)
        and mark the run's progress."""
        if not bool(_all_finite((s.learner_state, s.ens_state))):
            raise NonFinite(s.step, "network parameters")
        checkpoint.save(self.path, self.run_id, s, self.env)
        self.last_good = s.step
        self.store.progress(s.step, "running")

    def kept(self) -> str:
        """What a diverged run keeps."""
        return (f"last good checkpoint (step {self.last_good}) kept at {self.path}"
                if self.last_good else "no checkpoint was written")

    def interrupted(self, err: BaseException, done: int) -> None:
        """Say on ``err.kept`` what a run interrupted after step ``done`` keeps."""
        # The file, not last_good: the signal may land after a checkpoint's rename and
        # before last_good is updated.
        last_good = checkpoint.header_step(self.path) or self.last_good
        err.kept = (f"run {self.run_id} stopped at step {done}; " + (
            f"its checkpoint of step {last_good} is kept at {self.path} (rows logged after it "
            f"are redone), rerun with --resume to continue from it" if last_good is not None
            else f"no checkpoint was written yet (checkpoint_every={self.cfg.checkpoint_every}),"
                 f" rerun to start it over"))

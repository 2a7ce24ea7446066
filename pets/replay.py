"""Preallocated numpy replay buffer that samples many minibatches at once.

A jitted update doing ``G`` gradient steps (``lax.scan``) wants all ``G`` minibatches in one
array of shape ``(G, B, ...)``: one host-to-device copy instead of ``G``. ``sample`` gives
exactly that. Terminations and truncations are kept apart: only ``terminated`` enters the
Bellman target (``1 - terminated`` masks the bootstrap); a truncated transition stores its
real final observation as ``next_obs`` and is bootstrapped like any other.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Batch", "ReplayBuffer", "buffer_bytes", "check_memory"]


class Batch(NamedTuple):
    """Transitions; leading axes ``(...)`` are whatever the caller asked for, e.g. ``(G, B)``.

    Attributes:
      obs: (..., d) float32 state x_t.
      action: (..., m) float32 action a_t in [-1, 1]^m.
      reward: (...) float32 r_t.
      next_obs: (..., d) float32 x_{t+1} (the true final observation on truncation).
      terminated: (...) float32, 1 where x_{t+1} is terminal (no bootstrap).
    """

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray


def buffer_bytes(capacity: int, obs_dim: int, act_dim: int) -> int:
    """Bytes of a full buffer: float32 obs and next_obs (d each), action (m), reward and
    terminated, per transition."""
    return 4 * (2 * obs_dim + act_dim + 2) * int(capacity)


# A run holds its buffer about twice at its peak: the arrays and a checkpoint's copy of them.
COPIES = 2


def check_memory(where: str, env: str, capacity: int, obs_dim: int, act_dim: int) -> None:
    """Refuse (ConfigError, one line) a replay buffer this machine's memory cannot hold,
    with its size and the largest capacity that fits (before anything is allocated: numpy
    would otherwise fail mid-run, or the run would swap)."""
    from lab.faults import human_bytes, machine_memory
    from lab.validation import ConfigError

    memory = machine_memory()
    need = COPIES * buffer_bytes(capacity, obs_dim, act_dim)
    if memory is None or need <= memory:
        return
    fits = memory // (COPIES * buffer_bytes(1, obs_dim, act_dim))
    raise ConfigError(f"{where}: a replay buffer of {capacity:,} transitions of {env} (obs "
                      f"{obs_dim}, action {act_dim}) needs {human_bytes(need)} of memory (held "
                      f"{COPIES}x at a checkpoint), more than this machine's "
                      f"{human_bytes(memory)}; lower buffer_size (or steps) to at most "
                      f"{fits:,}")


class ReplayBuffer:
    """A ring buffer of ``capacity`` transitions.

    Args:
      capacity: maximal number of stored transitions (oldest overwritten first).
      obs_dim: d.
      act_dim: m.
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int):
        if not (isinstance(capacity, int) and capacity >= 1):
            raise ValueError(f"capacity must be an integer >= 1, got {capacity!r}")
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros((capacity, act_dim), np.float32)
        self.reward = np.zeros((capacity,), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.terminated = np.zeros((capacity,), np.float32)
        self.size = 0
        self.pos = 0
        self.added = 0  # transitions ever added; == size while nothing was overwritten

    def __len__(self) -> int:
        return self.size

    def add(self, obs, action, reward, next_obs, terminated: bool) -> None:
        """Store one transition (truncation is not stored: it does not change the target)."""
        i = self.pos
        self.obs[i] = obs
        self.action[i] = action
        self.reward[i] = reward
        self.next_obs[i] = next_obs
        self.terminated[i] = float(terminated)
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.added += 1

    def add_batch(self, batch: Batch) -> None:
        """Store N transitions (a Batch with leading axis N) in order, as N ``add`` calls
        would (MBPO's model rollouts add ~10^5 at a time)."""
        n = int(np.shape(batch.reward)[0])
        if n == 0:
            return
        start, total = self.pos, n
        if n > self.capacity:  # only the newest capacity rows survive, where add puts them
            batch = Batch(*(np.asarray(x)[n - self.capacity:] for x in batch))
            start, n = (self.pos + n - self.capacity) % self.capacity, self.capacity
        idx = (start + np.arange(n)) % self.capacity
        for name, x in zip(Batch._fields, batch):
            getattr(self, name)[idx] = x
        self.pos = int((self.pos + total) % self.capacity)
        self.size = min(self.size + total, self.capacity)
        self.added += total

    def grow(self, capacity: int) -> None:
        """Enlarge to ``capacity`` as if it had been allocated that large from the start.

        Only possible while nothing has been overwritten (then the transitions sit in
        order at ``[0, size)``); used when a resumed run gets a larger step budget.
        """
        if capacity <= self.capacity:
            return
        if self.added != self.size:
            raise ValueError("cannot grow a replay buffer that has already wrapped around")
        for name in ("obs", "action", "reward", "next_obs", "terminated"):
            old = getattr(self, name)
            new = np.zeros((capacity,) + old.shape[1:], old.dtype)
            new[: self.size] = old[: self.size]
            setattr(self, name, new)
        self.capacity, self.pos = capacity, self.size

    def sample(self, rng: np.random.Generator, num_batches: int, batch_size: int) -> Batch:
        """``num_batches`` independent minibatches, uniform with replacement.

        Returns:
          Batch with leading axes ``(num_batches, batch_size)``.
        """
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, size=(num_batches, batch_size))
        return Batch(self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx],
                     self.terminated[idx])

    # -- checkpointing: only the filled part is saved --------------------------------------

    def state_dict(self) -> dict:
        n = self.size
        return {"capacity": self.capacity, "size": n, "pos": self.pos, "added": self.added,
                "obs": self.obs[:n].copy(), "action": self.action[:n].copy(),
                "reward": self.reward[:n].copy(), "next_obs": self.next_obs[:n].copy(),
                "terminated": self.terminated[:n].copy()}

    @classmethod
    def from_state_dict(cls, state: dict) -> "ReplayBuffer":
        obs_dim, act_dim = state["obs"].shape[1], state["action"].shape[1]
        buf = cls(int(state["capacity"]), obs_dim, act_dim)
        n = int(state["size"])
        for name in ("obs", "action", "reward", "next_obs", "terminated"):
            getattr(buf, name)[:n] = state[name]
        buf.size, buf.pos, buf.added = n, int(state["pos"]), int(state["added"])
        return buf

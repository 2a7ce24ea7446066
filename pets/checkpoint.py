"""One checkpoint of the environment loop: ``save`` / ``load`` of one ``LoopState``.

The loop's whole state is one NamedTuple, so what a checkpoint holds is written once (its
fields) and a resumed run continues from exactly the state the killed one had: networks,
optimisers, keys, the numpy generator, the replay buffer, the simulator mid-episode and the
bookkeeping. The payload is a pickle of ``{"run_id": ..., **fields}`` with JAX arrays as
numpy arrays, the generator as its bit-generator state, the buffer as its filled part and
the simulator as ``Env.get_state()``.

On disk (``encode``): a 56-byte header, then the payload::

    b"PETSCK01" | step (uint64 LE) | payload length (uint64 LE) | sha256 (32 bytes)

(the sha256 of the step, the length and the payload), so a file cut short at any byte or with any byte changed is detected on load (the length or
the digest disagrees) and refused in one line naming the file (``CheckpointError``), never
unpickled into a wrong state. Files of the older format (a bare pickle, no header) are still
loaded, with a one-line notice that they carry no checksum; one that does not unpickle is
refused the same way.

Writes (``write_file``) are atomic and durable: the bytes go to a temporary name in the same
folder, are fsynced, and are renamed over the checkpoint; the checkpoint they replace is kept
as ``NAME.prev`` (a hard link, so there is never a moment without a checkpoint). A kill or a
full disk mid-write leaves the previous checkpoint intact, and ``--resume`` on a checkpoint
that fails its check falls back to ``NAME.prev`` when that one passes (``resume_bytes``),
saying so. The cost is disk: two checkpoints per run instead of one.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import struct
import sys
from pathlib import Path
import jax
import numpy as np

from lab import faults
from lab import validation as v
from .envs import Env
from .loop.state import LoopState
from .replay import ReplayBuffer

__all__ = ["LoopState", "CheckpointError", "save", "load", "read", "to_numpy", "encode", "decode",
           "write_file", "resume_bytes", "step_of", "previous", "header_step"]


def to_numpy(tree):
    """A pytree of device arrays as numpy arrays (None stays None)."""
    return jax.tree.map(np.asarray, jax.device_get(tree))


class CheckpointError(v.InputError):
    """A checkpoint that fails its check (cut short, bytes changed, not a checkpoint): one
    line naming the file; nothing was loaded from it."""


_MAGIC = b"PETSCK01"
_HEADER = struct.Struct("<8sQQ32s")          # magic, step, payload length, sha256


def previous(path: Path) -> Path:
    """Where the checkpoint that ``path`` replaced is kept: ``NAME.prev``."""
    path = Path(path)
    return path.with_name(path.name + ".prev")


def encode(ck: dict) -> bytes:
    """The file bytes of the raw checkpoint ``ck`` (``{"run_id", "step", ...}``)."""
    payload = pickle.dumps(ck, protocol=pickle.HIGHEST_PROTOCOL)
    step = int(ck["step"])
    return _HEADER.pack(_MAGIC, step, len(payload), _digest(step, payload)) + payload


def _digest(step: int, payload: bytes) -> bytes:
    """sha256 over the header's step and length and the payload: a changed byte anywhere
    after the magic is caught."""
    return hashlib.sha256(struct.pack("<QQ", step, len(payload)) + payload).digest()


def _check(blob: bytes, path) -> tuple[int | None, bytes]:
    """(step, payload) of a checkpoint's bytes after its check; step None for the older
    format (no header). Raises CheckpointError saying what is wrong."""
    if not blob.startswith(_MAGIC):
        if blob[:1] == b"\x80":                     # a pickle: the format before checksums
            return None, blob
        what = "an empty file" if not blob else "not a checkpoint (no PETSCK01 header)"
        raise CheckpointError(f"checkpoint {path} is {what}")
    if len(blob) < _HEADER.size:
        raise CheckpointError(f"checkpoint {path} is cut short ({len(blob)} bytes, less than "
                              f"its {_HEADER.size}-byte header)")
    _, step, n, digest = _HEADER.unpack_from(blob)
    payload = blob[_HEADER.size:]
    if len(payload) != n:
        raise CheckpointError(f"checkpoint {path} is {'cut short' if len(payload) < n else 'too long'} "
                              f"({len(payload):,} bytes after the header, its header says {n:,})")
    if _digest(step, payload) != digest:
        raise CheckpointError(f"checkpoint {path} is corrupted (its sha256 does not match its "
                              f"header: bytes were changed)")
    return step, payload


def _unpickle(step: int | None, payload: bytes, path) -> dict:
    try:
        ck = pickle.loads(payload)
    except Exception as err:                      # a pickle cut short raises many kinds
        raise CheckpointError(f"checkpoint {path} does not load ({type(err).__name__}: "
                              f"{' '.join(str(err).split())[:80]})") from None
    if not isinstance(ck, dict) or "step" not in ck or "run_id" not in ck:
        raise CheckpointError(f"checkpoint {path} is not a checkpoint (no run id and step)")
    if step is not None and step != ck["step"]:   # only if the digest collided
        raise CheckpointError(f"checkpoint {path} says step {step} in its header and "
                              f"{ck['step']} inside")
    return ck


def decode(blob: bytes, path) -> dict:
    """The raw checkpoint in file bytes ``blob`` (read from ``path``, named in errors)."""
    step, payload = _check(blob, path)
    ck = _unpickle(step, payload, path)
    if step is None:
        print(f"note: checkpoint {path} is of the older format without a checksum; loaded "
              f"unverified", file=sys.stderr)
    return ck


def step_of(blob: bytes, path) -> int:
    """The step of a checkpoint's bytes, checked (the older format: unpickled to see it)."""
    step, payload = _check(blob, path)
    return _unpickle(None, payload, path)["step"] if step is None else step


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:                               # pragma: no cover - not on POSIX
        return
    try:
        os.fsync(fd)
    except OSError:                               # pragma: no cover - some file systems
        pass
    finally:
        os.close(fd)


def write_file(path: Path, blob: bytes) -> None:
    """Make ``blob`` the checkpoint at ``path``, atomically (module docstring): the old one
    becomes ``NAME.prev``. A write the machine refuses (a full disk, a file-size limit)
    raises ``faults.WriteFailed`` and leaves the old checkpoint as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    keep = path.with_name(f".{path.name}.prev.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(blob)
            f.flush()
            os.fsync(f.fileno())
        if path.exists():
            keep.unlink(missing_ok=True)
            try:
                os.link(path, keep)               # the old checkpoint stays at path meanwhile
            except OSError:
                keep.write_bytes(path.read_bytes())
            os.replace(keep, previous(path))
        os.replace(tmp, path)
        _fsync_folder(path.parent)
    except BaseException as err:          # a full disk, or Ctrl-C mid-write: no litter
        tmp.unlink(missing_ok=True)
        keep.unlink(missing_ok=True)
        if not isinstance(err, OSError):
            raise
        kept = (f"the previous checkpoint is kept at {path}" if path.exists()
                else "no checkpoint was written")
        raise faults.write_failure(path, err, kept) or err from None


def header_step(path: Path) -> int | None:
    """The step a checkpoint file's header names (its first 56 bytes only, unverified), or
    None (no file, the older format): for saying what an interrupted run left."""
    try:
        with open(path, "rb") as f:
            head = f.read(_HEADER.size)
    except OSError:
        return None
    if len(head) < _HEADER.size or not head.startswith(_MAGIC):
        return None
    return _HEADER.unpack(head)[1]


def resume_bytes(path: Path, start_over: str) -> tuple[bytes, Path]:
    """The bytes to resume from and the file they came from: ``path`` if it passes its
    check, else ``NAME.prev`` if that one does (saying in one line on stderr that ``path``
    was refused and which step the run goes back to). Neither: ``CheckpointError`` naming
    ``path``, what is wrong and ``start_over`` (how to start the run over)."""
    path = Path(path)
    try:
        if not path.exists():             # deleted by hand, or lost with its disk
            raise CheckpointError(f"checkpoint {path} is missing")
        blob = path.read_bytes()
        step_of(blob, path)
        return blob, path
    except CheckpointError as err:
        refused = err
    prev = previous(path)
    if prev.exists():
        old = prev.read_bytes()
        try:
            step = step_of(old, prev)
        except CheckpointError:
            pass
        else:
            print(f"refused: {refused}; resuming from the previous checkpoint {prev} "
                  f"(step {step})", file=sys.stderr)
            return old, prev
    raise CheckpointError(f"{refused}, and no good previous checkpoint is kept; "
                          f"{start_over}") from None


def save(path: Path, run_id: str, state: LoopState, env: Env) -> None:
    """Write ``state`` (with ``env``'s simulator state) as the checkpoint of ``run_id``
    (``encode``, ``write_file``)."""
    fields = state._replace(
        learner_state=to_numpy(state.learner_state), ens_state=to_numpy(state.ens_state),
        key=np.asarray(state.key), rng=state.rng.bit_generator.state,
        buffer=state.buffer.state_dict(), env_state=env.get_state(),
        evals=list(state.evals), ep_returns=list(state.ep_returns),
        model=None if state.model is None else _mbpo().to_disk(state.model),
        pets_rng=None if state.pets_rng is None else state.pets_rng.bit_generator.state)
    write_file(path, encode({"run_id": run_id, **fields._asdict()}))


def read(path: Path) -> dict:
    """The raw checkpoint ``{"run_id", *LoopState fields}`` (numpy leaves, nothing restored),
    after its check (``CheckpointError`` if it fails)."""
    path = Path(path)
    return decode(path.read_bytes(), path)


def load(path: Path, run_id: str, env: Env | None = None,
         start_over: str = "delete it to start the run over") -> LoopState:
    """The LoopState of ``run_id``'s checkpoint at ``path`` (or of ``NAME.prev`` when
    ``path`` fails its check: ``resume_bytes``), live again.

    JAX trees become device arrays, the generator and buffer are rebuilt, and, if ``env``
    is given, the simulator is put back mid-episode. A checkpoint of another run raises
    ConfigError; one that fails its check with no good previous one, CheckpointError.
    """
    blob, used = resume_bytes(path, start_over)
    ck = decode(blob, used)
    other = ck.pop("run_id")
    if other != run_id:
        raise v.ConfigError(f"checkpoint {path} belongs to run {other}, not {run_id}")
    if "sac_state" in ck:   # written before the field's name was the learner's
        ck["learner_state"] = ck.pop("sac_state")
    state = LoopState(**{"model": None, **ck})  # checkpoints before MBPO have no model
    rng = np.random.default_rng()
    rng.bit_generator.state = state.rng
    pets_rng = None
    if state.pets_rng is not None:
        pets_rng = np.random.default_rng()
        pets_rng.bit_generator.state = state.pets_rng
    if env is not None:
        env.set_state(state.env_state)
    as_jax = lambda tree: jax.tree.map(jax.numpy.asarray, tree)  # noqa: E731
    return state._replace(learner_state=as_jax(state.learner_state),
                          ens_state=as_jax(state.ens_state),
                          key=jax.numpy.asarray(state.key), rng=rng, pets_rng=pets_rng,
                          buffer=ReplayBuffer.from_state_dict(state.buffer),
                          model=None if state.model is None else _mbpo().from_disk(state.model))


def _mbpo():
    from . import mbpo  # only MBPO checkpoints need it

    return mbpo

"""pets.checkpoint under faults: a checkpoint cut short at any byte or with any byte changed
is refused in one line naming the file (never unpickled into a wrong state), the previous
checkpoint is the fallback, an older checkpoint without a checksum still loads (saying so),
and a write that the disk refuses keeps the old checkpoint."""
import errno
import os
import pickle

import numpy as np
import pytest
from hypothesis import given, strategies as st

pytest.importorskip("flax")
pytest.importorskip("gymnasium")

from lab import faults  # noqa: E402
from pets import checkpoint as ck  # noqa: E402

RAW = {"run_id": "sac-InvertedPendulum-v5-0-abc", "step": 120, "ep_len": 7,
       "buffer": {"obs": np.arange(600, dtype=np.float32).reshape(150, 4)},
       "key": np.array([1, 2], dtype=np.uint32)}
BLOB = ck.encode(RAW)


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys() and a["step"] == b["step"]
    np.testing.assert_array_equal(a["buffer"]["obs"], b["buffer"]["obs"])


def test_an_intact_checkpoint_decodes_to_what_was_encoded():
    """The control for the two properties below: the same bytes, unharmed, load."""
    _same(ck.decode(BLOB, "x.pkl"), RAW)
    assert ck.step_of(BLOB, "x.pkl") == 120


@given(st.integers(0, len(BLOB) - 1))
def test_a_checkpoint_cut_short_at_any_byte_is_refused_naming_the_file(cut):
    with pytest.raises(ck.CheckpointError, match=r"^checkpoint x\.pkl is ") as err:
        ck.decode(BLOB[:cut], "x.pkl")
    assert "\n" not in str(err.value)


@given(st.integers(0, len(BLOB) - 1), st.integers(1, 255))
def test_a_checkpoint_with_any_byte_changed_is_refused(at, flip):
    bad = bytearray(BLOB)
    bad[at] ^= flip
    with pytest.raises(ck.CheckpointError, match=r"^checkpoint x\.pkl is "):
        ck.decode(bytes(bad), "x.pkl")


def test_an_older_checkpoint_without_a_checksum_loads_and_says_so(capsys):
    legacy = pickle.dumps(RAW, protocol=pickle.HIGHEST_PROTOCOL)
    _same(ck.decode(legacy, "old.pkl"), RAW)
    assert "old.pkl is of the older format without a checksum; loaded unverified" in \
        capsys.readouterr().err
    with pytest.raises(ck.CheckpointError, match=r"checkpoint old\.pkl does not load"):
        ck.decode(legacy[: len(legacy) // 2], "old.pkl")


def _write(path, step):
    ck.write_file(path, ck.encode({**RAW, "step": step}))


@pytest.mark.parametrize("harm", ["truncate", "flip", "empty", "missing"])
def test_resume_falls_back_to_the_previous_checkpoint_and_says_which(tmp_path, capsys, harm):
    path = tmp_path / "run.pkl"
    for step in (60, 120, 180):                  # three writes: .prev holds the second
        _write(path, step)
    assert ck.step_of(ck.previous(path).read_bytes(), "p") == 120
    blob = path.read_bytes()
    if harm == "truncate":
        path.write_bytes(blob[: len(blob) * 2 // 3])
    elif harm == "flip":
        path.write_bytes(blob[:100] + bytes([blob[100] ^ 1]) + blob[101:])
    elif harm == "empty":
        path.write_bytes(b"")
    else:
        path.unlink()
    got, used = ck.resume_bytes(path, "start over")
    assert used == ck.previous(path) and ck.step_of(got, used) == 120
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"refused: checkpoint {path}")
    assert err.endswith(f"resuming from the previous checkpoint {used} (step 120)")


def test_with_no_good_previous_checkpoint_resume_says_how_to_start_over(tmp_path):
    path = tmp_path / "run.pkl"
    _write(path, 60)                             # one write: no .prev
    path.write_bytes(path.read_bytes()[:-1])
    with pytest.raises(ck.CheckpointError, match=rf"^checkpoint {path} is cut short .*no good "
                                                 rf"previous checkpoint is kept; delete it"):
        ck.resume_bytes(path, "delete it to start the run over")
    _write(path, 120)                            # .prev is now the cut one: also refused
    path.write_bytes(b"junk")
    with pytest.raises(ck.CheckpointError, match="no good previous checkpoint"):
        ck.resume_bytes(path, "x")


@pytest.mark.parametrize("fail_at", ["write", "fsync", "rename"])   # early, mid, late
def test_a_write_the_disk_refuses_keeps_the_old_checkpoint(tmp_path, monkeypatch, fail_at):
    path = tmp_path / "run.pkl"
    _write(path, 60)
    good = path.read_bytes()
    enospc = OSError(errno.ENOSPC, "No space left on device")

    def refuse(*args, **kwargs):
        raise enospc
    if fail_at == "write":
        import builtins
        real_open = builtins.open

        class Full:
            def __init__(self, f):
                self.f = f

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                self.f.close()

            def write(self, data):                # half of it lands, then the disk is full
                self.f.write(data[: len(data) // 2])
                raise enospc

        monkeypatch.setattr(builtins, "open", lambda p, mode="r", *a, **k: Full(real_open(
            p, mode, *a, **k)) if str(p).endswith(".tmp") and "w" in mode else real_open(
            p, mode, *a, **k))
    elif fail_at == "fsync":
        monkeypatch.setattr(os, "fsync", refuse)
    else:
        monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(faults.WriteFailed, match=rf"^cannot write {path}: the disk is full "
                                                 rf"\(ENOSPC\); the previous checkpoint is kept"):
        _write(path, 120)
    monkeypatch.undo()
    assert path.read_bytes() == good and ck.step_of(good, path) == 60
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".prev")) == \
        ["run.pkl"]                               # no temporary file left behind


# -- a replay buffer the machine cannot hold ---------------------------------------------------

def test_a_replay_buffer_beyond_memory_is_refused_before_anything_is_made(tmp_path, capsys):
    from lab.cli import main
    huge = "9000000000000"
    store = tmp_path / "s.sqlite"
    assert main(["train", "--agent", "sac", "--env", "Hopper-v5", "--steps", huge,
                 "--buffer-size", huge, "--store", str(store), "--checkpoint-dir",
                 str(tmp_path / "ck"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "a replay buffer of 9,000,000,000,000 transitions of Hopper-v5 " \
        "(obs 11, action 3) needs 1.94 PB of memory" in err
    assert "; lower buffer_size (or steps) to at most " in err and not store.exists()
    sweep = tmp_path / "huge.toml"
    sweep.write_text(f"name = 'huge'\nsteps = {huge}\nbuffer_size = {huge}\n[[study]]\n"
                     f"name = 'S'\nenv = 'Hopper-v5'\nagents = [{{ agent = 'sac' }}]\n")
    for extra in (["--dry-run"], []):
        assert main(["train-sweep", str(sweep), "--store", str(store), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert err.startswith("error: run ") and "needs 1.94 PB of memory" in err
        assert not store.exists()


def test_a_replay_buffer_that_fits_passes():
    """The control: the paper's 10^6 transitions of Hopper (~0.2 GB) pass the same check."""
    from pets.replay import buffer_bytes, check_memory
    check_memory("run r", "Hopper-v5", 1_000_000, 11, 3)
    assert buffer_bytes(1_000_000, 11, 3) == 4 * 27 * 1_000_000

"""MBPO and PETS-MBPO (pets.mbpo and the mbpo branch of pets.train), at tiny sizes."""
from __future__ import annotations


from pathlib import Path

import numpy as np
import pytest

jax = pytest.importorskip("jax")
pytest.importorskip("flax")
pytest.importorskip("gymnasium")

from lab import validation as v  # noqa: E402
from pets.config import make_config  # noqa: E402
from pets.dynamics import DynamicsConfig  # noqa: E402
from pets.mbpo import MBPO, MBPOConfig, mix, model_capacity, n_real, rollout_length  # noqa: E402
from pets.replay import Batch, ReplayBuffer  # noqa: E402
from pets.sac import SAC, SACConfig  # noqa: E402
from pets.termination import termination_fn  # noqa: E402
from pets.train import train  # noqa: E402


def test_rollout_schedule_and_model_buffer_sizes():
    cfg = MBPOConfig()  # Hopper: (20, 150, 1, 15), epochs of 1000 steps
    assert [rollout_length(cfg, t) for t in (0, 20_999, 85_000, 150_000, 400_000)] == \
        [1, 1, 8, 15, 15]
    # 100k rollouts x 4 rounds per epoch x k, for the last 1 epoch
    assert model_capacity(cfg, 1) == 400_000 and model_capacity(cfg, 15) == 6_000_000
    ant = MBPOConfig(rollout_schedule=(20, 100, 1, 25), model_retain_epochs=2)
    assert rollout_length(ant, 60_000) == 13 and model_capacity(ant, 13) == 2 * 400_000 * 13
    assert n_real(cfg, 256) == 12


def _buffer(n, reward, d=3, m=1):
    b = ReplayBuffer(n, d, m)
    b.add_batch(Batch(np.zeros((n, d)), np.zeros((n, m)), np.full(n, reward),
                      np.zeros((n, d)), np.zeros(n)))
    return b


def test_every_minibatch_has_the_configured_real_model_mix():
    cfg = MBPOConfig(real_ratio=0.25)
    real, model = _buffer(50, 1.0), _buffer(70, 0.0)
    batch = mix(cfg, np.random.default_rng(0), real, model, 7, 40)
    assert batch.reward.shape == (7, 40)
    np.testing.assert_array_equal(batch.reward.sum(axis=1), np.full(7, 10.0))
    np.testing.assert_array_equal(batch.reward[:, :10], 1.0)
    # an empty model buffer: all real
    empty = ReplayBuffer(5, 3, 1)
    assert mix(cfg, np.random.default_rng(0), real, empty, 2, 8).reward.sum() == 16.0


def test_add_batch_equals_repeated_add():
    rng = np.random.default_rng(0)
    data = Batch(rng.normal(size=(23, 2)), rng.normal(size=(23, 1)), rng.normal(size=23),
                 rng.normal(size=(23, 2)), (rng.random(23) < 0.3).astype(float))
    a, b = ReplayBuffer(10, 2, 1), ReplayBuffer(10, 2, 1)
    a.add_batch(Batch(*(x[:4] for x in data)))
    a.add_batch(Batch(*(x[4:] for x in data)))
    for i in range(23):
        b.add(*(x[i] for x in data))
    for name in Batch._fields + ("pos", "size", "added"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_rollouts_stop_at_terminal_states():
    # InvertedPendulum terminates at |angle| > 0.2: an untrained model and policy reach it
    # within a few of the 6 steps for many rollouts.
    sac = SAC(SACConfig(hidden=(8,)), 4, 1)
    cfg = MBPOConfig(rollout_batch_size=300, rollout_chunk=128, rollout_schedule=(0, 1, 6, 6))
    model = MBPO(cfg, DynamicsConfig(ensemble_size=2, elites=1, model_hidden=(8,),
                                     weight_decays=(0.0, 0.0), max_epochs=2),
                 sac, "InvertedPendulum-v5", 400)
    rng = np.random.default_rng(0)
    real = ReplayBuffer(400, 4, 1)
    obs = rng.uniform(-0.15, 0.15, size=(400, 4)).astype(np.float32)  # non-terminal starts
    real.add_batch(Batch(obs, rng.uniform(-1, 1, (400, 1)), np.ones(400),
                         obs + rng.normal(scale=0.3, size=(400, 4)), np.zeros(400)))
    state = model.init(np.random.SeedSequence(0))
    state, metrics = model.round(state, sac.init(jax.random.PRNGKey(1)), real, 0)
    buf = state.buffer
    assert metrics["rollout_length"] == 6 and 0 < buf.terminated.sum() < len(buf)
    term = termination_fn("InvertedPendulum-v5")
    # stored terminal flags are the rule's; no stored transition starts from a terminal state
    n = len(buf)
    np.testing.assert_array_equal(buf.terminated[:n], np.asarray(term(buf.next_obs[:n])))
    assert not np.asarray(term(buf.obs[:n])).any()
    # the alive mask of one chunk: a rollout is alive at t+1 iff alive and not terminal at t
    actor = sac.init(jax.random.PRNGKey(1)).actor_params
    batch, alive = model._rollout(6, state.dynamics, actor, jax.random.PRNGKey(3), real.obs[:128])
    alive, t = np.asarray(alive), np.asarray(batch.terminated) > 0
    np.testing.assert_array_equal(alive[1:], alive[:-1] & ~t[:-1])
    assert alive[0].all() and not alive[-1].all()
    assert len(buf) == round(metrics["rollout_mean_length"] * 300)


from model_based_configs import tiny_config as _tiny  # noqa: E402  (shared with test_pets_pomp.py)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mbpo")
    a = train(_tiny(tmp / "a", "pets-mbpo", 140, log_every=20))
    b = train(_tiny(tmp / "b", "pets-mbpo", 140, log_every=20))
    short = train(_tiny(tmp / "c", "pets-mbpo", 139, log_every=20))
    return a, b, short, tmp / "a"          # the last: the folder of a's store


def test_pets_mbpo_same_seed_same_bits(runs):
    a, b, *_ = runs
    for x, y in zip(jax.tree.leaves((a.learner_state, a.langevin_state, a.model_state.dynamics)),
                    jax.tree.leaves((b.learner_state, b.langevin_state, b.model_state.dynamics))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    ma, mb = a.model_state.buffer, b.model_state.buffer
    assert len(ma) == len(mb) > 0
    np.testing.assert_array_equal(ma.next_obs, mb.next_obs)
    assert a.thompson_actions == b.thompson_actions > 0
    assert a.model_state.k == 2 and int(a.model_state.fit.epochs) == 3
    # the model buffer is sized by the config: 1 epoch x 150 rollouts x (50 / 40) rounds x k=2
    assert ma.capacity == model_capacity(_tiny(None, "mbpo", 140).mbpo, 2) == 375


def test_pets_mbpo_every_chain_moves_each_step(runs):
    a, _, short, _ = runs  # the same run one step shorter: the last step moved every chain
    for x, y in zip(jax.tree.leaves(a.langevin_state.params),
                    jax.tree.leaves(short.langevin_state.params)):
        diff = np.abs(np.asarray(x) - np.asarray(y)).reshape(x.shape[0], -1).max(axis=1)
        assert np.all(diff > 0), diff


def test_mbpo_checkpoint_and_resume_equals_the_uninterrupted_run(tmp_path, runs):
    # Killed at step 100 (a checkpoint, between two model rounds), resumed to 140: the same
    # bits as the uninterrupted run of the fixture (which never checkpointed).
    full = runs[0]
    train(_tiny(tmp_path, "pets-mbpo", 100, checkpoint_every=100, log_every=20))
    resumed = train(_tiny(tmp_path, "pets-mbpo", 140, checkpoint_every=100, log_every=20),
                    resume=True)
    for x, y in zip(jax.tree.leaves((full.learner_state, full.langevin_state,
                                     full.model_state.dynamics)),
                    jax.tree.leaves((resumed.learner_state, resumed.langevin_state,
                                     resumed.model_state.dynamics))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    np.testing.assert_array_equal(full.model_state.buffer.obs, resumed.model_state.buffer.obs)
    assert full.evals == resumed.evals
    # The logged rows too, the last model round's metrics included: the row at step 120 comes
    # after the resume and before the next round (at 140), so it needs the checkpointed ones.
    logged = [_metric_rows(Path(c.store)) for c in
              (_tiny(runs[3], "pets-mbpo", 140), _tiny(tmp_path, "pets-mbpo", 140))]
    assert ("model_holdout_mse", 120) in {(name, step) for step, name, _ in logged[0]}
    assert logged[0] == logged[1]


def _metric_rows(store: Path) -> list:
    """(step, name, value) of every logged metric except wall-clock speed."""
    import sqlite3
    with sqlite3.connect(store) as db:
        return db.execute("SELECT step, name, value FROM pets_metrics WHERE name != "
                          "'steps_per_sec' ORDER BY step, name").fetchall()


def test_mbpo_paper_preset_and_bad_input():
    c = make_config(agent="mbpo", env="HalfCheetah-v5", preset="paper")
    assert (c.sac.gradient_steps, c.sac.target_entropy, c.mbpo.rollout_schedule,
            c.steps) == (40, -3.0, (20, 150, 1, 1), 400_000)
    h = make_config(agent="pets-mbpo", env="HumanoidTruncated-v5", preset="paper")
    assert (h.mbpo.model_train_freq, h.dynamics.model_hidden[0], h.sac.target_entropy) == \
        (1000, 400, -2.0)
    assert make_config(agent="mbpo", env="Hopper-v5", preset="paper", gradient_steps=3) \
        .sac.gradient_steps == 3  # an explicit field beats the preset
    for bad, field in [(dict(real_ratio=1.5), "real_ratio"),
                       (dict(rollout_schedule=(5, 5, 1, 1)), "rollout_schedule"),
                       (dict(weight_decays=(1e-4,)), "weight_decays")]:
        with pytest.raises(v.ConfigError, match=field) as e:
            make_config(agent="mbpo", steps=10_000, **bad)
        assert "\n" not in str(e.value)


def test_cli_has_every_mbpo_field_and_rejects_bad_values(capsys):
    import dataclasses

    from pets.cli import build_parser, main

    help_text = build_parser().format_help() + build_parser()._subparsers._group_actions[0] \
        .choices["train"].format_help()
    for cls in (MBPOConfig, DynamicsConfig):
        for f in dataclasses.fields(cls):
            assert "--" + f.name.replace("_", "-") in help_text, f.name
    for bad, field in [(["--rollout-schedule", "20,10,1,1"], "rollout_schedule"),
                       (["--weight-decays", "1e-4,x"], "weight_decays"),
                       (["--real-ratio", "2"], "real_ratio")]:
        assert main(["train", "--agent", "mbpo", "--no-progress", *bad]) == 2
        err = capsys.readouterr().err
        assert field in err and err.count("\n") == 1, err


def test_cli_preset_paper_is_applied():
    # "--preset paper" is the string "paper", not None (the theory side's none-word for
    # optional numbers); the preset's MBPO values reach the config.
    from lab.validation import option_values
    from pets.cli import build_parser

    args, _ = build_parser().parse_known_args(["train", "--agent", "mbpo", "--env",
                                               "InvertedPendulum-v5", "--preset", "paper"])
    cfg = make_config(**option_values(args, args.pets_kinds))
    assert (cfg.preset, cfg.learning_starts, cfg.sac.gradient_steps, cfg.mbpo.epoch_length) == \
        ("paper", 500, 10, 250)


def test_mbpo_at_real_ratio_one_is_sac_bit_for_bit(tmp_path):
    # Every minibatch all real: the model is trained and rolled out (its own random streams)
    # but never read, so MBPO is SAC with the same SACConfig, bit for bit. This is what lets
    # the README's InvertedPendulum ablation run SAC at G = 10 for "MBPO, real ratio 1".
    # Control: at real ratio 0.5 the model rows change the updates.
    sac = train(_tiny(tmp_path / "s", "sac", 100))
    one = train(_tiny(tmp_path / "m", "mbpo", 100, real_ratio=1.0))
    half = train(_tiny(tmp_path / "h", "mbpo", 100, real_ratio=0.5))
    assert len(one.model_state.buffer) > 0  # the model side did run
    for x, y in zip(jax.tree.leaves(sac.learner_state), jax.tree.leaves(one.learner_state)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert sac.episode_returns == one.episode_returns
    assert not all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in
                   zip(jax.tree.leaves(sac.learner_state), jax.tree.leaves(half.learner_state)))

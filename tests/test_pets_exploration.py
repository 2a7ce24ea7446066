"""eps-sac, the ε-uniform control of PETS-SAC: SAC whose action is, with probability ε_t, drawn
uniformly from the box instead of from the policy. With ε = 0 it is SAC bit for bit; it resumes
exactly on the classic-control MountainCar; its run id holds ε, and it refuses the other PETS
settings."""
import jax
import numpy as np
import pytest

pytest.importorskip("flax")
pytest.importorskip("gymnasium")

from pets import checkpoint  # noqa: E402
from pets.train import checkpoint_path, make_config, run_id_of, train  # noqa: E402
from lab.validation import ConfigError  # noqa: E402

TINY = dict(env="MountainCarContinuous-v0", steps=240, learning_starts=80, eval_every=120,
            eval_episodes=1, log_every=40, hidden=(16, 16), batch_size=16, progress=False)


def _cfg(tmp_path, name, **kw):
    return make_config(**{**TINY, "store": str(tmp_path / f"{name}.sqlite"),
                          "checkpoint_dir": str(tmp_path / f"ck-{name}"), **kw})


def _params(result):
    return jax.tree.leaves(result.learner_state)


def test_epsilon_zero_is_sac_bit_for_bit_and_epsilon_half_is_not(tmp_path):
    sac = train(_cfg(tmp_path, "sac", agent="sac", seed=1))
    zero = train(_cfg(tmp_path, "zero", agent="eps-sac", epsilon=0.0, seed=1))
    assert zero.thompson_actions == 0
    assert zero.evals == sac.evals
    for x, y in zip(_params(sac), _params(zero)):
        np.testing.assert_array_equal(x, y)
    # Negative control: ε = 0.5 takes about half of the 160 learning steps' actions uniformly
    # (Binomial(160, 1/2): 50..110 is beyond 9 standard deviations), and its numbers differ.
    half = train(_cfg(tmp_path, "half", agent="eps-sac", epsilon=0.5, seed=1))
    assert 50 < half.thompson_actions < 110
    assert any(not np.array_equal(x, y) for x, y in zip(_params(sac), _params(half)))


def test_resume_mid_episode_equals_the_uninterrupted_run(tmp_path):
    full = train(_cfg(tmp_path, "full", agent="eps-sac", epsilon=0.5))
    cut = _cfg(tmp_path, "cut", agent="eps-sac", epsilon=0.5, checkpoint_every=150)
    train(cut, stop_at=150)
    assert checkpoint.read(checkpoint_path(cut))["ep_len"] > 0  # 999-step episodes: mid-way
    resumed = train(cut, resume=True)
    assert resumed.evals == full.evals and resumed.episode_returns == full.episode_returns
    assert resumed.thompson_actions == full.thompson_actions
    for x, y in zip(_params(full), _params(resumed)):
        np.testing.assert_array_equal(x, y)


def test_run_id_holds_epsilon_and_other_pets_settings_are_refused():
    base = make_config(agent="eps-sac", env="MountainCarContinuous-v0")
    for unread in (dict(n_init=3), dict(n_chains=2), dict(action_search="dbas")):
        with pytest.raises(ConfigError, match=f"eps-sac does not read {next(iter(unread))}"):
            make_config(agent="eps-sac", env="MountainCarContinuous-v0", **unread)
    assert run_id_of(make_config(agent="eps-sac", env="MountainCarContinuous-v0",
                                 epsilon=0.1)) != run_id_of(base)
    # A sparse threshold at its default keeps the id; another one changes it.
    reacher = make_config(agent="sac", env="SparseReacher-v5")
    assert run_id_of(make_config(agent="sac", env="SparseReacher-v5",
                                 sparse_threshold=0.1)) != run_id_of(reacher)


def test_a_model_based_agent_on_an_env_without_termination_rule_is_one_line(monkeypatch):
    from pets import termination

    monkeypatch.delitem(termination.TERMINATIONS, "MountainCarContinuous")
    with pytest.raises(ConfigError, match="rolls out a model and needs the env's termination"):
        make_config(agent="mbpo", env="MountainCarContinuous-v0")
    make_config(agent="eps-sac", env="MountainCarContinuous-v0")  # model-free: fine


@pytest.mark.parametrize("argv, field", [
    (["--agent", "pets-sac", "--env", "MountainCarContinuous-v0", "--preset", "paper"],
     "preset 'paper' has no values for agent pets-sac on MountainCarContinuous-v0"),
    (["--agent", "sac", "--env", "MountainCar-v0"], "TrainConfig.env must be one of"),
    (["--agent", "sac", "--env", "SparseReacher-v5", "--sparse-threshold", "0.5"],
     r"TrainConfig.sparse_threshold must be in \(0.0, 0.2\]"),
    (["--agent", "sac", "--env", "Hopper-v5", "--sparse-threshold", "0.1"],
     "applies only to the sparse-reward envs"),
])
def test_bad_exploration_settings_are_one_line_and_exit_2(tmp_path, capsys, argv, field):
    from pets.cli import main

    assert main(["train", *argv, "--store", str(tmp_path / "s.sqlite")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ")
    assert __import__("re").search(field, err)
    assert not (tmp_path / "s.sqlite").exists()  # refused before any work

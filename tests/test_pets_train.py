"""pets.train / pets.cli: a short run is deterministic; checkpoint + resume = uninterrupted."""
import sqlite3

import jax
import numpy as np
import pytest

pytest.importorskip("flax")
pytest.importorskip("gymnasium")

from pets import checkpoint  # noqa: E402
from pets.cli import main  # noqa: E402
from pets.train import checkpoint_path, make_config, train  # noqa: E402
from lab.validation import ConfigError  # noqa: E402

TINY = dict(env="InvertedPendulum-v5", steps=240, learning_starts=80, eval_every=120,
            eval_episodes=1, log_every=40, hidden=(16, 16), batch_size=16, n_chains=3,
            chains_per_step=2, n_init=3, n_grad_steps=3, epsilon=0.5, progress=False)


def _cfg(tmp_path, name, **kw):
    from pets.config import read_by   # TINY's PETS sizes go to the agents that read them
    return make_config(**{**read_by(kw.get("agent", "sac"), TINY),
                          "store": str(tmp_path / f"{name}.sqlite"),
                          "checkpoint_dir": str(tmp_path / f"ck-{name}"), **kw})


def _leaves(result):
    return jax.tree.leaves((result.learner_state, result.langevin_state))


def _same(a, b):
    assert a.evals == b.evals and a.episode_returns == b.episode_returns
    assert a.thompson_actions == b.thompson_actions
    for x, y in zip(_leaves(a), _leaves(b)):
        np.testing.assert_array_equal(x, y)


def _rows(path, run_id):
    db = sqlite3.connect(path)
    evals = db.execute("SELECT step, mean_return, returns_json FROM pets_evals WHERE run_id=? "
                       "ORDER BY step", (run_id,)).fetchall()
    metrics = db.execute("SELECT step, name, value FROM pets_metrics WHERE run_id=? AND "
                         "name!='steps_per_sec' ORDER BY step, name", (run_id,)).fetchall()
    return evals, metrics


def test_short_pets_run_is_deterministic_for_a_seed(tmp_path):
    a = train(_cfg(tmp_path, "a", agent="pets-sac", seed=3))
    b = train(_cfg(tmp_path, "b", agent="pets-sac", seed=3))
    _same(a, b)
    assert a.thompson_actions > 0 and len(a.evals) == 2
    c = train(_cfg(tmp_path, "c", agent="pets-sac", seed=4))
    assert a.episode_returns != c.episode_returns
    assert _rows(tmp_path / "a.sqlite", a.run_id) == _rows(tmp_path / "b.sqlite", b.run_id)


@pytest.mark.parametrize("agent, extra", [
    ("pets-sac", dict(action_search="dbas", dbas_samples=40, dbas_iterations=2,
                      dbas_components=2, dbas_quantile=0.75)),
    ("sac", {}),
])
def test_checkpoint_and_resume_equals_the_uninterrupted_run(tmp_path, agent, extra):
    full = train(_cfg(tmp_path, "full", agent=agent, **extra))
    # The same run, killed after `cut` steps (a checkpoint there), then resumed to 240. The cut
    # must fall mid-episode, so that the simulator state itself is restored: if step 150 ends
    # an episode, cut at 151 (of two consecutive steps at most one ends an episode). Which one
    # it is no longer depends on jax_enable_x64 (pets.precision; tests/test_pets_precision.py).
    for cut in (150, 151):
        first = _cfg(tmp_path, f"cut{cut}", agent=agent, steps=cut, checkpoint_every=cut, **extra)
        train(first)
        if checkpoint.read(checkpoint_path(first))["ep_len"] > 0:
            break
    else:
        pytest.fail("both cuts fell on an episode boundary")
    resumed = train(_cfg(tmp_path, f"cut{cut}", agent=agent, checkpoint_every=cut, **extra),
                    resume=True)
    _same(full, resumed)
    assert _rows(tmp_path / "full.sqlite", full.run_id) == \
        _rows(tmp_path / f"cut{cut}.sqlite", resumed.run_id)


def test_presets_and_explicit_fields():
    cfg = make_config(agent="pets-sac", env="Hopper-v5", preset="paper")
    assert (cfg.thompson.epsilon, cfg.thompson.n_grad_steps, cfg.thompson.grad_lr,
            cfg.langevin.n_chains) == (0.4, 40, 0.01, 10)
    cheetah = make_config(agent="pets-sac", env="HalfCheetah-v5", preset="paper", epsilon=0.1)
    assert cheetah.langevin.n_chains == 50 and cheetah.thompson.epsilon == 0.1
    walker = make_config(agent="pets-sac", env="Walker2d-v5", preset="paper")  # Table 1
    assert (walker.thompson.epsilon, walker.thompson.n_grad_steps) == (0.3, 100)
    assert make_config(agent="sac", preset="paper").sac.target_entropy is None
    with pytest.raises(ConfigError, match="unknown hyperparameter 'lrr'"):
        make_config(lrr=1.0)


def test_cli_trains_into_the_store_and_rejects_bad_values(tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    args = ["train", "--agent", "sac", "--env", "InvertedPendulum-v5", "--steps", "120",
            "--learning-starts", "60", "--eval-every", "120", "--eval-episodes", "1",
            "--hidden", "16,16", "--batch-size", "16", "--seeds", "0,1", "--no-progress",
            "--store", str(store)]
    assert main(args) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 2 and all("120 steps, eval" in line for line in out)
    db = sqlite3.connect(store)
    assert db.execute("SELECT COUNT(*) FROM pets_evals").fetchone()[0] == 2
    assert db.execute("SELECT COUNT(*) FROM pets_runs WHERE status='done'").fetchone()[0] == 2
    for bad, msg in [(["--tau", "0"], "SACConfig.tau must be in (0.0, 1.0]"),
                     (["--env", "Pong"], "TrainConfig.env must be one of"),
                     (["--agent", "pets-sac", "--epsilon", "x"],
                      "ThompsonConfig.epsilon must be in [0.0, 1.0], got 'x'"),
                     (["--seeds", "a"], "--seeds must be comma-separated integers")]:
        assert main(["train", "--no-progress", *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and msg in err, err


def test_action_diversity_rollouts_from_one_state_and_its_figure(tmp_path):
    from paper_figures.pets_action_diversity import height_std, load, plot
    from pets.diversity import record, rollout_heights
    from pets.train import config_from_json, load_agent, run_id_of
    import json

    # The determinism test's agent config (compiled programs are shared within a worker).
    cfg = _cfg(tmp_path, "div", agent="pets-sac", steps=120, checkpoint_every=120,
               tensorboard=str(tmp_path / "tb"))
    train(cfg)
    assert list((tmp_path / "tb" / run_id_of(cfg)).glob("events.out.tfevents.*"))
    db = sqlite3.connect(tmp_path / "div.sqlite")
    stored = json.loads(db.execute("SELECT config_json FROM pets_runs").fetchone()[0])
    assert config_from_json(stored) == cfg  # the store's JSON rebuilds the exact config
    agent = load_agent(cfg)
    h1 = rollout_heights(cfg, *agent, n_rollouts=4, horizon=6, seed=1)
    h2 = rollout_heights(cfg, *agent, n_rollouts=4, horizon=6, seed=1)
    np.testing.assert_array_equal(h1, h2)
    assert h1.shape == (4, 6) and np.all(np.isfinite(h1[:, 0]))
    assert np.nanstd(h1[:, -1]) > 0  # stochastic actions from one state spread out
    np.testing.assert_allclose(height_std(h1)[0], np.std(h1[:, 0]))
    record(tmp_path / "div.sqlite", run_id_of(cfg), h1)
    (run,) = load(tmp_path / "div.sqlite").values()
    assert (run.agent, run.seed) == ("pets-sac", cfg.seed)
    assert run.label.startswith("PETS-SAC (adam, n=3")  # named by agent, not by run id
    np.testing.assert_array_equal(run.heights, h1)
    assert all(p.stat().st_size > 0 for p in plot(load(tmp_path / "div.sqlite"), tmp_path))


def test_final_evaluation_is_stored_whatever_eval_every_is(tmp_path):
    r = train(_cfg(tmp_path, "final", agent="sac", steps=100, eval_every=1000))
    assert [e[0] for e in r.evals] == [100]
    evals, _ = _rows(tmp_path / "final.sqlite", r.run_id)
    assert [e[0] for e in evals] == [100]


def test_nothing_to_train_is_a_one_line_error_before_any_work(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"^TrainConfig.steps must be > learning_starts=80"):
        _cfg(tmp_path, "x", steps=80)
    with pytest.raises(ConfigError, match=r"^TrainConfig.buffer_size must be >= learning_st"):
        _cfg(tmp_path, "x", buffer_size=50)
    store = tmp_path / "none.sqlite"
    assert main(["train", "--steps", "3000", "--no-progress", "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "learning_starts=5000" in err, err
    assert not store.exists()  # refused before any work


def test_divergence_stops_with_one_line_keeps_the_good_checkpoint_and_fails_the_run(tmp_path):
    from pets.train import Diverged

    # A critic learning rate of 1e30 sends the parameters to inf within a few updates.
    cfg = _cfg(tmp_path, "nan", agent="sac", steps=200, checkpoint_every=40, critic_lr=1e30,
               log_every=10)
    with pytest.raises(Diverged, match=r"^training diverged at step \d+: non-finite .*"
                                       r"last good checkpoint \(step 40\)") as err:
        train(cfg)
    assert "\n" not in str(err.value) and "--critic-lr" in str(err.value)
    ck = checkpoint.read(checkpoint_path(cfg))
    assert ck["step"] == 40 and all(np.all(np.isfinite(x)) for x in
                                    jax.tree.leaves(ck["learner_state"]))
    db = sqlite3.connect(tmp_path / "nan.sqlite")
    assert db.execute("SELECT status, steps_done FROM pets_runs").fetchall() == [("failed", 40)]
    assert db.execute("SELECT COUNT(*) FROM pets_metrics WHERE value IS NULL").fetchone()[0] == 0


def test_a_checkpoint_whose_learner_state_is_stored_as_sac_state_resumes_exactly(tmp_path):
    """Checkpoints written while the loop state's field was named ``sac_state`` load: the
    same checkpoint with that key resumes to the uninterrupted run's numbers."""
    full = train(_cfg(tmp_path, "full", agent="sac"))
    first = _cfg(tmp_path, "cut", agent="sac", steps=151, checkpoint_every=151)
    train(first)
    path = checkpoint_path(first)
    raw = checkpoint.read(path)
    raw["sac_state"] = raw.pop("learner_state")
    checkpoint.write_file(path, checkpoint.encode(raw))
    assert "learner_state" not in checkpoint.read(path)
    resumed = train(_cfg(tmp_path, "cut", agent="sac", checkpoint_every=151), resume=True)
    _same(full, resumed)


def test_a_run_id_names_the_values_not_how_they_were_written():
    """-1 and -1.0 are one setting; a paper-preset run is the run of the values it sets; a run
    without either keeps the id it always had (pinned); MBPO's rollouts on the true dynamics
    or the elite mean are runs of their own, its ordinary ones keep their ids."""
    from pets.config import make_config, paper_preset, run_id_of
    ip = dict(env="InvertedPendulum-v5")
    assert (run_id_of(make_config(agent="sac", target_entropy=-1, **ip))
            == run_id_of(make_config(agent="sac", target_entropy=-1.0, **ip))
            != run_id_of(make_config(agent="sac", target_entropy=-1.5, **ip)))
    values = paper_preset("pets-sac", "Hopper-v5")[0]
    assert (run_id_of(make_config(agent="pets-sac", env="Hopper-v5", preset="paper"))
            == run_id_of(make_config(agent="pets-sac", env="Hopper-v5", **values)))
    assert run_id_of(make_config(agent="sac", env="Hopper-v5", target_entropy=-1.5)) \
        == "sac-Hopper-v5-s0-03e061dffe"
    mbpo = dict(agent="mbpo", seed=2, hidden=(32, 32), **ip)
    assert run_id_of(make_config(**mbpo)) == "mbpo-InvertedPendulum-v5-s2-68ab4daf8c"
    ids = {run_id_of(make_config(**mbpo, rollout_dynamics=k)) for k in ("model", "mean", "true")}
    assert len(ids) == 3


def test_mbpo_refuses_true_dynamics_rollouts_it_cannot_step(tmp_path):
    from model_based_configs import tiny_config
    cfg = tiny_config(tmp_path, "mbpo", 80, rollout_dynamics="true")
    with pytest.raises(ConfigError, match="rollout_dynamics 'true' needs a model step"):
        train(cfg)


def test_action_diversity_acts_with_the_runs_epsilon_for_every_agent_with_epsilon_actions(
        monkeypatch):
    """eps-sac's rollouts take its ε as PETS-SAC's do (they used to act at ε = 0, as its
    policy); an agent without ε actions gets 0. The acting rule is replaced by one that
    records the ε it is given (no network is needed to see which)."""
    from pets import agents
    from pets.diversity import rollout_heights

    seen = []

    def record_eps(key, inputs):
        seen.append(inputs.epsilon)
        return np.zeros(inputs.act_dim, np.float32), None

    for name, want in (("eps-sac", 0.3), ("pets-sac", 0.3), ("sac", 0.0)):
        monkeypatch.setitem(agents.DEEP_AGENTS, name,
                            agents.DEEP_AGENTS[name]._replace(act=record_eps))
        seen.clear()
        # sac reads no epsilon (one given to it is refused), and acts at 0 whatever the default
        given = {} if name == "sac" else {"epsilon": 0.3}
        cfg = make_config(agent=name, env="Hopper-v5", **given)
        rollout_heights(cfg, None, None, None, None, None, step=0, n_rollouts=2, horizon=3)
        assert seen and set(seen) == {want}, name

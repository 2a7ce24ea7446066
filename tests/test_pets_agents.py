"""pets.agents: the deep-agent table's acting rules, a new agent as one row and a learner,
and every row of the table training as the row says."""
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("optax")

from pets.agents import DEEP_AGENTS, ActInputs, uniform_or_policy  # noqa: E402


class _Params(NamedTuple):
    actor_params: object


class _Policy:
    """A policy whose sample is a function of the key alone, far from uniform: tanh of
    0.6 + 0.1 N(0, 1) per dimension."""

    def sample_action(self, actor_params, obs, key):
        return jnp.tanh(0.6 + 0.1 * jax.random.normal(key, (3,)))


def _inputs(coin, epsilon, m=3):
    return ActInputs(_Policy(), None, _Params(None), None, None, np.zeros(4, np.float32), coin,
                     epsilon, m)


def test_eps_sac_takes_a_uniform_action_on_the_whole_box_from_its_own_generator():
    """At ε = 1 every action is an ε action: uniform on [-1, 1]^3 in every dimension
    (Kolmogorov-Smirnov, p > 0.001 each), not correlated with the policy's sample of the same
    key, the same whatever the key (it is drawn from the coin's generator, not the JAX key),
    and exactly the generator's ``uniform(-1, 1, m)`` right after its coin ``random()``."""
    from scipy import stats

    n, coin = 3000, np.random.default_rng(5)
    replay = np.random.default_rng(5)
    keys = jax.random.split(jax.random.key(0), n)
    actions = []
    for k in keys:
        a, explored = uniform_or_policy(k, _inputs(coin, 1.0))
        assert explored and a.dtype == np.float32 and a.shape == (3,)
        replay.random()
        np.testing.assert_array_equal(a, replay.uniform(-1.0, 1.0, 3).astype(np.float32))
        actions.append(a)
    actions = np.array(actions)
    policy = np.array(jax.vmap(lambda k: _Policy().sample_action(None, None, k))(keys))
    for j in range(3):
        assert stats.kstest(actions[:, j], "uniform", args=(-1.0, 2.0)).pvalue > 1e-3, j
        assert abs(np.corrcoef(actions[:, j], policy[:, j])[0, 1]) < 4 / np.sqrt(n), j
    a1, _ = uniform_or_policy(keys[0], _inputs(np.random.default_rng(9), 1.0))
    a2, _ = uniform_or_policy(keys[1], _inputs(np.random.default_rng(9), 1.0))
    np.testing.assert_array_equal(a1, a2)


def test_eps_sac_otherwise_acts_with_the_policy_after_one_coin():
    """At ε = 0 the action is the policy's sample of the key and the generator gave one coin;
    at ε = 0.3 about 30% of the actions are ε actions."""
    coin, replay = np.random.default_rng(1), np.random.default_rng(1)
    key = jax.random.key(4)
    a, explored = uniform_or_policy(key, _inputs(coin, 0.0))
    assert not explored
    np.testing.assert_array_equal(np.asarray(a), np.asarray(_Policy().sample_action(None, None,
                                                                                     key)))
    replay.random()
    assert coin.random() == replay.random()
    coin = np.random.default_rng(2)
    share = np.mean([uniform_or_policy(key, _inputs(coin, 0.3))[1] for _ in range(2000)])
    assert abs(share - 0.3) < 4 * np.sqrt(0.3 * 0.7 / 2000)


# -- the table: a new agent is one row and its learner ---------------------------------------

class _ToyState(NamedTuple):
    actor_params: dict
    updates: jax.Array


class _ToyLearner:
    """The smallest ``pets.learner.Learner``: a linear tanh policy a = tanh(W x + b), sampled
    with N(0, 0.3²) noise (clipped to the box), whose update is one gradient step per
    minibatch of the reward-weighted squared error between its mean and the batch's actions."""

    uses_model = False
    plans = False

    def __init__(self, obs_dim, act_dim, gradient_steps=2, batch_size=8):
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.gradient_steps, self.batch_size = gradient_steps, batch_size
        self.update = self.update_donated = jax.jit(self._update)
        self.sample_action = jax.jit(self._sample_action)
        self.mean_action = jax.jit(self._mean_action)

    def init(self, key):
        w = 0.1 * jax.random.normal(key, (self.act_dim, self.obs_dim), jnp.float32)
        return _ToyState({"w": w, "b": jnp.zeros(self.act_dim, jnp.float32)},
                         jnp.zeros((), jnp.int32))

    def _mean_action(self, params, obs):
        return jnp.tanh(jnp.asarray(obs, jnp.float32) @ params["w"].T + params["b"])

    def _sample_action(self, params, obs, key):
        a = self._mean_action(params, obs)
        return jnp.clip(a + 0.3 * jax.random.normal(key, a.shape, jnp.float32), -1.0, 1.0)

    def _update(self, state, batches, aux=None):
        def loss(params, batch):
            err = self._mean_action(params, batch.obs) - batch.action
            return jnp.mean(batch.reward[:, None] * err ** 2)

        def step(params, batch):
            value, grad = jax.value_and_grad(loss)(params, batch)
            return jax.tree.map(lambda p, g: p - 0.01 * g, params, grad), value

        batches = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), batches)
        params, losses = jax.lax.scan(step, state.actor_params, batches)
        n = state.updates + batches.obs.shape[0]
        return _ToyState(params, n), {"toy_loss": losses[-1]}

    def soft_target(self, state, batch, key):
        return batch.reward


def _toy_row():
    from pets.agents import DeepAgent, policy_sample
    return DeepAgent(act=policy_sample, learner=lambda cfg, d, m: _ToyLearner(d, m),
                     chains=False, model_round=False, epsilon=False, own_rng=False, configs=(),
                     label="Toy")


TOY_SWEEP = """
name = "toy-sweep"
seeds = 2
env = "InvertedPendulum-v5"
steps = 100
learning_starts = 40
eval_every = 50
eval_episodes = 1
log_every = 20
checkpoint_every = 50
[[study]]
name = "T"
agents = [{ agent = "toy", label = "toy" }, { agent = "sac", hidden = [8], batch_size = 8 }]
"""


def test_a_toy_agent_of_one_row_and_a_learner_trains_sweeps_stores_and_is_labelled(
        tmp_path, monkeypatch, capsys):
    """A row added to the table (and a learner that lives in this test) is an agent like the
    others: ``train`` runs it (its ``gradient_steps`` minibatches per step, from
    ``learning_starts`` on; its metrics and evaluations stored), the same seed gives the same
    numbers, a train-sweep runs it beside SAC and records its runs, and the figures name its
    curve by its row's label. The paper preset, which its row does not name, is refused in
    one line; so is an agent that is not in the table, by the presets and the labels."""
    import sqlite3

    from lab.cli import main
    from lab.validation import ConfigError
    from paper_figures.pets_learning_curves import label_of, load_runs
    from pets import agents
    from pets.learner import Learner
    from pets.results import all_evals
    from pets.train import make_config, train

    monkeypatch.setitem(agents.DEEP_AGENTS, "toy", _toy_row())
    assert isinstance(_ToyLearner(3, 1), Learner)
    fields = dict(agent="toy", env="InvertedPendulum-v5", steps=100, learning_starts=40,
                  eval_every=50, eval_episodes=1, log_every=20, progress=False,
                  store=str(tmp_path / "t.sqlite"), checkpoint_dir=str(tmp_path / "ck"))
    a, b = train(make_config(**fields, seed=1)), train(make_config(**fields, seed=1))
    assert int(a.learner_state.updates) == 2 * (100 - 40 + 1)     # one update per step from 40
    assert [s for s, _, _ in a.evals] == [50, 100] and a.evals == b.evals
    assert a.thompson_actions == 0 and a.langevin_state is None and a.model_state is None
    np.testing.assert_array_equal(a.learner_state.actor_params["w"],
                                  b.learner_state.actor_params["w"])
    (run,) = [r for r in all_evals(tmp_path / "t.sqlite")]
    assert run[0] == a.run_id and run[1] == "toy" and [s for s, _ in run[5]] == [50, 100]
    db = sqlite3.connect(tmp_path / "t.sqlite")
    losses = db.execute("SELECT step FROM pets_metrics WHERE run_id = ? AND name = 'toy_loss'",
                        (a.run_id,)).fetchall()
    db.close()
    assert sorted(s for s, in losses) == [40, 60, 80, 100]

    (tmp_path / "toy.toml").write_text(TOY_SWEEP)
    store = tmp_path / "sweep.sqlite"
    assert main(["train-sweep", str(tmp_path / "toy.toml"), "--store", str(store),
                 "--no-progress"]) == 0
    db = sqlite3.connect(store)
    members = db.execute("SELECT label, seed, run_id, steps FROM pets_sweep_runs "
                         "ORDER BY label, seed").fetchall()
    status = dict(db.execute("SELECT run_id, status FROM pets_runs").fetchall())
    db.close()
    assert [(label, seed) for label, seed, _, _ in members] == [
        ("T:sac", 0), ("T:sac", 1), ("T:toy", 0), ("T:toy", 1)]
    assert all(status[rid] == "done" and steps == 100 for _, _, rid, steps in members)
    labels = {label for _, label, *_ in load_runs(store)}
    assert labels == {"SAC", "Toy"} and label_of("toy", {}) == "Toy"

    with pytest.raises(ConfigError, match="no values for agent toy") as err:
        make_config(**{**fields, "preset": "paper"})
    assert "\n" not in str(err.value)
    for refuse in (lambda: label_of("td3", {}),
                   lambda: make_config(**{**fields, "agent": "td3", "preset": "paper"})):
        with pytest.raises(ConfigError, match="unknown deep agent 'td3'") as err:
            refuse()
        assert "\n" not in str(err.value)


@pytest.mark.parametrize("agent", sorted(DEEP_AGENTS))
def test_every_row_of_the_table_trains_a_few_steps_as_its_row_says(tmp_path, agent):
    """Every agent of the table, 80 steps from 60 random ones (tests/model_based_configs.py):
    its learner is a ``Learner`` (a ``Planner`` when it plans) that took its gradient steps
    once per step from ``learning_starts`` on and logged finite metrics, and the run has the
    parts its row names: ε actions iff ``epsilon``, a chain ensemble iff ``chains``, a
    model state iff ``model_round``, finite evaluations."""
    import sqlite3

    from model_based_configs import tiny_config
    from pets.envs import Env
    from pets.learner import Learner, Planner
    from pets.train import train

    row = DEEP_AGENTS[agent]
    cfg = tiny_config(tmp_path, agent, 80, eval_every=40)
    env = Env(cfg.env, 0)
    base = row.learner(cfg, env.obs_dim, env.act_dim)
    env.close()
    assert isinstance(base, Learner) and isinstance(base, Planner) == base.plans
    assert not base.uses_model or row.model_round
    result = train(cfg)
    db = sqlite3.connect(cfg.store)
    metrics = db.execute("SELECT step, name, value FROM pets_metrics WHERE name != "
                         "'steps_per_sec'").fetchall()
    db.close()
    assert metrics and all(np.isfinite(value) for _, _, value in metrics)
    updates = getattr(result.learner_state, "steps", None)      # SAC's and POMP's count
    if updates is not None:
        assert int(updates) == base.gradient_steps * (80 - cfg.learning_starts + 1)
    assert [s for s, _, _ in result.evals] == [40, 80]
    assert all(np.isfinite(m) for _, m, _ in result.evals)
    assert (result.thompson_actions > 0) == row.epsilon
    assert (result.langevin_state is not None) == row.chains
    assert (result.model_state is not None) == row.model_round

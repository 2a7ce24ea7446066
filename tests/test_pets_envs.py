"""pets.envs and pets.replay: seeding, terminations vs truncations, exact save/restore."""
import pickle

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("mujoco")

from pets.envs import ENVS, Env  # noqa: E402
from pets.replay import ReplayBuffer  # noqa: E402


def _roll(env, actions):
    out = []
    for a in actions:
        obs, r, term, trunc = env.step(a)
        out.append(np.concatenate([obs, [r, term, trunc]]))
        if term or trunc:
            out.append(env.reset())
    return np.concatenate(out)


def test_truncated_variants_have_the_model_based_observation_sizes():
    assert Env("AntTruncated-v5", 0).obs_dim == 27
    assert Env("HumanoidTruncated-v5", 0).obs_dim == 45
    with pytest.raises(ValueError, match="env must be one of"):
        Env("Hopper-v4", 0)
    assert "Humanoid-v5" in ENVS


def test_same_seed_same_start_different_seed_different_start():
    a = Env("Hopper-v5", np.random.SeedSequence(3)).reset()
    b = Env("Hopper-v5", np.random.SeedSequence(3)).reset()
    c = Env("Hopper-v5", np.random.SeedSequence(4)).reset()
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.dtype == np.float32


def test_termination_is_not_truncation():
    env = Env("InvertedPendulum-v5", 0)
    env.reset()
    # Pushing one way topples the pole: a termination, not a time-limit truncation.
    for _ in range(200):
        _, _, term, trunc = env.step(np.ones(1))
        if term or trunc:
            break
    assert term and not trunc
    env.reset()
    state = env.get_state()
    state["elapsed_steps"] = env.max_episode_steps - 1
    env.set_state(state)
    _, _, term, trunc = env.step(np.zeros(1))  # upright pole at the time limit
    assert trunc and not term


@pytest.mark.parametrize("name", ["Hopper-v5", "InvertedDoublePendulum-v5",
                                  "MountainCarContinuous-v0", "SparseReacher-v5",
                                  "LinearMDPTestbed-v0"])
def test_restore_mid_episode_continues_bit_for_bit(name):
    rng = np.random.default_rng(0)
    env = Env(name, np.random.SeedSequence(1))
    env.reset()
    for _ in range(23):                 # mid-episode on every env (the test bed's H is 5)
        if env.step(rng.uniform(-1, 1, env.act_dim))[2]:
            env.reset()
    snap = pickle.loads(pickle.dumps(env.get_state()))
    # Long enough to cross at least one reset (MountainCar's episodes are 999 steps).
    actions = rng.uniform(-1, 1, (250 if env.max_episode_steps < 999 else 1200, env.act_dim))
    expected = _roll(env, actions)
    other = Env(name, np.random.SeedSequence(123))  # a different seed: state wins
    other.set_state(snap)
    np.testing.assert_array_equal(_roll(other, actions), expected)


def test_replay_samples_many_batches_and_keeps_terminations():
    buf = ReplayBuffer(5, obs_dim=2, act_dim=1)
    for t in range(7):  # overwrites the two oldest
        buf.add(np.full(2, t), [t], t, np.full(2, t + 1), terminated=(t == 6))
    assert len(buf) == 5 and buf.pos == 2
    batch = buf.sample(np.random.default_rng(0), num_batches=3, batch_size=4)
    assert batch.obs.shape == (3, 4, 2) and batch.terminated.shape == (3, 4)
    assert batch.reward.min() >= 2  # transitions 0 and 1 were overwritten
    np.testing.assert_array_equal(batch.terminated, (batch.reward == 6).astype(np.float32))
    np.testing.assert_array_equal(batch.next_obs[..., 0], batch.obs[..., 0] + 1)
    again = ReplayBuffer.from_state_dict(pickle.loads(pickle.dumps(buf.state_dict())))
    b2 = again.sample(np.random.default_rng(0), 3, 4)
    for x, y in zip(batch, b2):
        np.testing.assert_array_equal(x, y)


def test_grow_equals_a_buffer_allocated_large_and_refuses_after_wrapping():
    small, large = ReplayBuffer(3, 1, 1), ReplayBuffer(10, 1, 1)
    for t in range(3):
        for b in (small, large):
            b.add([t], [t], t, [t + 1], False)
    small.grow(10)
    for t in range(3, 8):
        for b in (small, large):
            b.add([t], [t], t, [t + 1], False)
    for x, y in zip(small.sample(np.random.default_rng(1), 2, 5),
                    large.sample(np.random.default_rng(1), 2, 5)):
        np.testing.assert_array_equal(x, y)
    wrapped = ReplayBuffer(2, 1, 1)
    for t in range(3):
        wrapped.add([t], [t], t, [t], False)
    with pytest.raises(ValueError, match="already wrapped"):
        wrapped.grow(5)


def test_sparse_reacher_pays_one_exactly_within_the_threshold():
    """The sparse reward is the indicator of Reacher's own distance (minus its reward_dist):
    recomputed from the fingertip and target bodies; a threshold above every distance pays
    every step, and the default pays a random arm (almost) never."""
    env = Env("SparseReacher-v5", np.random.SeedSequence(2), threshold=0.2)
    wide = Env("SparseReacher-v5", np.random.SeedSequence(2), threshold=0.2)
    rng = np.random.default_rng(0)
    env.reset(), wide.reset()
    rewards, distances = [], []
    for _ in range(200):
        a = rng.uniform(-1, 1, env.act_dim)
        obs, r, term, trunc = env.step(a)
        data = env._env.unwrapped.data
        distances.append(np.linalg.norm(data.body("fingertip").xpos - data.body("target").xpos))
        rewards.append(r)
        assert not term
        if trunc:
            env.reset()
    rewards, distances = np.array(rewards), np.array(distances)
    np.testing.assert_array_equal(rewards, (distances < 0.2).astype(float))
    assert set(np.unique(rewards)) <= {0.0, 1.0} and 0 < rewards.sum() < len(rewards)
    assert Env("SparseReacher-v5", 0).threshold == 0.05


def test_mountain_car_termination_rule_matches_the_env():
    """pets.termination's rule on the observation agrees with the env's own flag."""
    from pets.termination import terminated

    env = Env("MountainCarContinuous-v0", np.random.SeedSequence(0))
    env.reset()
    flags, rules = [], []
    for t in range(999):  # a bang-bang controller on the velocity's sign reaches the flag
        obs = env._env.unwrapped.state
        obs, r, term, trunc = env.step(np.array([1.0 if obs[1] >= 0 else -1.0]))
        flags.append(term)
        rules.append(bool(terminated("MountainCarContinuous-v0", obs)))
        if term or trunc:
            break
    assert flags[-1] and r > 90  # reached: +100 minus the control cost
    assert flags == rules


@pytest.mark.parametrize("bad", [0.0, -0.1, 0.25, float("nan")])
def test_sparse_threshold_out_of_range_is_one_line(bad):
    from lab.validation import ConfigError
    with pytest.raises(ConfigError, match=r"sparse_threshold must be in \(0.0, 0.2\]"):
        Env("SparseReacher-v5", 0, threshold=bad)
    with pytest.raises(ConfigError, match="applies only to the sparse-reward envs"):
        Env("Hopper-v5", 0, threshold=0.1)


def test_the_test_bed_observes_step_and_state_one_hot_and_ends_in_a_termination():
    env = Env("LinearMDPTestbed-v0", 0)
    base = env._env.unwrapped
    mdp = env.mdp
    H, S = mdp.horizon, mdp.n_states
    assert (env.obs_dim, env.act_dim, env.max_episode_steps) == (H + 1 + S, 1, H)
    assert mdp.reward_noise.kind == "bernoulli" and mdp.family == "pl-rotated"
    obs = env.reset()
    flags = []
    for h in range(H):
        assert obs.sum() == 2 and obs[:H + 1].argmax() == h
        assert obs[H + 1:].argmax() == base._x
        obs, r, term, trunc = env.step(np.array([0.3]))
        assert r in (0.0, 1.0)
        flags.append((term, trunc))
    assert flags == [(False, False)] * (H - 1) + [(True, False)]
    assert obs[:H + 1].argmax() == H


def test_exact_return_is_the_policys_value_and_monte_carlo_agrees():
    import synthetic_mdps as sm
    env = Env("LinearMDPTestbed-v0", np.random.SeedSequence(2))
    mdp = env.mdp
    H = mdp.horizon

    def act(obs):                       # deterministic and Markov: reads (h, x) off the one-hot
        h, x = int(obs[:H + 1].argmax()), int(obs[H + 1:].argmax())
        return np.array([np.sin(1.3 * h + 0.7 * x)])
    table = np.array([[[np.sin(1.3 * h + 0.7 * x)] for x in range(mdp.n_states)]
                      for h in range(H)])
    exact = env.exact_return(act)
    assert exact == sm.policy_values(mdp, table)[0, mdp.initial_state]
    assert env.optimal_return == pytest.approx(
        sm.optimal_values(mdp).V[0, mdp.initial_state], abs=0)
    assert exact < env.optimal_return
    returns = []
    for _ in range(3000):
        obs, total, done = env.reset(), 0.0, False
        while not done:
            obs, r, done, _ = env.step(act(obs))
            total += r
        returns.append(total)
    se = np.std(returns, ddof=1) / np.sqrt(len(returns))
    assert abs(np.mean(returns) - exact) < 4 * se                       # 99.99% CI
    reversed_steps = sm.policy_values(mdp, table[::-1])[0, mdp.initial_state]
    assert abs(np.mean(returns) - reversed_steps) > 4 * se              # the control is caught


def test_evaluation_on_the_test_bed_is_the_exact_return_of_the_mean_action():
    from pets.loop.evaluate import evaluate

    class Still:                        # a learner whose deterministic action is the centre
        def mean_action(self, params, obs):
            return np.zeros(1)
    env = Env("LinearMDPTestbed-v0", 0)
    out = evaluate(Still(), None, "LinearMDPTestbed-v0", np.random.SeedSequence(0), 10)
    assert out == [env.exact_return(lambda o: np.zeros(1))]
    assert env.optimal_return - out[0] > 0.25       # the always-centre policy's exact regret

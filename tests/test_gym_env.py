"""synthetic_mdps as Gymnasium environments, and the exact regret of any Markov policy.

The env is checked by Gymnasium's own checker; its Monte-Carlo returns must agree with exact
policy evaluation within a confidence interval, while the value of the same policy with its
steps mislabelled (the bug an ``info["h"]`` off by one or reversed would cause) must be
rejected by the same interval; and ``sm.policy_regret`` must reproduce, policy by policy, the
per-episode regret ``lmclsvi.run`` records for Algorithm 3.
"""

import subprocess
import sys

import numpy as np
import pytest

import synthetic_mdps as sm
from mdp_strategies import default_params

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from synthetic_mdps import gym_env  # noqa: E402


def small(family):
    """Small instances of every family (the chain fixes d = S + 1, lower-bound S = 2, d = 2m + 1,
    pl-rotated needs d >= 3m + 2, far-trap d >= 5)."""
    kw = dict(action_dim=1, horizon=4, n_states=5)
    if family == "lower-bound":
        return dict(kw, n_states=2, feature_dim=3, **default_params(family))
    if family in ("pl-rotated", "far-trap"):      # a start state and two state coordinates
        return dict(kw, feature_dim=5)
    return kw if family == "chain" else dict(kw, feature_dim=4)


@pytest.mark.parametrize("family", sm.FAMILIES)
@pytest.mark.parametrize("observe_step", [False, True])
def test_every_family_is_registered_and_passes_the_env_checker(family, observe_step):
    env = gym.make(gym_env.env_id(family), observe_step=observe_step, **small(family))
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.mdp.params == sm.make(family, seed=0, **small(family)).params


def test_an_episode_is_the_mdp_with_h_in_info_and_truncation_at_h():
    mdp = sm.make("pl-bump", seed=2, **small("pl-bump"))
    env = gym_env.LinearMDPEnv(mdp=mdp)
    obs, info = env.reset(seed=0)
    assert obs == mdp.initial_state and info == {"h": 0}
    a = np.array([0.3])
    x, hs, flags = obs, [], []
    for h in range(mdp.horizon):
        x_next, r, terminated, truncated, info = env.step(a)
        assert r == pytest.approx(float(mdp.rewards(h, np.array(x), a)), abs=1e-15)
        assert mdp.transition(h, np.array(x), a)[x_next] > 0
        hs.append(info["h"])
        flags.append((terminated, truncated))
        x = x_next
    assert hs == list(range(1, mdp.horizon + 1))
    assert flags == [(False, False)] * (mdp.horizon - 1) + [(False, True)]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(a)


def test_same_seed_same_trajectories_and_another_seed_differs():
    def trajectories(seed):
        env = gym.make("synthetic_mdps/random-v0", n_states=8, horizon=6, action_dim=1)
        out = [env.reset(seed=seed)[0]]
        for _ in range(30):                                  # 5 episodes, one seeding
            for _ in range(6):
                out.append(env.step(np.array([0.5]))[0])
            out.append(env.reset()[0])
        return out
    assert trajectories(7) == trajectories(7)
    assert trajectories(7) != trajectories(8)


def _rewards_and_states(noise, n_episodes=2000):
    env = gym.make("synthetic_mdps/pl-bump-v0", reward_noise=noise, **small("pl-bump"))
    mdp, a = env.unwrapped.mdp, np.array([0.3])
    rewards, means, states = [], [], []
    obs, info = env.reset(seed=5)
    for i in range(n_episodes):
        if i:
            obs, info = env.reset()
        for h in range(mdp.horizon):
            means.append(float(mdp.rewards(h, np.array(obs), a)))
            obs, r, _, _, _ = env.step(a)
            rewards.append(r)
            states.append(int(obs))
    return np.array(rewards), np.array(means), states


def test_observed_rewards_carry_the_mdps_noise_with_the_mean_reward():
    plain, means, _ = _rewards_and_states("none")
    np.testing.assert_array_equal(plain, means)                      # "none": the mean itself
    coin, coin_means, _ = _rewards_and_states("bernoulli")
    assert set(np.unique(coin)) == {0.0, 1.0}
    se = np.sqrt(np.sum(coin_means * (1 - coin_means))) / len(coin)
    assert abs(coin.mean() - coin_means.mean()) < 4 * se               # unbiased, 99.99% CI
    assert abs(coin.mean() - coin_means.mean() - 0.05) > 4 * se         # a biased coin is not
    wide, wide_means, _ = _rewards_and_states("gaussian:2.0", 500)
    assert abs(np.std(wide - wide_means) - 2.0) < 0.1
    # the noise is drawn after the next state, so the first transition of an episode seeded
    # alike is the same with and without noise (later ones are not: the stream has moved on)
    def first_states(noise):
        env = gym.make("synthetic_mdps/pl-bump-v0", reward_noise=noise, **small("pl-bump"))
        out = []
        for seed in range(40):
            env.reset(seed=seed)
            out.append([int(env.step(np.array([0.3]))[0]) for _ in range(3)])
        return np.array(out)
    with_none, with_coin = first_states("none"), first_states("bernoulli")
    np.testing.assert_array_equal(with_none[:, 0], with_coin[:, 0])
    assert np.any(with_none[:, 1:] != with_coin[:, 1:])


def test_the_module_id_form_imports_the_registration():
    env = gym.make("synthetic_mdps.gym_env:synthetic_mdps/chain-v0", n_states=4, horizon=3)
    assert env.unwrapped.mdp.family == "chain"


def test_bad_input_is_one_line_errors():
    env = gym.make("synthetic_mdps/pl-bump-v0", **small("pl-bump"))
    env.reset(seed=0)
    for bad in ([1.5], [np.nan], [0.1, 0.2]):
        with pytest.raises(ValueError, match=r"in \[-1, 1\]\^1"):
            env.step(np.array(bad))
    with pytest.raises(sm.InvalidMDPError, match="n_states"):
        gym.make("synthetic_mdps/pl-bump-v0", n_states=0)
    with pytest.raises(sm.InvalidMDPError, match="not both"):
        gym_env.LinearMDPEnv(mdp=sm.make("chain"), horizon=3)
    mdp = sm.make("pl-bump", **small("pl-bump"))
    with pytest.raises(sm.InvalidMDPError, match=r"policy\(0, 0\) must return"):
        sm.policy_regret(mdp, lambda h, x: np.zeros(3))


def _monte_carlo_returns(env, policy, n_episodes, seed):
    returns = np.zeros(n_episodes)
    obs, info = env.reset(seed=seed)
    for i in range(n_episodes):
        if i:
            obs, info = env.reset()
        done = False
        while not done:
            obs, r, terminated, truncated, info = env.step(policy(info["h"], int(obs)))
            returns[i] += r
            done = terminated or truncated
    return returns


def test_monte_carlo_returns_match_exact_values_and_mislabelled_steps_do_not():
    mdp = sm.make("random", seed=3, n_states=6, feature_dim=4, action_dim=1, horizon=5)

    def policy(h, x):                     # deterministic, Markov, depends on the step
        return np.array([np.sin(1.7 * h + 0.9 * x)])

    table = sm.policy_table(mdp, policy)
    v_exact = sm.policy_values(mdp, table)[0, mdp.initial_state]
    v_wrong = sm.policy_values(mdp, table[::-1])[0, mdp.initial_state]   # steps reversed
    returns = _monte_carlo_returns(gym_env.LinearMDPEnv(mdp=mdp), policy, 4000, seed=0)
    mean, se = returns.mean(), returns.std(ddof=1) / np.sqrt(len(returns))
    assert abs(mean - v_exact) < 4 * se                      # 99.99% CI
    assert abs(v_wrong - v_exact) > 10 * se                  # the control is not vacuous ...
    assert abs(mean - v_wrong) > 4 * se                      # ... and the CI rejects it


@pytest.mark.parametrize("sampler", ["exact-law", "chain"])
def test_policy_regret_equals_lmclsvi_run_per_episode(sampler):
    import lmclsvi
    mdp = sm.make("pl-bump", seed=1, n_states=5, feature_dim=4, action_dim=1, horizon=3)
    cfg = lmclsvi.AgentConfig(agent="lmc-lsvi", lmc_steps=5, ascent_steps=3, lmc_sampler=sampler)
    res = lmclsvi.run(mdp, cfg, 6, seeds=(0, 1), record_policies=True, progress=False)
    plan = sm.optimal_values(mdp)
    ours = np.array([[sm.policy_regret(mdp, lambda h, x, p=p: p[h, x], plan) for p in seed]
                     for seed in res.policies])
    np.testing.assert_allclose(ours, res.regret, rtol=0, atol=1e-12)
    assert np.ptp(res.regret) > 1e-3                         # distinct policies were compared
    assert sm.policy_regret(mdp, res.policies[0, 0]) == ours[0, 0]   # a table is a policy too
    assert abs(sm.policy_regret(mdp, plan.actions)) <= plan.gap_bound
    # The worst committed policy, acted in the env: its mean return is V*_1 - lmclsvi's regret.
    s, k = np.unravel_index(np.argmax(res.regret), res.regret.shape)
    table = res.policies[s, k]
    returns = _monte_carlo_returns(gym_env.LinearMDPEnv(mdp=mdp), lambda h, x: table[h, x],
                                   3000, seed=1)
    se = returns.std(ddof=1) / np.sqrt(len(returns))
    assert abs(returns.mean() - (plan.V[0, mdp.initial_state] - res.regret[s, k])) < 4 * se


def test_core_package_imports_without_gymnasium():
    code = ("import sys; sys.modules['gymnasium'] = None\n"
            "import synthetic_mdps as sm\n"
            "mdp = sm.make('chain', n_states=3, horizon=2, action_dim=1)\n"
            "print(sm.policy_regret(mdp, lambda h, x: [1.0]) >= 0)\n"
            "try:\n    import synthetic_mdps.gym_env\n"
            "except ImportError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out == ["True", "synthetic_mdps.gym_env needs gymnasium: pip install gymnasium "
                           "(or the project's dev extra)"]

"""pets.explore: the temporally correlated arms (SAC + OU noise, held ε-uniform, PETS-SAC with one
chain per episode), each against its definition with a negative control; MountainCar's engine
power; settings an arm does not read refused in one line before any work."""
import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("flax")
pytest.importorskip("gymnasium")

from lab.validation import ConfigError  # noqa: E402
from pets import checkpoint, explore  # noqa: E402
from pets.agents import ActInputs, uniform_or_policy  # noqa: E402
from pets.config import TrainConfig  # noqa: E402
from pets.envs import Env  # noqa: E402
from pets.train import checkpoint_path, make_config, run_id_of, train  # noqa: E402

TINY = dict(env="MountainCarContinuous-v0", steps=240, learning_starts=80, eval_every=120,
            eval_episodes=1, log_every=40, hidden=(16, 16), batch_size=16, progress=False)


class _Params(NamedTuple):
    actor_params: object


class _Still:
    """A policy whose every sample is the zero action (what SAC drifts to without reward)."""

    def sample_action(self, actor_params, obs, key):
        return jnp.zeros(2)


def _inputs(coin, epsilon, state, m=2, actor=None, **explore_kw):
    cfg = dataclasses.replace(TrainConfig(), explore=explore.ExploreConfig(**explore_kw))
    return ActInputs(_Still(), actor, _Params(None), None, None, np.zeros(2, np.float32), coin,
                     epsilon, m, cfg, state)


def _cfg(tmp_path, name, **kw):
    return make_config(**{**TINY, "store": str(tmp_path / f"{name}.sqlite"),
                          "checkpoint_dir": str(tmp_path / f"ck-{name}"), **kw})


def _same(a, b):
    return all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a.learner_state),
                                                    jax.tree.leaves(b.learner_state)))


# -- SAC + OU noise ------------------------------------------------------------------------


def test_ou_noise_is_the_recursion_and_is_correlated_in_time():
    """Around a still policy the action is clip(x_t), x_t = x_{t-1} - θ x_{t-1} + σ ξ_t with ξ
    the generator's normals, replayed by hand; its lag-1 autocorrelation is 1 - θ = 0.85
    (20,000 steps: standard error < 0.01), where i.i.d. noise (the negative control, the
    same normals unfiltered) has about 0."""
    theta, sigma, n = 0.15, 0.3, 20_000
    coin, replay = np.random.default_rng(3), np.random.default_rng(3)
    state, x, acts = explore.ExploreState.fresh(2), np.zeros(2), []
    key = jax.random.key(0)
    for _ in range(n):
        a, explored = explore.ou_policy(key, _inputs(coin, 0.0, state, ou_theta=theta,
                                                     ou_sigma=sigma))
        x = x - theta * x + sigma * replay.standard_normal(2)
        assert not explored and a.dtype == np.float32
        np.testing.assert_array_equal(a, np.clip(x, -1, 1).astype(np.float32))
        acts.append(x.copy())
    acts = np.array(acts)[:, 0]
    assert abs(np.corrcoef(acts[1:], acts[:-1])[0, 1] - (1 - theta)) < 0.03
    iid = np.random.default_rng(3).standard_normal((n, 2))[:, 0]
    assert abs(np.corrcoef(iid[1:], iid[:-1])[0, 1]) < 0.03
    state.reset()
    assert not state.noise.any()


def test_sac_ou_with_sigma_zero_is_sac_bit_for_bit_and_with_sigma_is_not(tmp_path):
    sac = train(_cfg(tmp_path, "sac", agent="sac", seed=2))
    zero = train(_cfg(tmp_path, "zero", agent="sac-ou", ou_sigma=0.0, seed=2))
    assert zero.evals == sac.evals and _same(sac, zero)
    noisy = train(_cfg(tmp_path, "noisy", agent="sac-ou", seed=2))
    assert not _same(sac, noisy)


# -- held ε-uniform ------------------------------------------------------------------------


def _held_run(hold, epsilon=0.3, n=6000):
    coin, state = np.random.default_rng(11), explore.ExploreState.fresh(2)
    out = [held for held in (explore.held_uniform_or_policy(
        jax.random.key(0), _inputs(coin, epsilon, state, hold=hold)) for _ in range(n))]
    return np.array([a for a, _ in out]), np.array([e for _, e in out])


def _runs(actions, explored):
    """Lengths of the maximal blocks of equal consecutive ε actions."""
    lengths, i = [], 0
    while i < len(actions):
        if not explored[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(actions) and explored[j + 1] and np.array_equal(actions[j + 1],
                                                                         actions[i]):
            j += 1
        lengths.append(j - i + 1)
        i = j + 1
    return lengths


def test_held_uniform_holds_each_draw_for_exactly_k_steps():
    """k = 5: every uniform action fills a block of k steps (two draws in a row make a block of
    2k, never any other length); the ε fraction is ε k / (1 + ε (k - 1)) = 0.682 (6000 steps;
    beyond 4 standard errors otherwise). Negative control, k = 1: no two consecutive ε actions
    are equal, and the fraction is ε."""
    k, eps = 5, 0.3
    actions, explored = _held_run(k)
    assert set(_runs(actions, explored)) <= {k * j for j in range(1, 20)}
    assert abs(explored.mean() - eps * k / (1 + eps * (k - 1))) < 0.03
    actions, explored = _held_run(1)
    assert set(_runs(actions, explored)) == {1}
    assert abs(explored.mean() - eps) < 0.03
    # A hold ends with the episode (the loop resets the state at every episode start).
    state = explore.ExploreState.fresh(2)
    state.left = 3
    state.reset()
    assert state.left == 0


def test_hold_one_is_eps_sac_bit_for_bit_and_a_longer_hold_is_not(tmp_path):
    eps = train(_cfg(tmp_path, "eps", agent="eps-sac", epsilon=0.5, seed=1))
    one = train(_cfg(tmp_path, "one", agent="eps-sac-hold", epsilon=0.5, hold=1, seed=1))
    assert one.evals == eps.evals and one.thompson_actions == eps.thompson_actions
    assert _same(eps, one)
    # The rules agree action for action on the same generator too.
    c1, c2 = np.random.default_rng(4), np.random.default_rng(4)
    state = explore.ExploreState.fresh(2)
    for i in range(200):
        k = jax.random.key(i)
        a, e = uniform_or_policy(k, _inputs(c1, 0.5, None))
        b, f = explore.held_uniform_or_policy(k, _inputs(c2, 0.5, state, hold=1))
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        assert e == f
    held = train(_cfg(tmp_path, "held", agent="eps-sac-hold", epsilon=0.5, hold=10, seed=1))
    assert held.thompson_actions > eps.thompson_actions and not _same(eps, held)


# -- PETS-SAC with one chain per episode --------------------------------------------------


class _Recorder:
    """A Thompson actor that records the chain it is asked for."""

    class critics:
        class config:
            n_chains = 7

    def __init__(self):
        self.chains = []

    def act(self, key, sac_state, ens_state, obs, extra=None, chain=None):
        self.chains.append(chain)
        return jnp.ones(2), None


def test_one_chain_is_drawn_per_episode_and_used_for_all_its_thompson_actions():
    """Within an episode every Thompson action asks for the same chain; across 60 episodes the
    chains are uniform on the 7 (each seen). Negative control: PETS-SAC's own rule asks for
    no chain (the actor draws one per action)."""
    from pets.agents import thompson_or_policy

    coin, actor, state = np.random.default_rng(0), _Recorder(), explore.ExploreState.fresh(2)
    per_episode = []
    for _ in range(60):
        state.reset()
        actor.chains = []
        for _ in range(50):
            explore.committed_thompson_or_policy(jax.random.key(0),
                                                 _inputs(coin, 0.5, state, actor=actor))
        assert len(set(actor.chains)) == 1 and actor.chains[0] is not None
        per_episode.append(actor.chains[0])
    assert set(per_episode) == set(range(7))
    actor.chains = []
    thompson_or_policy(jax.random.key(0), _inputs(np.random.default_rng(0), 1.0, None,
                                                  actor=actor))
    assert actor.chains == [None]


def test_a_committed_chain_is_the_chain_the_actor_would_have_drawn_from_that_key():
    """``ThompsonActor.act(..., chain=i)`` with i the chain its key draws gives the same bits
    as drawing; another chain gives another action."""
    from pets.langevin import LangevinConfig, LangevinCritics
    from pets.sac import SAC, SACConfig
    from pets.thompson import ThompsonActor, ThompsonConfig

    sac = SAC(SACConfig(hidden=(16, 16)), 2, 1)
    critics = LangevinCritics(LangevinConfig(n_chains=4), sac)
    actor = ThompsonActor(ThompsonConfig(n_grad_steps=5), sac, critics)
    s, e = sac.init(jax.random.key(0)), critics.init(jax.random.key(1))
    obs = np.array([-0.5, 0.0], np.float32)
    key = jax.random.key(9)
    drawn, info = actor.act(key, s, e, obs)
    same, _ = actor.act(key, s, e, obs, None, int(info.chain))
    np.testing.assert_array_equal(np.asarray(drawn), np.asarray(same))
    other, _ = actor.act(key, s, e, obs, None, (int(info.chain) + 1) % 4)
    assert not np.array_equal(np.asarray(drawn), np.asarray(other))


# -- resume -------------------------------------------------------------------------------


@pytest.mark.parametrize("agent, kw", [("sac-ou", {}), ("eps-sac-hold", dict(hold=20)),
                                       ("pets-sac-episode", dict(n_chains=2, n_grad_steps=2,
                                                                 n_init=2))])
def test_resume_mid_episode_continues_the_exploration_state_exactly(tmp_path, agent, kw):
    full = train(_cfg(tmp_path, "full", agent=agent, power=0.001, **kw))
    cut = _cfg(tmp_path, "cut", agent=agent, power=0.001, checkpoint_every=150, **kw)
    train(cut, stop_at=150)
    ck = checkpoint.read(checkpoint_path(cut))
    assert ck["ep_len"] > 0 and ck["explore"] is not None
    assert ck["env_state"]["power"] == 0.001
    resumed = train(cut, resume=True)
    assert resumed.evals == full.evals and resumed.episode_returns == full.episode_returns
    assert _same(full, resumed)


# -- engine power -------------------------------------------------------------------------


def test_engine_power_sets_the_force_and_survives_save_restore():
    """The same push-right actions climb less far with less power (negative control: the
    standard power climbs further), and a restored snapshot keeps its power."""
    def max_x(power):
        env = Env("MountainCarContinuous-v0", 0, power=power)
        env.reset()
        xs = [env.step(np.ones(1))[0][0] for _ in range(60)]
        env.close()
        return max(xs)

    assert max_x(0.0008) < max_x(None) < max_x(0.0025)
    env = Env("MountainCarContinuous-v0", 0, power=0.001)
    env.reset()
    snap = env.get_state()
    other = Env("MountainCarContinuous-v0", 0)
    other.set_state(snap)
    assert other.power == 0.001 and other._env.unwrapped.power == 0.001
    a = [env.step(np.ones(1))[0] for _ in range(30)]
    b = [other.step(np.ones(1))[0] for _ in range(30)]
    np.testing.assert_array_equal(a, b)


def test_power_enters_the_run_id_only_when_set():
    base = make_config(agent="sac", env="MountainCarContinuous-v0")
    assert run_id_of(base) == "sac-MountainCarContinuous-v0-s0-" + run_id_of(base).split("-")[-1]
    assert run_id_of(make_config(agent="sac", env="MountainCarContinuous-v0",
                                 power=0.001)) != run_id_of(base)
    # An arm's run id holds the exploration settings it reads, and no other.
    ou = make_config(agent="sac-ou", env="MountainCarContinuous-v0")
    assert run_id_of(make_config(agent="sac-ou", env="MountainCarContinuous-v0",
                                 ou_sigma=0.5)) != run_id_of(ou)


# -- bad input ----------------------------------------------------------------------------


@pytest.mark.parametrize("argv, field", [
    (["--agent", "sac", "--env", "MountainCarContinuous-v0", "--power", "0.01"],
     r"TrainConfig.power must be in \(0.0, 0.003\]"),
    (["--agent", "sac", "--env", "MountainCarContinuous-v0", "--power", "0"],
     r"TrainConfig.power must be in \(0.0, 0.003\]"),
    (["--agent", "sac", "--env", "Hopper-v5", "--power", "0.001"],
     "TrainConfig.power applies only to MountainCarContinuous-v0"),
    (["--agent", "eps-sac-hold", "--hold", "0"], r"ExploreConfig.hold must be an integer in \[1"),
    (["--agent", "sac-ou", "--ou-theta", "0"], r"ExploreConfig.ou_theta must be in \(0.0, 1.0\]"),
    (["--agent", "sac-ou", "--ou-theta", "-0.1"], r"ExploreConfig.ou_theta must be in"),
    (["--agent", "sac-ou", "--ou-sigma", "-0.1"], r"ExploreConfig.ou_sigma must be in \[0, inf\)"),
    (["--agent", "eps-sac", "--n-chains", "3"], "agent eps-sac does not read n_chains"),
    (["--agent", "eps-sac", "--action-search", "dbas"],
     "agent eps-sac does not read action_search"),
    (["--agent", "sac", "--epsilon", "0.4"], "agent sac does not read epsilon"),
    (["--agent", "pets-sac", "--hold", "5"], "agent pets-sac does not read hold"),
    (["--agent", "sac-ou", "--hold", "5"], "agent sac-ou does not read hold"),
])
def test_bad_exploration_input_is_one_line_exit_2_before_any_work(tmp_path, capsys, argv,
                                                                    field):
    import re

    from pets.cli import main

    assert main(["train", *argv, "--store", str(tmp_path / "s.sqlite")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ")
    assert re.search(field, err), err
    assert not (tmp_path / "s.sqlite").exists()


def test_a_sweep_entry_asking_an_arm_for_a_setting_it_does_not_read_is_one_line():
    from pets.sweepfile import SweepFileError, load

    head = 'seeds = 1\n[[study]]\nname = "M"\nenv = "MountainCarContinuous-v0"\n'
    with pytest.raises(SweepFileError, match="eps-sac does not read n_chains") as err:
        load(head + 'agents = [{ agent = "eps-sac", n_chains = 3 }]\n', "x")
    assert "\n" not in str(err.value)
    with pytest.raises(SweepFileError, match=r"study\[0\]\.hold: no agent of this study reads it"):
        load(head + 'hold = 4\nagents = [{ agent = "sac" }, { agent = "eps-sac" }]\n', "x")
    # A shared setting goes to the arms that read it: here hold to eps-sac-hold alone.
    sweep = load(head + 'hold = 4\nepsilon = 0.4\nagents = [{ agent = "sac" }, '
                 '{ agent = "eps-sac-hold" }]\n', "x")
    by_agent = {s.config().agent: s.config() for s in sweep.runs}
    assert by_agent["eps-sac-hold"].explore.hold == 4 and by_agent["sac"].explore.hold == 1
    with pytest.raises(ConfigError):
        make_config(agent="eps-sac", n_chains=2)

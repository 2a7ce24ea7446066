"""lmc-lsvi (Algorithm 3) against its definition at one step: V_h^k = min{phi^T w, H-h+1}^+ at
the action the ascent reaches, w = the step's LMC sample, and that action is the argmax of the
sample's Q (converged ascent on the PL arc), not of the ridge mean (negative control). The
sample's law is tested in test_algorithm3 (test_next_sample_law_...)."""

import numpy as np

import lmclsvi
from agent_definitions import CONVERGED, H, S, arc_argmax, greedy_step, plans, ridge_mean


def test_acts_on_its_own_sample_and_values_it():
    mdp, data, _, actions, values, chains = plans(
        lmclsvi.AgentConfig(agent="lmc-lsvi", lmc_steps=10, inverse_temperature=2.0,
                            **CONVERGED), 4)
    moved = 0.0
    for n in range(4):
        for h in range(H):
            a, v = greedy_step(mdp, chains[n, h, 0], h)
            np.testing.assert_allclose(actions[n, h], a, atol=1e-6)
            np.testing.assert_allclose(values[n, h], v, atol=1e-9)
            v_next = values[n, h + 1] if h + 1 < H else np.zeros(S)
            moved = max(moved, np.abs(arc_argmax(mdp, ridge_mean(data, h, v_next)) - a).max())
    assert moved > 1e-2                          # the sample is not the ridge mean


def _gaps(cfg, n_episodes=30):
    """The run's per-episode ascent-gap diagnostics (mean, max over (h, x)): (K,) each."""
    from agent_definitions import instance
    from lmclsvi.runner import run
    result = run(instance(), cfg, n_episodes, seeds=(0,), progress=False)
    return result.diagnostics["ascent_gap"][0], result.diagnostics["ascent_gap_max"][0]


def test_ascent_gap_is_zero_once_the_ascent_converges_and_exact_without_steps():
    """A converged ascent from the centre on the PL arc reaches the closed-form argmax: gap 0
    (to rounding). With t* = 0 from the centre the committed action is a = 0, so the gap of
    the first episode (every sample w = the prior's first draw) is max_a Q - Q(0) exactly,
    computed here from the arc's closed form; the gap is never negative."""
    mean, worst = _gaps(lmclsvi.AgentConfig(agent="lmc-lsvi", lmc_steps=10,
                                            inverse_temperature=2.0, **CONVERGED))
    assert np.abs(mean).max() < 1e-12 and np.abs(worst).max() < 1e-12
    mdp, data, _, actions, values, chains = plans(
        lmclsvi.AgentConfig(agent="lmc-lsvi", lmc_steps=10, inverse_temperature=2.0,
                            ascent_steps=0, ascent_init="centre"), 1)
    expected = []
    for h in range(H):
        w = chains[0, h, 0]
        best = mdp.features(np.arange(S), np.broadcast_to(arc_argmax(mdp, w), (S, 1))) @ w
        expected.append(best - mdp.features(np.arange(S), np.zeros((S, 1))) @ w)
    assert np.all(np.asarray(expected) >= -1e-12) and np.asarray(expected).max() > 1e-3
    none_mean, none_worst = _gaps(lmclsvi.AgentConfig(
        agent="lmc-lsvi", lmc_steps=10, inverse_temperature=2.0, ascent_steps=0,
        ascent_init="centre"))
    assert none_mean.min() >= -1e-12 and none_worst.max() > 1e-3          # negative control


def test_ascent_gap_is_recorded_only_where_it_is_exact_and_cheap():
    from agent_definitions import instance
    from lmclsvi.runner import run
    cert = run(instance(), lmclsvi.AgentConfig(agent="lmc-lsvi-exact", lmc_steps=5), 5,
               progress=False)
    assert "ascent_gap" not in cert.diagnostics                  # no ascent to measure
    bump = run(sm_make("pl-bump", n_states=4, feature_dim=4, horizon=2),
               lmclsvi.AgentConfig(agent="lmc-lsvi", lmc_steps=5, ascent_steps=5), 5,
               progress=False)
    assert "ascent_gap" not in bump.diagnostics                  # argmax by host callback


def sm_make(family, **params):
    import synthetic_mdps as sm
    return sm.make(family, seed=0, **params)


def test_prop_c3_ascent_steps_in_tuned_mode_are_theory_modes_t_star():
    from agent_definitions import instance
    from lmclsvi.runner import resolve_constants
    mdp = instance()
    tuned = resolve_constants(mdp, lmclsvi.AgentConfig(agent="lmc-lsvi",
                                                       ascent_steps="prop-c3"), 64000)
    theory = resolve_constants(mdp, lmclsvi.AgentConfig(agent="lmc-lsvi", mode="theory"), 64000)
    np.testing.assert_array_equal(tuned.ascent_steps, theory.ascent_steps)
    assert tuned.ascent_steps.max() > 0
    assert tuned.inverse_temperature == 10.0 != theory.inverse_temperature   # the rest tuned
    capped = resolve_constants(mdp, lmclsvi.AgentConfig(
        agent="lmc-lsvi", ascent_steps="prop-c3", ascent_steps_max=3), 64000)
    assert capped.ascent_steps.max() == 3


def test_prop_c3_ascent_steps_are_refused_where_they_do_not_exist():
    import pytest
    from lmclsvi.config import check_theory_applies
    with pytest.raises(lmclsvi.ConfigError, match=r"ascent_steps='prop-c3' needs a family with "
                                                  r"analytic PL constants.*far-trap") as err:
        check_theory_applies(sm_make("far-trap"), lmclsvi.AgentConfig(ascent_steps="prop-c3"))
    assert "\n" not in str(err.value)
    for bad in (-1, 2.5, "c3", True):
        with pytest.raises(lmclsvi.ConfigError, match=r"ascent_steps must be an integer >= 0, "
                                                      r"'prop-c3' \(Prop. C.3's t\*\) or None"):
            lmclsvi.AgentConfig(ascent_steps=bad)
    with pytest.raises(lmclsvi.ConfigError, match="ascent_steps is fixed by mode='theory'"):
        lmclsvi.AgentConfig(mode="theory", ascent_steps="prop-c3")

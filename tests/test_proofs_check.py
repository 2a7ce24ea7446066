"""proofs_check: every check's negative control fails, the positive case holds, and the CLI's
exit codes and report files.

The negative controls: a wrong covariance formula for Prop. C.1, a non-PL
function for Prop. C.3, correlated chains for Theorem C.11; and, where it is cheap, a wrong
constant or a broken assumption for the others. Each must turn the verdict to "fails".
"""
import argparse
import json

import pytest

import proofs_check as pc
from lab.validation import UsageError
from proofs_check import claims, cli, lemmas
from proofs_check.verdict import Verdict, probability_at_least, probability_at_most


def test_verdict_is_typed():
    with pytest.raises(ValueError):
        Verdict("x", "c", "m", "b", "maybe")
    v = Verdict("x", "c", "m", "b", "holds", numbers={"a": float("inf")})
    assert v.to_json()["numbers"]["a"] == "inf"


def test_frequency_decisions():
    assert probability_at_least(990, 1000, 0.5) == "holds"
    assert probability_at_least(10, 1000, 0.5) == "fails"
    assert probability_at_least(3, 5, 0.5) == "inconclusive"
    assert probability_at_most(0, 1000, 0.1) == "holds"
    assert probability_at_most(500, 1000, 0.1) == "fails"


def test_prop_c1_holds_and_wrong_covariance_fails():
    assert pc.check_prop_c1().verdict == "holds"
    bad = pc.check_prop_c1(covariance=pc.posterior_factor_covariance, n_chains=20_000)
    assert bad.verdict == "fails"
    assert bad.numbers["short"]["max_z"] > bad.numbers["short"]["z_limit"]


def test_exact_law_sampler_has_the_chain_law_and_wrong_covariance_fails():
    from proofs_check.lmc_law import wrong_covariance_stage
    good = pc.check_exact_law(quick=True, n_chains=5_000)
    assert good.verdict == "holds", good.measured
    assert [max(good.numbers[s]["J"]) for s in ("one", "long")] == [1, 1000]
    bad = pc.check_exact_law(quick=True, sampler=wrong_covariance_stage, n_chains=5_000)
    assert bad.verdict == "fails"
    assert not bad.numbers["theory"]["sampler"]["passed"]
    assert bad.numbers["theory"]["chain"]["passed"]          # the chain itself still fits


def test_prop_c3_holds_on_pl_and_fails_on_non_pl():
    assert pc.check_prop_c3(quick=True).verdict == "holds"
    bad = pc.check_prop_c3(quick=True, functions=[pc.multimodal_functions()])
    assert bad.verdict == "fails"


def test_eq21_printed_sign_is_vacuous():
    v = pc.check_eq21_sign(quick=True)
    assert v.verdict == "fails" and v.numbers["printed_min_fraction"] == 1.0
    assert v.numbers["corrected_min_fraction"] < 1.0


def test_theorem_c11_independent_holds_and_correlated_fails():
    assert pc.check_theorem_c11(quick=True).verdict == "holds"
    assert pc.check_theorem_c11(quick=True, correlated=True).verdict == "fails"


def test_lemma_c5_holds_and_too_small_constant_fails():
    assert pc.check_lemma_c5(quick=True).verdict == "holds"
    assert pc.check_lemma_c5(quick=True, width_scale=0.01).verdict == "fails"


def test_elliptical_holds_and_unnormalised_features_fail():
    assert pc.check_elliptical(quick=True).verdict == "holds"
    assert pc.check_elliptical(quick=True, regularization=0.01, feature_scale=10.0).verdict == "fails"


def test_decomposition_is_an_identity_only_with_v_hat():
    good = pc.check_decomposition(quick=True)
    assert good.verdict == "holds" and good.numbers["max_error"] < 1e-9
    assert good.numbers["runner_regret_error"] < 1e-12       # numpy re-derivation vs JAX
    assert pc.check_decomposition(quick=True, value_reading="V_max").verdict == "fails"


def test_n_for_target():
    n = lemmas.n_for_target(0.1)
    assert (1 - pc.verdict.OPTIMISM_P) ** n < 0.1 <= (1 - pc.verdict.OPTIMISM_P) ** (n - 1)


def test_cli_exit_codes_and_reports(tmp_path, capsys):
    out = tmp_path / "rep"
    assert cli.main(["--quick", "--only", "eq21,epsilon", "--report", str(out)]) == 0
    data = json.loads((out / "report.json").read_text())
    assert [d["name"] for d in data] == ["Eq. 21 sign", "Consistency: eps_t*"]
    for d in data:
        assert {"name", "claim", "measured", "bound", "verdict"} <= set(d)
        assert d["verdict"] in ("holds", "fails", "inconclusive")
        assert d["claim"] == claims.claim(d["name"])          # quoted from the one table
    md = (out / "report.md").read_text()
    assert "Eq. 21 sign" in md and "* Where: App. C l. 1016-1021, Eq. 21" in md
    assert "verdict" in capsys.readouterr().out
    assert cli.main(["--quick", "--only", "eq21", "--strict", "--report", str(out)]) == 1
    assert cli.main(["--quick", "--only", "beta", "--strict", "--report", str(out)]) == 0
    assert cli.main(["--only", "no-such-check", "--report", str(out)]) == 2
    assert cli.main(["--bogus"]) == 2
    assert "error:" in capsys.readouterr().err


def test_register_adds_check_subcommand(tmp_path):
    parser = argparse.ArgumentParser(prog="lmclsvi")
    sub = parser.add_subparsers(dest="command", required=True)
    cli.register(sub)
    args, extra = parser.parse_known_args(["check", "--quick", "--only", "delta",
                                           "--report", str(tmp_path)])
    assert args.run(args, extra) == 0
    assert (tmp_path / "report.json").exists()
    with pytest.raises(UsageError):
        args.run(*parser.parse_known_args(["check", "--only", "zzz"]))


def test_every_check_is_registered_once():
    keys = [c.key for c in pc.CHECKS]
    names = [c.name for c in pc.CHECKS]
    assert len(set(keys)) == len(keys) and len(set(names)) == len(names)
    assert pc.select(["Lemma C.8"]) == [c for c in pc.CHECKS if c.key in ("c8", "c8sim")]


def test_claim_table_has_one_row_per_check_and_no_orphans():
    rows = [claims.row_for(c.name) for c in pc.CHECKS]
    assert None not in rows
    assert {r.label for r in rows} == {c.label for c in claims.CLAIMS}
    assert len({c.label for c in claims.CLAIMS}) == len(claims.CLAIMS)
    # The longest label wins: the on-runs check is not Prop. C.3's row.
    assert claims.row_for("Prop. C.3/C.4 on runs").label == "Prop. C.3/C.4 on runs"
    assert claims.row_for("Theorem C.11 [correlated chains]").label == "Theorem C.11"
    assert claims.row_for("Lemma C.4") is None
    assert "(= 19 for eps' = 0.1)" in claims.claim("Theorem C.11", n_stated=19, eps_prime=0.1)
    with pytest.raises(KeyError, match="no claim"):
        claims.claim("Lemma C.99")
    with pytest.raises(KeyError):                            # a $field left unfilled
        claims.claim("Theorem C.11")


def test_recorded_run_is_lmclsvi_run():
    """The instrumented replay commits to the same policies as ``lmclsvi.run``."""
    import numpy as np

    import lmclsvi
    from proofs_check import instrumented as ins
    spec = ins.RunSpec(n_episodes=6, seeds=(0, 3))
    exp = ins.record(spec)
    res = lmclsvi.run(exp.mdp, exp.config, spec.n_episodes, seeds=spec.seeds,
                      record_policies=True, progress=False)
    np.testing.assert_array_equal(res.regret, exp.rec.regret)
    np.testing.assert_array_equal(res.policies, exp.rec.policy)

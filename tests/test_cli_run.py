"""``lmclsvi run``: the table agrees with ``lmclsvi.run``, plots are written, bad input exits 2.

Tiny instances (S=4, H=3, K=20) so that jit compilation dominates; every error case fails
before any episode runs, except the diverging sampler, which stops after one chunk.
"""

import dataclasses
import re
import subprocess
import sys

import numpy as np
import pytest

import lmclsvi
import synthetic_mdps as sm
from lab import cli
from lab import validation

TINY = ["--family", "pl-bump", "--mdp-n-states", "4", "--mdp-horizon", "3", "--no-progress"]


def run_cli(capsys, *argv):
    code = cli.main(["run", *TINY, *argv])
    out, err = capsys.readouterr()
    return code, out, err


def table_rows(out: str) -> dict[str, tuple[float, float, float]]:
    """agent -> (mean, std, ratio) parsed from the printed table."""
    rows = {}
    for line in out.splitlines():
        m = re.match(r"(\S+)\s+pl-bump\s+(\d+)\s+(\d+)\s+(\S+) ± (\S+)\s+(\S+)\s+\S+$", line)
        if m:
            rows[m.group(1)] = tuple(float(m.group(i)) for i in (4, 5, 6))
    return rows


def test_table_matches_the_library_and_plots_are_written(capsys, tmp_path):
    # A non-default field and seed offset: a CLI that dropped either would print other numbers.
    code, out, err = run_cli(capsys, "--agent", "lmc-lsvi,random", "--episodes", "20",
                             "--seeds", "2", "--seed-offset", "3", "--lmc-steps", "7",
                             "--ascent-steps", "5", "--out", str(tmp_path))
    assert code == 0, err
    rows = table_rows(out)
    assert list(rows) == ["lmc-lsvi", "random"]

    mdp = sm.make("pl-bump", seed=0, n_states=4, horizon=3)
    for agent in rows:
        cfg = lmclsvi.AgentConfig(agent=agent, lmc_steps=7, ascent_steps=5)
        res = lmclsvi.run(mdp, cfg, 20, seeds=[3, 4], progress=False)
        final = res.cumulative_regret[:, -1]
        mean, std, ratio = rows[agent]
        assert mean == pytest.approx(final.mean(), abs=1e-6)
        assert std == pytest.approx(final.std(ddof=1), abs=1e-6)
        assert ratio == pytest.approx(final.mean() / res.bound_scale()[-1], rel=1e-4)
    # Algorithm 3 must beat uniform actions even on 20 episodes (a sanity negative control).
    assert rows["lmc-lsvi"][0] < rows["random"][0]

    png = tmp_path / "regret_pl-bump_lmc-lsvi+random_K20.png"
    pdf = png.with_suffix(".pdf")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 5_000
    assert str(png) in out


@pytest.mark.parametrize("argv,needle", [
    (["--agent", "nope"], "agent must be one of"),
    (["--agent", "lmc-lsvi,"], "agent must be a non-empty name"),
    (["--lmc-steps", "0"], "lmc_steps must be an integer >= 1"),
    (["--lmc-steps", "2.5"], "lmc_steps must be an integer >= 1"),
    (["--epsilon", "abc", "--agent", "eps-greedy"], "epsilon must be in [0, 1]"),
    (["--family", "chain", "--mode", "theory"], "mode='theory' needs Prop. C.3's t*"),
    (["--mode", "theory", "--lmc-steps", "5"], "lmc_steps is fixed by mode='theory'"),
    (["--mdp-foo", "1"], "unknown parameter --mdp-foo for family 'pl-bump'"),
    (["--mdp-n-states", "0"], "n_states must be an integer in [1, 100000], got 0"),
    (["--lmc-stepz", "3"], "unknown option --lmc-stepz"),
    (["--family", "nope"], "family must be one of pl-bump"),
    (["--episodes", "0"], "episodes must be an integer >= 1, got 0"),
    (["--seeds", "0"], "seeds must be an integer in [1, 4294967296], got 0"),
    (["--episodes", "x"], "episodes must be an integer >= 1, got 'x'"),
    (["--seed-offset", str(10**30)], "seed_offset must be an integer in [0, 4294967293]"),
    # the second agent is invalid for theory mode: refused before the first one runs
    (["--family", "chain", "--agent", "random,lmc-lsvi", "--mode", "theory"], "mode='theory'"),
])
def test_bad_input_exits_2_with_one_line(capsys, argv, needle):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and out == ""


def test_an_output_path_that_cannot_be_a_directory_is_refused_before_running(capsys, tmp_path):
    (tmp_path / "f").write_text("x")
    for out, needle in ((tmp_path / "f", "is a file"), (tmp_path / "f" / "sub", "is a file")):
        code, out_text, err = run_cli(capsys, "--episodes", "5", "--out", str(out))
        assert code == 2 and needle in err and out_text == ""
        assert len(err.strip().splitlines()) == 1, err


def test_diverging_sampler_exits_2_with_its_message(capsys):
    code, out, err = run_cli(capsys, "--episodes", "3", "--seeds", "1", "--no-plot",
                             "--lmc-step-size", "1e6", "--lmc-steps", "50")
    assert code == 2
    assert err.startswith("error: LMC diverged") and len(err.strip().splitlines()) == 1


def test_help_lists_every_agent_config_field_with_its_docstring():
    out = subprocess.run([sys.executable, "-m", "lab.cli", "run", "--help"],
                         capture_output=True, text=True, check=True).stdout
    docs = validation.field_docs(lmclsvi.AgentConfig)
    flat = " ".join(out.split())
    for field in dataclasses.fields(lmclsvi.AgentConfig):
        if field.name == "agent":
            assert "--agent" in out
            continue
        assert f"--{field.name.replace('_', '-')} " in out, field.name
        # the help text is the field's docstring entry, so the CLI cannot drift from the config
        assert docs[field.name] and " ".join(docs[field.name].split()) in flat, field.name
    assert "--mdp-NAME" in out and "lmclsvi mdp list" in out


def test_field_docs_parser_reads_continuation_lines():
    docs = validation.field_docs(lmclsvi.AgentConfig)
    assert docs["lmc_steps_max"].endswith("(``diagnostics['lmc_capped']``).")
    assert set(docs) == {f.name for f in dataclasses.fields(lmclsvi.AgentConfig)}


def test_field_values_parse_to_the_field_type():
    hints = {"lmc_steps": int | None, "epsilon": float, "beta_rule": str}
    assert validation.parse_value("7", hints["lmc_steps"]) == 7
    assert validation.parse_value("none", hints["lmc_steps"]) is None
    assert validation.parse_value("none", hints["epsilon"]) == "none"   # refused by AgentConfig
    assert validation.parse_value("1e-2", hints["epsilon"]) == pytest.approx(0.01)
    assert validation.parse_value("sqrt", hints["beta_rule"]) == "sqrt"
    assert np.isnan(validation.parse_value("nan", hints["epsilon"]))    # refused by AgentConfig


def test_a_run_result_prints_as_one_short_line():
    import numpy as np
    from lmclsvi.config import AgentConfig
    from lmclsvi.runner import RunResult
    regret = np.full((3, 500), 0.1)
    result = RunResult(AgentConfig(), (0, 1, 2), regret, {"lmc_steps": np.zeros((3, 500, 10))},
                       np.zeros((3, 500, 10, 20, 2)), 4.2, 1e-9, 10, 8, 12.5)
    text = repr(result)
    assert "\n" not in text and len(text) < 200, text
    assert "seeds=3" in text and "episodes=500" in text and "regret 50 +- " in text

"""The command line: output that a person reads, and one-line errors with exit status 2."""

import subprocess
import sys

import pytest

from lab.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_mdp_list_names_every_family_and_its_ranges(capsys):
    code, out, _ = run_cli(capsys, "mdp", "list")
    assert code == 0
    for family in ("pl-bump", "multimodal", "chain", "random"):
        assert f"{family}\n" in out
    assert "--mdp-n-states" in out and "[1, 100000]" in out


def test_family_parameters_take_one_form_and_the_bare_one_is_an_alias_with_a_hint(capsys):
    code, out, err = run_cli(capsys, "mdp", "describe", "chain", "--mdp-n-states", "3")
    assert code == 0 and "S=3" in out and err == ""
    code, alias_out, err = run_cli(capsys, "mdp", "describe", "chain", "--n-states", "3")
    hint, rest = alias_out.split("\n", 1)
    same = lambda text: [l for l in text.splitlines() if not l.rstrip().endswith(" s")]
    assert code == 0 and same(rest) == same(out) and err == ""        # (timings differ)
    assert hint.startswith("hint: ") and "--mdp-n-states" in hint and "alias" in hint
    code, _, err = run_cli(capsys, "mdp", "describe", "chain", "--n-states", "0")
    assert code == 2 and err.count("\n") == 1 and "n_states" in err          # still one line


def test_mdp_describe_prints_the_summary(capsys):
    code, out, _ = run_cli(capsys, "mdp", "describe", "pl-bump", "--seed", "2", "--n-states", "9",
                           "--horizon=4")
    assert code == 0
    assert "S=9 d=8 m=2 H=4" in out
    for label in ("V*_1(x_1)", "gap_bound", "measured L", "measured mu", "analytic mu",
                  "PL certified for every Q*_h"):
        assert label in out


@pytest.mark.parametrize("argv,needle", [
    (["mdp", "describe", "pl-bump", "--n-states", "0"], "n_states must be an integer in [1, 100000], got 0"),
    (["mdp", "describe", "chain", "--foo", "1"], "unknown parameter --foo for family 'chain'"),
    (["mdp", "describe", "nope"], "unknown family 'nope'"),
    (["mdp", "describe", "random", "--logit-scale", "abc"], "logit_scale must be a number in [0, 20]"),
    (["mdp", "describe", "random", "--logit-scale"], "parameter --logit-scale needs a value"),
    (["mdp", "describe", "pl-bump", "--seed", "x"], "--seed: invalid int value"),
    (["mdp", "describe", "pl-bump", "--seed", "-1"], "seed must be a non-negative integer"),
    (["mdp"], "required"),
])
def test_bad_input_exits_2_with_one_line(capsys, argv, needle):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err


def test_console_script_help_explains():
    out = subprocess.run([sys.executable, "-m", "lab.cli", "mdp", "describe", "--help"],
                         capture_output=True, text=True, check=True).stdout
    assert "gap_bound" in out and "--seed" in out


def test_train_is_handed_to_the_deep_rl_command_line(capsys):
    code, _, err = run_cli(capsys, "train", "--steps", "0")
    assert code == 2
    assert "steps must be an integer >= 1, got 0" in err and len(err.strip().splitlines()) == 1


def test_plugins_register_the_command_of_their_name():
    import argparse
    from importlib import metadata
    entries = {e.name: e for e in metadata.entry_points(group="lmclsvi.commands")}
    assert {"check", "train", "figures", "demo"} <= set(entries)
    for name, entry in entries.items():
        sub = argparse.ArgumentParser().add_subparsers()
        entry.load()(sub)
        assert name in sub.choices, name


def test_a_builtin_command_loads_no_plugin():
    out = subprocess.run(
        [sys.executable, "-c", "import sys; from lab.cli import main; main(['mdp', 'list']);"
         " print(sorted({m.split('.')[0] for m in sys.modules} & "
         "{'proofs_check', 'pets', 'paper_figures', 'flax', 'jax'}))"],
        capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_a_plugin_whose_extra_is_missing_says_which_extra(capsys, monkeypatch):
    from importlib import metadata

    from lab import cli
    broken = metadata.EntryPoint("zzz", "no_such_package.cli:register [deep]", cli.COMMANDS_GROUP)
    monkeypatch.setattr(cli, "_plugins", lambda command: [broken])
    code, _, err = run_cli(capsys, "zzz")
    assert code == 2 and "lmclsvi zzz needs the 'deep' extra" in err
    assert "pip install 'lmclsvi[deep]'" in err and len(err.strip().splitlines()) == 1

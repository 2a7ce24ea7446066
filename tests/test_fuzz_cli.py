"""Fuzz: no input to any subcommand gives a traceback or an error of more than one line.

Hypothesis draws each subcommand's options from the same dataclass fields the command line is
generated from (``AgentConfig`` and ``RunSettings`` for ``run``, ``SweepSettings`` for
``sweep``, the four pets configs for ``train``), with values that are valid, out of range, of
the wrong type, non-finite, huge, empty or not text at all, and draws whole sweep files. Every
command runs in-process (so hundreds of inputs take seconds) up to the point where it would
start real work, which a stub turns into ``Accepted``; a refusal must be exit status 2 with
exactly one ``error: ...`` line; anything else that escapes ``main`` fails the test. Runs in
a temporary folder, and files the read commands see must keep every byte.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import typing

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import synthetic_mdps as sm
from lab import cli as lab_cli
from lmclsvi import cli
from lmclsvi.cli_sweep import SweepSettings
from lmclsvi.config import AgentConfig
from lmclsvi.results import RunRecord, Store, config_hash
from lmclsvi.sweepfile import STUDY_KEYS, TOP_KEYS, SweepFileError, from_dict

COUNTS: dict[str, int] = {}          # inputs tried per test (printed at the end with -s)
OUTCOMES = {"accepted": 0, "exit 0": 0, "refused": 0}
FAST = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=list(HealthCheck))


class Accepted(Exception):
    """Raised by the stubs where a command would start real work: the input was accepted."""


def _accept(*args, **kwargs):
    raise Accepted


@pytest.fixture(scope="module", autouse=True)
def _report_counts():
    yield
    print("\nfuzz inputs tried:", json.dumps(COUNTS), "total", sum(COUNTS.values()),
          "| command outcomes:", json.dumps(OUTCOMES))


@pytest.fixture
def sandbox(tmp_path_factory, monkeypatch):
    """A folder to run in, with a store, a text file and an empty file the commands may be
    pointed at; the stubs that stop each command before real work."""
    root = tmp_path_factory.mktemp("fuzz")
    monkeypatch.chdir(root)
    with Store(root / "good.sqlite") as store:
        params = {"n_states": 3, "feature_dim": 4, "horizon": 2, "action_dim": 2, "seed": 0}
        agent = {"agent": "random", "mode": "tuned"}
        store.add_task([RunRecord(config_hash("pl-bump", params, agent, 4), s, "tiny", "T:a",
                                  "pl-bump", params, agent, 3, 4, 2, 2, 4, 1.0, 0.0, 0.1, "t",
                                  np.full(4, 0.5), {}) for s in (0, 1)])
    try:                       # a train-sweep 'd' with two evaluations (figures deep, export)
        from pets.results import Store as DeepStore
        deep = DeepStore(root / "good.sqlite")
        deep.add_to_sweep([("d", "T:sac", 0, "T", "sac-0", 200)])
        deep.start_run("sac-0", "h", "sac", "InvertedPendulum-v5", 0, {})
        for step in (100, 200):
            deep.log_eval("sac-0", step, [float(step)])
        deep.close()
    except ImportError:
        pass
    (root / "notes.txt").write_text("my notes\n")
    (root / "empty.sqlite").write_bytes(b"")
    (root / "tiny.toml").write_text(
        "name='t'\nepisodes=3\n[[study]]\nname='T'\n"
        "mdp=[{family='pl-bump', n_states=3, feature_dim=4, horizon=2}]\n"
        "agents=[{agent='random'}]\n")
    import lmclsvi.sweep
    import paper_figures.theory
    import proofs_check
    import lmclsvi.compare
    monkeypatch.setattr(lmclsvi.compare, "run_agents", _accept)
    monkeypatch.setattr(cli, "summarize", _accept)
    monkeypatch.setattr(lmclsvi.sweep, "run_sweep", _accept)
    monkeypatch.setattr(paper_figures.theory, "draw", _accept)
    monkeypatch.setattr(proofs_check, "run_checks", _accept)
    try:
        import pets.cost
        import pets.sweep
        import pets.train
        monkeypatch.setattr(pets.train, "train", _accept)
        monkeypatch.setattr(pets.sweep, "run_sweep", _accept)
        # a dry run's calibration would train: a measured speed without the work
        monkeypatch.setattr(pets.cost, "calibrate",
                            lambda spec, steps: pets.cost.Calibration(0.01, 3.0, 1.0))
    except ImportError:            # without the 'deep' extra, train must still be one line
        pass
    (root / "deep.toml").write_text(
        "name='d'\nsteps=300\nlearning_starts=100\n[[study]]\nname='T'\n"
        "env='InvertedPendulum-v5'\nagents=[{agent='sac'}, {agent='pets-sac', n_chains=[2, 3]}]\n")
    return root


def _digests(root) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.iterdir()) if p.is_file()}


def check(name: str, argv: list[str], capsys) -> None:
    """Run ``lmclsvi ARGV``: accepted, exit 0, or exit 2 with exactly one ``error:`` line."""
    COUNTS[name] = COUNTS.get(name, 0) + 1
    capsys.readouterr()
    try:
        code = lab_cli.main(argv)
    except Accepted:
        OUTCOMES["accepted"] += 1
        return
    OUTCOMES["exit 0" if code == 0 else "refused"] += 1
    err = capsys.readouterr().err
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)


# -- values: what a person (or a script with a bug) might type ------------------------------

_WORDS = st.sampled_from(["", " ", "none", "paper", "nan", "inf", "-inf", "1e400", "0x10",
                          "1_000", "true", "False", "7.0", "2.5", "-1", "0", "1,2", "256,x",
                          ",", "\u00e9", "a b", "--x", "-"])
_NUMBERS = st.one_of(st.integers(-10**30, 10**30).map(str),
                     st.floats(allow_nan=True, allow_infinity=True).map(repr),
                     st.integers(-3, 60).map(str))


def _text():
    # no NUL (argv cannot carry it), no leading '/': a fuzzed path must stay in the sandbox
    return st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00/"),
                   max_size=8)


def _choices(cls) -> dict[str, tuple]:
    """The allowed words of a config's string fields, so valid values are drawn too."""
    from lmclsvi.action_search import INITS, METHODS
    from lmclsvi.config import AGENTS, BETA_RULES, MODES
    return {"agent": AGENTS, "mode": MODES, "ascent_method": METHODS, "ascent_init": INITS,
            "beta_rule": BETA_RULES, "family": tuple(sm.FAMILIES),
            "executor": ("local", "ray"), "store": ("good.sqlite", "notes.txt", "empty.sqlite",
                                                    "new.sqlite", "sub/new.sqlite")}


def value_for(name: str):
    words = _choices(None).get(name)
    parts = [_WORDS, _NUMBERS, _text()]
    if words:
        parts.append(st.sampled_from(words))
    return st.one_of(*parts)


def options_from(*classes, skip=()):
    """``[--field value, ...]`` for a random subset of the classes' fields (the CLI's own)."""
    names = [f.name for cls in classes for f in dataclasses.fields(cls)
             if f.name not in skip and not dataclasses.is_dataclass(f.default)]
    return st.lists(st.sampled_from(names), max_size=6, unique=True).flatmap(
        lambda chosen: st.tuples(*[value_for(n) for n in chosen]).map(
            lambda values: [tok for n, v in zip(chosen, values)
                            for tok in ("--" + n.replace("_", "-"), v)]))


_JUNK = st.lists(st.one_of(_WORDS, st.sampled_from(["--no-such-option", "--help-me", "x"])),
                 max_size=1)


# -- the subcommands --------------------------------------------------------------------------

# Small instances only: a valid n_states of 10^5 would be a slow input, not a wrong one.
_MDP = st.lists(st.tuples(st.sampled_from(["--mdp-n-states", "--mdp-horizon", "--mdp-feature-dim",
                                           "--mdp-foo", "--mdp-action-dim"]),
                          st.one_of(_WORDS, st.integers(-2, 6).map(str), _text())),
                max_size=2).map(lambda pairs: [t for pair in pairs for t in pair])


@FAST
@given(opts=options_from(cli.RunSettings, AgentConfig), mdp=_MDP, junk=_JUNK,
       agents=st.lists(st.one_of(st.sampled_from(["random", "lmc-lsvi", "random,lmc-lsvi", "x,",
                                                  ""]), _text()), max_size=2))
def test_run(sandbox, capsys, opts, mdp, junk, agents):
    argv = ["run", "--no-progress", "--no-plot", *opts, *mdp, *junk]
    for a in agents:
        argv += ["--agent", a]
    check("run", argv, capsys)


@FAST
@given(family=st.one_of(st.sampled_from(list(sm.FAMILIES)), _text()), mdp=_MDP,
       seed=st.one_of(_NUMBERS, _WORDS))
def test_mdp_describe(sandbox, capsys, family, mdp, seed):
    argv = ["mdp", "describe", family, "--seed", seed,
            *[t.replace("--mdp-", "--") for t in mdp]]
    check("mdp describe", argv, capsys)


@FAST
@given(opts=options_from(SweepSettings), dry=st.booleans(), junk=_JUNK,
       spec=st.sampled_from(["tiny.toml", "smoke", "notes.txt", "nope", "good.sqlite", "."]))
def test_sweep_options(sandbox, capsys, opts, dry, junk, spec):
    before = _digests(sandbox)
    argv = ["sweep", spec, "--no-progress", *opts, *(["--dry-run"] if dry else []), *junk]
    check("sweep", argv, capsys)
    after = _digests(sandbox)
    for name in ("notes.txt", "empty.sqlite"):           # never written by anyone
        assert after[name] == before[name], argv
    if dry:                                             # a dry run creates or changes nothing
        assert after == before, argv


@FAST
@given(cmd=st.sampled_from([["results", "ls"], ["results", "show"], ["report"],
                            ["report", "--json"], ["results", "export", "--csv", "out.csv"],
                            ["figures", "theory"], ["figures", "deep"],
                            ["results", "export", "--csv", "out.csv", "--train-sweep", "d"]]),
       store=st.one_of(st.sampled_from(["good.sqlite", "notes.txt", "empty.sqlite", "missing",
                                        ".", "notes.txt/x"]), _text()),
       sweep=st.one_of(st.none(), st.sampled_from(["tiny", "d"]), _text()), junk=_JUNK)
def test_read_commands(sandbox, capsys, cmd, store, sweep, junk):
    before = _digests(sandbox)
    argv = [*cmd, "--store", store, *(["--sweep", sweep] if sweep is not None else []), *junk]
    check("read", argv, capsys)
    after = _digests(sandbox)
    after.pop("out.csv", None)
    before.pop("out.csv", None)
    assert after == before, argv                        # not one byte, not one new file


@FAST
@given(only=st.lists(st.one_of(st.sampled_from(["c1", "Prop. C.1", "c8", ",", ""]), _text()),
                     max_size=2),
       report=st.one_of(st.sampled_from(["rep", "notes.txt", "notes.txt/sub"]), _text()),
       flags=st.lists(st.sampled_from(["--quick", "--strict", "--list", "--bogus"]), max_size=2))
def test_check(sandbox, capsys, only, report, flags):
    argv = ["check", "--report", report, *flags]
    for o in only:
        argv += ["--only", o]
    check("check", argv, capsys)


def _pets_classes():
    pytest.importorskip("flax")
    from pets.config import TrainConfig
    from pets.langevin import LangevinConfig
    from pets.sac import SACConfig
    from pets.thompson import ThompsonConfig
    return TrainConfig, SACConfig, LangevinConfig, ThompsonConfig


@FAST
@given(data=st.data(), seeds=st.one_of(st.none(), _WORDS, _NUMBERS, st.just("0,1,1")))
def test_train(sandbox, capsys, data, seeds):
    opts = data.draw(options_from(*_pets_classes(), skip=("seed", "progress", "store",
                                                          "checkpoint_dir", "tensorboard")))
    argv = ["train", "--no-progress", *opts, *(["--seeds", seeds] if seeds is not None else [])]
    check("train", argv, capsys)


# -- sweep files: every value a TOML file can hold, at every key --------------------------

_SCALARS = st.one_of(st.integers(-10**20, 10**20), st.floats(), st.booleans(), _text(),
                     st.sampled_from(["pl-bump", "chain", "random", "lmc-lsvi", "theory"]))
_VALUES = st.one_of(_SCALARS, st.lists(_SCALARS, max_size=3),
                    st.dictionaries(st.sampled_from(["a", "family"]), _SCALARS, max_size=2))
_AGENT_KEYS = st.sampled_from([f.name for f in dataclasses.fields(AgentConfig)] + ["label", "x"])
_MDP_KEYS = st.sampled_from(["family", "n_states", "horizon", "feature_dim", "mdp_seed", "zz"])


def _table(keys, base):
    return st.dictionaries(keys, _VALUES, max_size=3).map(lambda extra: {**base, **extra})


_SWEEPS = st.fixed_dictionaries(
    {"episodes": st.one_of(st.integers(-2, 4), _VALUES),
     "study": st.lists(st.fixed_dictionaries(
         {"mdp": st.lists(_table(_MDP_KEYS, {"family": "pl-bump", "n_states": 3, "horizon": 2}),
                          min_size=1, max_size=2),
          "agents": st.lists(_table(_AGENT_KEYS, {"agent": "random"}), min_size=1, max_size=2)},
         optional={"name": _VALUES, "seeds": _VALUES, "episodes": _VALUES}), max_size=2)},
    optional={k: _VALUES for k in sorted(TOP_KEYS - {"study", "episodes"})})


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(data=_SWEEPS)
def test_sweep_file_values(data):
    COUNTS["sweep file"] = COUNTS.get("sweep file", 0) + 1
    try:
        sweep = from_dict(data, "fuzz", "sweep file")
    except SweepFileError as err:
        assert "\n" not in str(err) and str(err), data
        return
    # accepted: every task is a valid run, with distinct labels and hashes
    assert sweep.tasks and len({t.config_hash for t in sweep.tasks}) == len(sweep.tasks)
    for t in sweep.tasks:
        t.make_config()
        assert isinstance(t.label, str) and t.label.isprintable()


def _toml(value) -> str:
    """A TOML literal of ``value`` (the subset a sweep file uses)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") \
            if math.isinf(value) else repr(value)
    if isinstance(value, (int, str)):
        return json.dumps(value) if isinstance(value, str) else str(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"


def _write_sweep_file(path, data: dict, raw: bytes | None):
    """Write sweep ``data`` (top-level keys and a ``study`` list of tables) as TOML to ``path``,
    or the ``raw`` bytes instead when given; returns ``path``."""
    if raw is not None:
        path.write_bytes(raw)
        return path
    lines = [f"{k} = {_toml(v)}" for k, v in data.items() if k != "study"]
    for study in data["study"]:
        lines.append("[[study]]")
        lines += [f"{k} = {_toml(v)}" for k, v in study.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


@FAST
@given(data=_SWEEPS, raw=st.one_of(st.none(), st.binary(max_size=40)))
def test_sweep_files_through_the_command(sandbox, capsys, data, raw):
    """The same files written as TOML (or raw bytes) and given to ``lmclsvi sweep --dry-run``."""
    path = _write_sweep_file(sandbox / "fuzz.toml", data, raw)
    before = _digests(sandbox)
    check("sweep file (command)", ["sweep", str(path), "--dry-run", "--store", "good.sqlite"],
          capsys)
    assert _digests(sandbox) == before


def _deep():
    pytest.importorskip("flax")
    from pets.cli_sweep import TrainSweepSettings
    from pets.sweepfile import field_kinds
    return TrainSweepSettings, field_kinds()


@FAST
@given(data=st.data(), dry=st.booleans(), junk=_JUNK,
       spec=st.sampled_from(["deep.toml", "fig2-reduced", "fig3", "fig1", "notes.txt", "nope",
                             "good.sqlite", ".", "tiny.toml"]))
def test_train_sweep_options(sandbox, capsys, data, dry, junk, spec):
    settings_cls, _ = _deep()
    opts = data.draw(options_from(settings_cls))
    before = _digests(sandbox)
    argv = ["train-sweep", spec, "--no-progress", *opts, *(["--dry-run"] if dry else []), *junk]
    check("train-sweep", argv, capsys)
    after = _digests(sandbox)
    for name in ("notes.txt", "empty.sqlite", "good.sqlite"):    # the stub ran nothing
        assert after[name] == before[name], argv
    if dry:                                             # a dry run creates or changes nothing
        assert after == before, argv


def _deep_sweeps():
    _, kinds = _deep()
    keys = st.sampled_from(sorted(kinds) + ["label", "x", "seeds", "store", "agents"])
    return st.fixed_dictionaries(
        {"steps": st.one_of(st.integers(-2, 400), _VALUES),
         "study": st.lists(st.fixed_dictionaries(
             {"agents": st.lists(_table(keys, {"agent": "sac", "learning_starts": 50}),
                                 min_size=1, max_size=2)},
             optional={"name": _VALUES, "seeds": _VALUES, "env": _VALUES,
                       "hidden": _VALUES, "n_chains": _VALUES}), max_size=2)},
        optional={"name": _VALUES, "seeds": _VALUES, "description": _VALUES,
                  "env": _VALUES, "checkpoint_every": _VALUES, "epsilon": _VALUES})


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_deep_sweep_file_values(data):
    from pets.sweepfile import SweepFileError as DeepError, from_dict as deep_from_dict
    sweep_data = data.draw(_deep_sweeps())
    COUNTS["deep sweep file"] = COUNTS.get("deep sweep file", 0) + 1
    try:
        sweep = deep_from_dict(sweep_data, "fuzz", "sweep file")
    except DeepError as err:
        assert "\n" not in str(err) and str(err), sweep_data
        return
    assert sweep.runs and len({(r.label, r.seed) for r in sweep.runs}) == sweep.n_runs
    for r in sweep.runs:
        assert r.config().checkpoint_every >= 1 and r.label.isprintable()


@FAST
@given(data=st.data(), raw=st.one_of(st.none(), st.binary(max_size=40)))
def test_deep_sweep_files_through_the_command(sandbox, capsys, data, raw):
    """Deep sweep files written as TOML (or raw bytes) through ``train-sweep --dry-run``."""
    sweep_data = data.draw(_deep_sweeps())
    path = _write_sweep_file(sandbox / "fuzz-deep.toml", sweep_data, raw)
    before = _digests(sandbox)
    check("deep sweep file (command)", ["train-sweep", str(path), "--dry-run", "--store",
                                        "good.sqlite"], capsys)
    assert _digests(sandbox) == before


def test_check_fails_on_a_traceback_or_a_two_line_error(sandbox, capsys, monkeypatch):
    """The negative control: the harness does catch what it is there to catch."""
    monkeypatch.setattr(cli, "cmd_mdp_list", lambda args, extra: {}["bug"])
    with pytest.raises(KeyError):
        check("control", ["mdp", "list"], capsys)

    def two_lines(args, extra):
        print("error: one\nerror: two", file=__import__("sys").stderr)
        return 2
    monkeypatch.setattr(cli, "cmd_mdp_list", two_lines)
    with pytest.raises(AssertionError):
        check("control", ["mdp", "list"], capsys)


def test_the_fuzzed_options_are_the_clis_options():
    """The strategies draw from the fields the parser is built from (so they cannot drift)."""
    parser = lab_cli.build_parser("run")
    run = parser._subparsers._group_actions[0].choices["run"]
    options = {o for a in run._actions for o in a.option_strings}
    for cls in (cli.RunSettings, AgentConfig):
        for f in dataclasses.fields(cls):
            if f.name != "agent":
                assert "--" + f.name.replace("_", "-") in options
    hints = typing.get_type_hints(SweepSettings)
    assert set(hints) == {"store", "executor", "address", "workers"}

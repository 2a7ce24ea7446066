"""Fingerprints of everything a refactor must leave bit for bit: every agent's numbers and every
preset's parsed grid.

    python benchmarks/fingerprints.py --out before.json            # theory agents and presets
    python benchmarks/fingerprints.py --deep --check --out after.json
    python benchmarks/fingerprints.py --compare before.json after.json

What is fingerprinted (sha256 of the exact bytes):

* theory: every agent of ``lmclsvi.AGENTS`` on every built-in family of ``synthetic_mdps``
  (the family's defaults at H = 3; a required parameter at ``REQUIRED``'s value), 15
  episodes, seeds (0, 1): the per-episode regret and every diagnostic array; ``lmc-lsvi``
  also with the chain sampler and in theory mode on pl-bump;
* presets: what the store keys every theory and deep preset's runs on (each task's label,
  config hash and seeds; each deep run's id and label);
* ``--deep``: every deep agent of ``pets.config.AGENTS`` for 80 steps at the tests' tiny sizes
  (``tests/model_based_configs.py``): every evaluation and training-episode return and the final
  network parameters;
* ``--check``: the lines of ``lmclsvi check --quick`` with their timings removed.

Run on two revisions and ``--compare`` them: it lists what differs and exits 1 if anything does.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# Parameters a family requires (no default): the value its fingerprint is taken at.
REQUIRED = {"lower-bound": {"budget_episodes": 4000}}


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(np.asarray(a))
        h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    return h.hexdigest()[:16]


def theory_fingerprints() -> dict[str, str]:
    import synthetic_mdps as sm
    import lmclsvi
    from synthetic_mdps.families import REGISTRY

    builtins = [name for name in REGISTRY if not name.startswith("_")]
    configs = {agent: lmclsvi.AgentConfig(agent=agent) for agent in lmclsvi.AGENTS}
    configs["lmc-lsvi[chain]"] = lmclsvi.AgentConfig(agent="lmc-lsvi", lmc_sampler="chain")
    out = {}
    for family in builtins:
        mdp = sm.make(family, seed=0, horizon=3, **REQUIRED.get(family, {}))
        for label, cfg in configs.items():
            res = lmclsvi.run(mdp, cfg, 15, seeds=(0, 1), progress=False)
            diags = [res.diagnostics[k] for k in sorted(res.diagnostics)]
            out[f"theory/{family}/{label}"] = _digest(res.regret, *diags)
    mdp = sm.make("pl-bump", seed=0, horizon=3)
    res = lmclsvi.run(mdp, lmclsvi.AgentConfig(agent="lmc-lsvi", mode="theory"), 15,
                      seeds=(0, 1), progress=False)
    out["theory/pl-bump/lmc-lsvi[theory]"] = _digest(
        res.regret, *[res.diagnostics[k] for k in sorted(res.diagnostics)])
    return out


def _text_digest(items) -> str:
    return hashlib.sha256(repr(list(items)).encode()).hexdigest()[:16]


def preset_fingerprints() -> dict[str, str]:
    """What the store keys a preset's runs on: per task its label, config hash and seeds
    (theory), per run its run id and label (deep). A field added to a task with a default
    that changes no setting leaves these as they were."""
    from lmclsvi import presets as theory_presets
    out = {f"preset/theory/{name}": _text_digest(
        (t.label, t.config_hash, tuple(t.seeds)) for t in theory_presets.preset(name).tasks)
        for name in theory_presets.PRESETS}
    try:
        from pets import sweep_presets
    except ImportError:  # the deep extra is not installed
        return out
    out.update({f"preset/deep/{name}": _text_digest(
        (r.run_id, r.label) for r in sweep_presets.preset(name).runs)
        for name in sweep_presets.PRESETS})
    return out


def deep_fingerprints() -> dict[str, str]:
    import jax
    from pets.config import AGENTS
    from pets.train import train
    sys.path.insert(0, str(ROOT / "tests"))
    from model_based_configs import tiny_config

    out = {}
    for agent in AGENTS:
        with tempfile.TemporaryDirectory() as tmp:
            cfg = tiny_config(Path(tmp), agent, 80, eval_every=40, eval_episodes=1)
            res = train(cfg)
        leaves = jax.tree_util.tree_leaves(res.learner_state)
        out[f"deep/{agent}"] = _digest(np.asarray(res.evals, dtype=np.float64),
                                       np.asarray(res.episode_returns, dtype=np.float64),
                                       *leaves)
    return out


def check_fingerprint() -> dict[str, str]:
    proc = subprocess.run([sys.executable, "-m", "lmclsvi", "check", "--quick"],
                          capture_output=True, text=True, cwd=ROOT)
    # Timings are the only part of the report that may change between identical runs.
    lines = [re.sub(r"\d+(\.\d+)?\s*s\b", "<t>s", line) for line in proc.stdout.splitlines()]
    return {"check/quick": hashlib.sha256("\n".join(lines).encode()).hexdigest()[:16],
            "check/quick/exit": str(proc.returncode)}


def compare(before: Path, after: Path) -> int:
    a, b = json.loads(before.read_text()), json.loads(after.read_text())
    differ = sorted(k for k in a.keys() & b.keys() if a[k] != b[k])
    only = sorted(a.keys() ^ b.keys())
    for key in differ:
        print(f"differs: {key}  {a[key]} -> {b[key]}")
    for key in only:
        print(f"only in {'before' if key in a else 'after'}: {key}")
    same = len(a.keys() & b.keys()) - len(differ)
    print(f"{same} identical, {len(differ)} differ, {len(only)} in one file only")
    return 1 if differ else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, help="write the fingerprints here (JSON)")
    parser.add_argument("--deep", action="store_true", help="also every deep agent (minutes)")
    parser.add_argument("--check", action="store_true", help="also `lmclsvi check --quick`")
    parser.add_argument("--no-theory", action="store_true", help="skip the theory agents")
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    args = parser.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    prints = preset_fingerprints()
    if not args.no_theory:
        prints.update(theory_fingerprints())
    if args.deep:
        prints.update(deep_fingerprints())
    if args.check:
        prints.update(check_fingerprint())
    text = json.dumps(prints, indent=1, sort_keys=True)
    if args.out:
        args.out.write_text(text + "\n")
        print(f"{len(prints)} fingerprints written to {args.out}")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

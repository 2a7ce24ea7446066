"""pets.precision: a run's numbers do not depend on jax_enable_x64 (bit for bit), nor on
whether its programs came from the persistent compilation cache (``lab.jax_cache``).

Each case trains a tiny run in two fresh processes, one with ``jax_enable_x64`` switched on
first (what importing the theory side does), one without, and compares every number the
store holds (evaluations, training metrics except wall-clock speed) and every final
parameter, bit for bit. The negative control shows that the comparison can fail: the same
SAC update compiled with plain ``jax.jit`` in the x64 process differs from ``pets.jit``'s.
"""
import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("flax")
pytest.importorskip("gymnasium")

_SCRIPT = r"""
import hashlib, json, sqlite3, sys
import jax
hits = []
jax.monitoring.register_event_listener(
    lambda name, **kw: hits.append(name) if name == "/jax/compilation_cache/cache_hits" else None)
if sys.argv[1] == "on":
    import lmclsvi.jax64  # noqa: F401  (the theory side: switches x64 on process-wide)
assert jax.config.jax_enable_x64 == (sys.argv[1] == "on")
import numpy as np
from pets.train import make_config, train
kw = {k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(sys.argv[2]).items()}
cfg = make_config(**kw, store=sys.argv[3] + "/s.sqlite", checkpoint_dir=sys.argv[3] + "/ck",
                  progress=False)
r = train(cfg)
db = sqlite3.connect(sys.argv[3] + "/s.sqlite")
rows = db.execute("SELECT step, mean_return, std_return, returns_json FROM pets_evals "
                  "ORDER BY step").fetchall()
rows += db.execute("SELECT step, name, value FROM pets_metrics WHERE name != 'steps_per_sec' "
                   "ORDER BY step, name").fetchall()
leaves = jax.tree.leaves((r.learner_state, r.langevin_state,
                          None if r.model_state is None else r.model_state.dynamics))
h = hashlib.sha256()
for x in leaves:
    x = np.asarray(x)
    h.update(x.dtype.str.encode() + str(x.shape).encode() + x.tobytes())
# Negative control: one SAC update compiled with plain jax.jit in this process.
from pets.replay import Batch
from pets import sac as sac_module
sac = sac_module.make(cfg, 4, 1)
st = sac.init(jax.random.PRNGKey(0))
b = Batch(*(np.full(s, 0.5, np.float32) for s in [(1, 8, 4), (1, 8, 1), (1, 8), (1, 8, 4), (1, 8)]))
plain = jax.tree.leaves(jax.jit(sac._update)(st, b)[0])
pinned = jax.tree.leaves(sac.update(st, b)[0])
same = all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(plain, pinned))
print(json.dumps({"rows": [[repr(v) for v in row] for row in rows], "params": h.hexdigest(),
                  "n_leaves": len(leaves), "plain_jit_same": same, "cache_hits": len(hits)}))
"""

_TINY = dict(env="InvertedPendulum-v5", steps=160, learning_starts=60, eval_every=80,
             eval_episodes=1, log_every=20, hidden=(16, 16), batch_size=16, n_chains=3,
             n_init=3, n_grad_steps=3, epsilon=0.5)
_MODEL = dict(model_train_freq=50, rollout_batch_size=64, rollout_chunk=64, ensemble_size=3,
              elites=2, model_hidden=(16, 16), weight_decays=(2.5e-5, 5e-5, 1e-4),
              max_epochs=3, gradient_steps=2)


def _start(tmp_path, x64: str, kw: dict, cache="off", name=None) -> subprocess.Popen:
    """A fresh process training ``kw`` with x64 "on" or "off" and the persistent compilation
    cache in directory ``cache`` (default "off": nothing is loaded or written)."""
    d = tmp_path / (name or x64)
    d.mkdir()
    return subprocess.Popen([sys.executable, "-c", _SCRIPT, x64, json.dumps(kw), str(d)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "JAX_PLATFORMS": "cpu",
                                 "LMCLSVI_JAX_CACHE": str(cache)})


def _result(p: subprocess.Popen) -> dict:
    out, err = p.communicate()
    assert p.returncode == 0, err[-2000:]
    return json.loads(out.strip().splitlines()[-1])


def test_a_run_is_bit_identical_with_x64_on_or_off(tmp_path):
    # PETS-MBPO with DBAS touches every deep-side program: SAC, the Langevin chains, the
    # Thompson search (DBAS's EM), the dynamics ensemble's fit and the model rollouts.
    kw = dict(_TINY, agent="pets-mbpo", action_search="dbas", dbas_samples=40,
              dbas_iterations=2, dbas_components=2, dbas_quantile=0.75, **_MODEL)
    procs = _start(tmp_path, "on", kw), _start(tmp_path, "off", kw)  # both at once
    on, off = (_result(p) for p in procs)
    assert len(off["rows"]) > 10 and off["n_leaves"] > 20
    assert on["rows"] == off["rows"]
    assert on["params"] == off["params"]
    # The harness can see a difference: plain jax.jit under x64 gives other bits, and in
    # the x64-off process the two compilations agree.
    assert off["plain_jit_same"] and not on["plain_jit_same"]


def test_a_run_from_a_warm_compilation_cache_is_bit_identical(tmp_path):
    """Three fresh processes train the same tiny PETS-SAC run (SAC, the Langevin chains, the
    Thompson search): one with the cache off, one filling an empty cache, one loading from it.
    The loading process must hit the cache (so the comparison is not vacuous) and all three
    give the same bits."""
    kw = dict(_TINY, agent="pets-sac")
    cache = tmp_path / "jax-cache"
    procs = (_start(tmp_path, "off", kw, name="no-cache"),
             _start(tmp_path, "off", kw, cache=cache, name="cold"))
    fresh, cold = (_result(p) for p in procs)
    assert any(cache.iterdir()), "the first process wrote no compiled program"
    warm = _result(_start(tmp_path, "off", kw, cache=cache, name="warm"))
    assert fresh["cache_hits"] == 0 and warm["cache_hits"] > 0
    assert fresh["rows"] == cold["rows"] == warm["rows"]
    assert fresh["params"] == cold["params"] == warm["params"]

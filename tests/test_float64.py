"""float64 is switched on in one place (lmclsvi.jax64), and importing the package alone does not."""
import subprocess
import sys


def _run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                          text=True).stdout.strip()


def test_importing_lmclsvi_loads_no_jax():
    # The negative half: the lazy package init must not pull JAX (or its x64 switch) in.
    assert _run("import sys, lmclsvi; print('jax' in sys.modules)") == "False"


def test_theory_modules_compute_in_float64():
    out = _run("import lmclsvi.lmc, jax.numpy as jnp; print(jnp.zeros(1).dtype)")
    assert out == "float64"


def test_public_names_resolve_lazily():
    assert _run("import lmclsvi; print(lmclsvi.run.__module__, lmclsvi.AgentConfig().agent)") \
        == "lmclsvi.runner lmc-lsvi"


def test_importing_synthetic_mdps_loads_no_solver_or_jax():
    # cvxpy (and the JAX it imports) load only when a softmax-family instance is built.
    assert _run("import sys, synthetic_mdps; print('cvxpy' in sys.modules or 'jax' in sys.modules)") \
        == "False"
    assert _run("import sys, synthetic_mdps as sm; sm.make('random', seed=0); "
                "print('cvxpy' in sys.modules)") == "True"


def test_importing_pets_configs_leaves_float64_off():
    # pets validates through lab.validation, which must not pull in lmclsvi's JAX modules.
    code = ("import sys, pets.config, pets.sac, pets.langevin, pets.thompson, pets.train, jax; "
            "print('lmclsvi.jax64' in sys.modules, jax.config.jax_enable_x64)")
    assert _run(code) == "False False"

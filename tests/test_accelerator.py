"""Work goes where JAX's default device is (an accelerator when one is present, `pip install
-e '.[gpu]'`): no module pins a platform or a device, and processes that share an accelerator
do not each preallocate most of its memory. Nothing here needs a GPU."""
import ast
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("pets", "lmclsvi", "paper_figures", "proofs_check", "synthetic_mdps")
# Environment variables and config options that choose JAX's platform or device.
_PIN_NAMES = ("JAX_PLATFORMS", "JAX_PLATFORM_NAME", "CUDA_VISIBLE_DEVICES", "jax_platforms",
              "jax_platform_name", "jax_default_device", "jax_cuda_visible_devices")


def _const(node) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def pins(source: str) -> list[str]:
    """The lines of ``source`` that pin JAX to a platform or device: setting one of
    ``_PIN_NAMES`` (``jax.config.update``, ``os.environ[...] =``, ``setdefault``, ``putenv``),
    ``jax.devices("cpu")`` / ``local_devices(backend=...)``, ``jax.default_device(...)``, and
    ``device_put`` with a device argument."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Subscript) and _const(t.slice) in _PIN_NAMES:
                    found.append(f"line {node.lineno}: sets {_const(t.slice)}")
        if not isinstance(node, ast.Call):
            continue
        name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
        first = _const(node.args[0]) if node.args else None
        keywords = {k.arg for k in node.keywords}
        if name in ("update", "setdefault", "putenv", "__setitem__") and first in _PIN_NAMES:
            found.append(f"line {node.lineno}: {name}({first!r}, ...)")
        elif name in ("devices", "local_devices") and (node.args or "backend" in keywords):
            found.append(f"line {node.lineno}: {name}(...) names a platform")
        elif name == "default_device":
            found.append(f"line {node.lineno}: default_device(...)")
        elif name == "device_put" and (len(node.args) > 1 or "device" in keywords):
            found.append(f"line {node.lineno}: device_put to a named device")
    return found


def test_no_module_pins_a_platform_or_a_device():
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            hits = pins(path.read_text())
            if hits:
                found[str(path.relative_to(ROOT))] = hits
    assert not found


@pytest.mark.parametrize("snippet", [
    "import jax\njax.config.update('jax_platforms', 'cpu')",
    "import jax\njax.config.update('jax_platform_name', 'cpu')",
    "import os\nos.environ['JAX_PLATFORMS'] = 'cpu'",
    "import os\nos.environ.setdefault('CUDA_VISIBLE_DEVICES', '')",
    "import jax\nx = jax.device_put(1.0, jax.devices('cpu')[0])",
    "import jax\nd = jax.local_devices(backend='cpu')",
    "import jax\nwith jax.default_device(None):\n    pass",
])
def test_the_pin_finder_finds_each_kind_of_pin(snippet):
    """The negative control: each way to pin is caught (so the test above can fail)."""
    assert pins(snippet)
    assert not pins("import jax\nx = jax.device_put(1.0)\nd = jax.devices()[0]")


def test_local_workers_that_may_share_an_accelerator_do_not_preallocate(monkeypatch):
    from lab.executor import PREALLOCATE, execute
    monkeypatch.delenv(PREALLOCATE, raising=False)
    seen = []
    execute([PREALLOCATE, "JAX_PLATFORMS"], os.getenv, lambda job, r: seen.append((job, r)),
            "local", workers=2)
    assert dict(seen)[PREALLOCATE] == "false"
    assert dict(seen)["JAX_PLATFORMS"] == os.environ.get("JAX_PLATFORMS")  # inherited, not set


def test_ray_runs_with_a_gpu_do_not_preallocate():
    from pets.sweep import ray_resources
    off = {"env_vars": {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"}}
    assert ray_resources(1.0, 0.5) == {"num_cpus": 1.0, "num_gpus": 0.5, "runtime_env": off}
    assert ray_resources(2.0, 1.0) == {"num_cpus": 2.0, "num_gpus": 1.0, "runtime_env": off}
    assert ray_resources(1.0, 0.0) == {"num_cpus": 1.0, "num_gpus": 0.0}


def test_the_gpu_extra_pins_the_cuda_plugin_of_the_installed_jax():
    """The CUDA plugin refuses a jaxlib of another version, so the extra pins all three at
    the jax this environment runs (raise them together)."""
    import tomllib
    from importlib import metadata
    extra = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]["gpu"]
    pins_ = dict(req.replace("[cuda12]", "").replace("[with-cuda]", "").split("==")
                 for req in extra)
    version = metadata.version("jax")
    assert pins_ == {"jax": version, "jaxlib": version, "jax-cuda12-plugin": version}
    assert metadata.version("jaxlib") == version

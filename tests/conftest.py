import os

# Tests must not depend on the machine's thread count or on a GPU.
os.environ.setdefault("JAX_PLATFORMS", "cpu")

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("default", deadline=None, max_examples=25,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("default")


import pytest  # noqa: E402


class _CheckoutMetadata:
    """``importlib.metadata`` whose ``lmclsvi.commands`` entry points are this checkout's
    pyproject.toml (the installed ones are whatever tree was last pip-installed)."""

    def __init__(self):
        import tomllib
        from importlib import metadata
        from pathlib import Path
        self._real = metadata
        pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
        groups = tomllib.loads(pyproject.read_text())["project"].get("entry-points", {})
        self._groups = {g: [metadata.EntryPoint(n, v, g) for n, v in eps.items()]
                        for g, eps in groups.items()}

    def entry_points(self, group=None, **kw):
        if group in self._groups:
            return self._groups[group]
        return self._real.entry_points(group=group, **kw)

    def __getattr__(self, name):
        return getattr(self._real, name)


_CHECKOUT = _CheckoutMetadata()


@pytest.fixture(autouse=True)
def _checkout_commands(monkeypatch):
    """``lmclsvi``'s commands (and the results file's declared tables) come from this
    checkout's pyproject.toml."""
    from lab import cli, store
    monkeypatch.setattr(cli, "metadata", _CHECKOUT)
    monkeypatch.setattr(store, "metadata", _CHECKOUT)


@pytest.fixture
def registered():
    """Register families in this process for one test, then remove them: ``registered(family)``
    returns the family's name."""
    import synthetic_mdps as sm
    names = []

    def add(family):
        sm.register_family(family)
        names.append(family.name)
        return family.name
    yield add
    for name in names:
        sm.unregister_family(name)

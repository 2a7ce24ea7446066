"""``make(name, seed, **params)``: build a family member with checked parameters.

The families are the built-in ones (``families.REGISTRY``, in its order) followed by those
other installed packages register under the entry-point group ``synthetic_mdps.families``
(``name = "package.module:FAMILY"``, FAMILY a ``synthetic_mdps.Family``), sorted by name, and
those ``register_family`` adds in this process. Plugins are loaded on the first look-up, not
at ``import synthetic_mdps``. A plugin that fails to load or check, or whose name is taken, is
skipped and its one-line reason kept in ``plugin_errors()`` (``lmclsvi mdp list`` prints them):
a broken plugin never breaks the other families.

Seeds. A built-in family's instance ``seed`` is drawn from ``SeedSequence([seed, index])``, its
index in ``families.REGISTRY`` (append only). Any other family's from ``SeedSequence([seed,
PLUGIN_TAG, w0, w1, w2, w3])`` with ``w`` the first 16 bytes of SHA-256 of its name (four
little-endian uint32 words): stable whatever else is installed, and never a built-in's.
"""

from __future__ import annotations

import hashlib
from importlib import metadata
from typing import Callable, Mapping, NamedTuple

import numpy as np

from . import noise
from .core import InvalidMDPError, LinearMDP, Param, resolve_params
from .families import REGISTRY
from .user_family import Family

ENTRY_POINT_GROUP = "synthetic_mdps.families"
PLUGIN_TAG = 0x5EED_FA31
BUILTIN_SOURCE = "synthetic_mdps (built-in)"
BUILTIN_NAMES: tuple[str, ...] = tuple(REGISTRY)


class Entry(NamedTuple):
    """One registered family: what ``make`` and the listings need."""

    name: str
    params: Mapping[str, Param]
    doc: str
    build: Callable[[np.random.Generator, dict], LinearMDP]
    extras: Callable | None
    source: str                       # the distribution that registered it
    seed_words: tuple[int, ...]


_ENTRIES: dict[str, Entry] | None = None
_ERRORS: list[str] = []
_IN_PROCESS: set[str] = set()


def plugin_seed_words(name: str) -> tuple[int, ...]:
    """The words after the instance seed in a non-built-in family's SeedSequence."""
    digest = hashlib.sha256(name.encode()).digest()[:16]
    return (PLUGIN_TAG, *(int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4)))


def _builtin_entries() -> dict[str, Entry]:
    return {name: Entry(name, module.PARAMS, module.__doc__ or "", module.make,
                        getattr(module, "extras", None), BUILTIN_SOURCE, (index,))
            for index, (name, module) in enumerate(REGISTRY.items())}


def _family_entry(family: Family, source: str) -> Entry:
    return Entry(family.name, family.params, family.doc, family.make, family.extras, source,
                 plugin_seed_words(family.name))


def _distribution(entry_point) -> str:
    dist = getattr(entry_point, "dist", None)
    return f"package {dist.name}" if dist is not None else f"entry point {entry_point.value}"


def _one_line(err: Exception) -> str:
    text = " ".join(str(err).split())
    return text if isinstance(err, InvalidMDPError) else f"{type(err).__name__}: {text}"


def _load() -> dict[str, Entry]:
    global _ENTRIES
    if _ENTRIES is not None:
        return _ENTRIES
    entries = _builtin_entries()
    found: dict[str, list[tuple[Family, str]]] = {}
    points = sorted(metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: (e.name, e.value))
    for point in points:
        source = _distribution(point)
        try:
            family = point.load()
        except Exception as err:  # noqa: BLE001 - a broken plugin is reported and skipped
            _ERRORS.append(f"skipped family {point.name!r} from {source}: {_one_line(err)}")
            continue
        if not isinstance(family, Family):
            _ERRORS.append(f"skipped family {point.name!r} from {source}: {point.value} is a "
                           f"{type(family).__name__}, not a synthetic_mdps.Family")
            continue
        found.setdefault(family.name, []).append((family, source))
    for name in sorted(found):
        claims = found[name]
        if name in entries:
            for _, source in claims:
                _ERRORS.append(f"skipped family {name!r} from {source}: the name is taken by "
                               f"{entries[name].source}")
        elif len(claims) > 1:
            sources = " and ".join(source for _, source in claims)
            _ERRORS.append(f"skipped family {name!r}: defined by both {sources}; "
                           f"rename one of them")
        else:
            entries[name] = _family_entry(*claims[0])
    _ENTRIES = entries
    return entries


def register_family(family: Family, source: str = "this process") -> None:
    """Add ``family`` to this process's families (``sm.FAMILIES`` and everything built on it).

    The entry-point group is the way to register a family for every process; this is for a
    notebook or a test. A name already registered is refused (``InvalidMDPError``). The
    Gymnasium id is added when ``synthetic_mdps.gym_env`` is (or has been) imported.
    """
    if not isinstance(family, Family):
        raise InvalidMDPError(f"register_family needs a synthetic_mdps.Family, got "
                              f"{type(family).__name__}")
    entries = _load()
    if family.name in entries:
        raise InvalidMDPError(f"family {family.name!r} from {source} is refused: the name is "
                              f"taken by {entries[family.name].source}")
    entries[family.name] = _family_entry(family, source)
    _IN_PROCESS.add(family.name)
    import sys
    gym_env = sys.modules.get(__package__ + ".gym_env")
    if gym_env is not None:
        gym_env.register_envs()


def unregister_family(name: str) -> None:
    """Remove a family ``register_family`` added (built-in and plugin families stay)."""
    if name not in _IN_PROCESS:
        raise InvalidMDPError(f"family {name!r} is not one register_family added")
    _IN_PROCESS.discard(name)
    _load().pop(name)


def families() -> tuple[str, ...]:
    """Every registered family's name: the built-ins in their order, then the others."""
    return tuple(_load())


def plugin_errors() -> tuple[str, ...]:
    """One line per plugin family that was skipped, and why."""
    _load()
    return tuple(_ERRORS)


def family_source(name: str) -> str:
    """Which distribution registered ``name`` (``synthetic_mdps (built-in)`` for ours)."""
    return family_entry(name).source


def family_params(name: str) -> dict[str, Param]:
    """The parameters a family accepts, with defaults, ranges and meaning."""
    return dict(family_entry(name).params)


def family_doc(name: str) -> str:
    """The family's documentation: construction, validity, certification, constants."""
    return family_entry(name).doc


def family_extras(name: str):
    """The family's ``extras(mdp, plan) -> rows`` for summaries, or None."""
    return family_entry(name).extras


# Options every family takes besides its own PARAMS: name -> (default, the values allowed).
COMMON_OPTIONS = {"reward_noise": ("none", noise.SPEC_HELP + "; what agents observe of the "
                                           "reward (regret stays exact)")}


def make(name: str, seed: int = 0, reward_noise="none", **params) -> LinearMDP:
    """Build the member of family ``name`` drawn with ``seed``.

    ``reward_noise`` (``noise``: "none", "bernoulli", "gaussian:SIGMA") sets what agents
    observe of the reward; it draws nothing here, so it changes no other number of the MDP.

    Unknown or out-of-range parameters raise ``InvalidMDPError`` naming the parameter and
    its allowed range. The same (name, seed, params) always gives the same MDP, bit for bit:
    the generator is seeded from a ``SeedSequence`` of the seed and the family (module
    docstring), never global state.
    """
    entry = family_entry(name)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidMDPError(f"seed must be a non-negative integer, got {seed!r}")
    observed = noise.parse(reward_noise)
    resolved = resolve_params(entry.name, entry.params, params)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), *entry.seed_words]))
    mdp = entry.build(rng, resolved)
    # Recorded only when there is noise, so the parameters (and the store's config hashes)
    # of noiseless instances are what they always were.
    extra = {} if observed.kind == "none" else {"reward_noise": observed.spec}
    recorded = {k: v for k, v in resolved.items()
                if entry.params[k].recorded_at_default or v != entry.params[k].default}
    return LinearMDP(mdp.family, {**recorded, **extra, "seed": int(seed)}, mdp.theta, mdp.mu,
                     mdp.initial_state, mdp.feature_map, observed)


def family_entry(name: str) -> Entry:
    """The registry's entry of ``name`` (built-in or registered); an unknown name is one
    ``InvalidMDPError`` line that lists the families."""
    entries = _load()
    if name not in entries:
        raise InvalidMDPError(f"unknown family {name!r}; choose one of: {', '.join(entries)}")
    return entries[name]


def __getattr__(attr: str):
    # ``FAMILIES`` is computed on each access: plugins load on first use, and a family
    # ``register_family`` adds later is in it too.
    if attr == "FAMILIES":
        return families()
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")

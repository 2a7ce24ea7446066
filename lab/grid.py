"""The generic half of sweep files: TOML in, one-line errors naming the key, grids counted
before they are expanded.

A sweep file (the theory side's ``lmclsvi.sweepfile``, the deep side's ``pets.sweepfile``) is
a TOML document of ``[[study]]`` tables whose list values expand into a grid (the cartesian
product over the keys that hold lists). What is common to both lives here: reading the text
(``read_toml``, ``read_toml_path``), the checks that name the key (``check_keys``, ``name``,
``typed``, ``values``, ``entries``, seed counts and lists), counting a grid without expanding it
(``grid_size``) and expanding it (``product``). It imports neither JAX nor numpy, so the deep
side can use it without switching JAX to float64 (``lmclsvi.jax64``).
"""

from __future__ import annotations

import itertools
import tomllib
from pathlib import Path
from typing import Any

from .validation import SEED_MAX, ConfigError, seed_list

__all__ = ["SweepFileError", "MAX_TASKS", "MAX_RUNS", "read_toml", "read_toml_path", "entries",
           "grid_size", "product", "check_keys", "typed", "name", "values", "seed_count", "seeds"]

# A sweep larger than this is refused at once, with its size, instead of expanded (a typo such
# as seeds = 1000000000 must not hang --dry-run); the paper preset has 70 tasks, 700 runs.
MAX_TASKS = 10_000
MAX_RUNS = 1_000_000


class SweepFileError(ConfigError):
    """An invalid sweep file; the message is one line naming the key."""


def read_toml(source: str, where: str = "sweep file") -> dict:
    """TOML text ``source`` as a dict; bad TOML is a one-line ``SweepFileError``."""
    try:
        return tomllib.loads(source)
    except tomllib.TOMLDecodeError as err:
        raise SweepFileError(f"{where}: not valid TOML ({err})") from None


def read_toml_path(path: str | Path) -> tuple[dict, str, str]:
    """The TOML file at ``path`` as (its dict, the file's stem, "sweep file NAME" for errors)."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as err:
        raise SweepFileError(f"cannot read sweep file {path}: {err.strerror}") from None
    except UnicodeDecodeError as err:
        raise SweepFileError(f"sweep file {path.name} is not UTF-8 text (byte {err.start}); TOML "
                             f"files are UTF-8") from None
    where = f"sweep file {path.name}"
    return read_toml(text, where), path.stem, where


def entries(entries, where) -> list[dict]:
    if isinstance(entries, dict):
        entries = [entries]
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise SweepFileError(f"{where} must be a non-empty list of tables")
    return entries


def grid_size(table: dict, where: str, defaults: dict, keep=()) -> int:
    """How many combinations ``product`` will expand ``table`` into (without expanding)."""
    size = 1
    for k, v in {**defaults, **table}.items():
        if k in keep:
            continue
        if isinstance(v, list):
            if not v:
                raise SweepFileError(f"{where}.{k}: an empty list expands to no runs")
            size *= len(v)
    return size


def product(table: dict, where) -> list[dict]:
    keys = list(table)
    values = []
    for k in keys:
        v = table[k]
        if isinstance(v, list):
            if not v:
                raise SweepFileError(f"{where}.{k}: an empty list expands to no runs")
            if any(isinstance(x, (list, dict)) for x in v):
                raise SweepFileError(f"{where}.{k}: a grid is a flat list of values, got {v!r}")
            values.append(v)
        elif isinstance(v, dict):
            raise SweepFileError(f"{where}.{k} must be a value or a list of values, not a table")
        else:
            values.append([v])
    return [dict(zip(keys, combo)) for combo in itertools.product(*values)]


def check_keys(table: dict, allowed: set, where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise SweepFileError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")


def typed(value, kind, where):
    if not isinstance(value, kind):
        raise SweepFileError(f"{where} must be a {kind.__name__}, got {value!r}")
    return value


def name(value, where) -> str:
    """A name that prints on one line and identifies rows: a non-empty printable string."""
    if not isinstance(value, str) or not value.strip() or not value.isprintable() \
            or len(value) > 200:
        raise SweepFileError(f"{where} must be a non-empty printable string of at most 200 "
                             f"characters, got {value!r}")
    return value


def values(value, where) -> list:
    if value is None:
        raise SweepFileError(f"{where} is required (here or at the top level)")
    if isinstance(value, list) and not value:
        raise SweepFileError(f"{where}: an empty list expands to no runs")
    return value if isinstance(value, list) else [value]


def seed_count(value: Any, where: str) -> int:
    """The number of seeds ``value`` names, checked without building a range of them."""
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= MAX_RUNS:
            raise SweepFileError(f"{where} must be a count in [1, {MAX_RUNS:,}] or a list of "
                                 f"seeds, got {value:,}")
        return value
    if isinstance(value, list) and value:
        return len(value)
    raise SweepFileError(f"{where} must be a count >= 1 or a list of distinct seeds in "
                         f"[0, {SEED_MAX}], got {value!r}")


def seeds(value: Any, where: str) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        return tuple(range(seed_count(value, where)))
    try:
        return seed_list(where, value)
    except ConfigError:
        raise SweepFileError(f"{where} must be a count >= 1 or a list of distinct seeds in "
                             f"[0, {SEED_MAX}], got {value!r}") from None

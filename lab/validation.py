"""One way to validate: the error classes, the range checks and the option generator that every
config (``AgentConfig``, ``ActionSearchConfig``, the ``pets`` configs) and both command lines
(``lmclsvi``, ``python -m pets``) share.

It imports neither JAX nor numpy, so ``pets`` can use it without loading ``lmclsvi``'s JAX
modules (and their float64 switch, ``lmclsvi.jax64``).

Errors. Every error that a person at the command line caused derives from ``InputError``:
its message is one line naming the field (or option, key, file) and what is allowed, and the
command lines print it as ``error: <message>`` with exit status 2. ``ConfigError`` is a bad
config value (also a ``ValueError``), ``UsageError`` a bad command line.

Checks. ``integer``, ``number``, ``positive``, ``non_negative``, ``in_range`` and ``choice``
raise ``ConfigError("<owner>.<name> must be <range>, got <value>")``; ``owner`` is the config
class's name, or "" for a bare field name. Numbers are ``int`` or ``float`` but never ``bool``,
and finite unless a check says otherwise; a string that looks like a number is not a number
(the command lines convert first, so a config never coerces).

Options. ``add_options(parser, cls)`` adds one ``--field-name`` option per dataclass field,
its help the field's entry in the docstring's ``Attributes:`` section (``field_docs``), and
``option_values(args, kinds)`` reads them back as the fields' types (``parse_value``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import numbers
import re
import textwrap
import typing
from typing import Iterable

__all__ = ["InputError", "ConfigError", "UsageError", "integer", "number", "positive",
           "non_negative", "in_range", "choice", "seed_list", "output_dir", "field_docs", "add_options",
           "option_values", "parse_value", "Parser", "HelpFormatter", "NONE_WORDS", "SEED_MAX"]

# Optional fields take one of these words on a command line for None.
NONE_WORDS = ("none", "paper")
# Seeds become uint32 PRNG keys (JAX) and numpy SeedSequence entropy: one range for all.
SEED_MAX = 2**32 - 1


class InputError(Exception):
    """Bad input from a person (config value, command line, file, store): one line, exit 2."""


class ConfigError(InputError, ValueError):
    """A config value out of range; the message names the field and the allowed range."""


class UsageError(InputError):
    """A bad command line (unknown option, missing argument, value that does not parse)."""


# -- range checks ---------------------------------------------------------------------------

def _where(owner: str, name: str) -> str:
    return f"{owner}.{name}" if owner else name


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _fail(owner: str, name: str, allowed: str, value) -> typing.NoReturn:
    raise ConfigError(f"{_where(owner, name)} must be {allowed}, got {value!r}")


def number(owner: str, name: str, value, optional: bool = False) -> None:
    """A finite int or float (or None when ``optional``)."""
    if value is None and optional:
        return
    if not (_is_number(value) and math.isfinite(value)):
        _fail(owner, name, "a finite number" + (" or None" if optional else ""), value)


def positive(owner: str, name: str, value, optional: bool = False,
             allow_inf: bool = False) -> None:
    """A number > 0: finite, or also ``inf`` when ``allow_inf``."""
    if value is None and optional:
        return
    ok = _is_number(value) and value > 0 and (math.isfinite(value) or allow_inf)
    if not ok:
        _fail(owner, name, ("a number > 0 or inf" if allow_inf else "a finite number > 0")
              + (" or None" if optional else ""), value)


def non_negative(owner: str, name: str, value) -> None:
    """A finite number >= 0."""
    if not (_is_number(value) and math.isfinite(value) and value >= 0):
        _fail(owner, name, "a finite number >= 0", value)


def in_range(owner: str, name: str, value, lo: float, hi: float, lo_open: bool = False,
             hi_open: bool = False, shown: str | None = None, why: str = "") -> None:
    """A finite number in the interval; ``shown`` replaces the printed interval, ``why`` is
    appended to the message (e.g. the theorem the range comes from)."""
    ok = (_is_number(value) and math.isfinite(value)
          and (lo < value if lo_open else lo <= value)
          and (value < hi if hi_open else value <= hi))
    if not ok:
        interval = shown or f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
        _fail(owner, name, f"in {interval}" + (f" {why}" if why else ""), value)


def integer(owner: str, name: str, value, minimum: int = 0, maximum: int | None = None,
            optional: bool = False) -> None:
    """An int (not a bool, not a float with an integral value) in [minimum, maximum]."""
    if value is None and optional:
        return
    ok = (isinstance(value, int) and not isinstance(value, bool) and value >= minimum
          and (maximum is None or value <= maximum))
    if not ok:
        allowed = (f"an integer >= {minimum}" if maximum is None
                   else f"an integer in [{minimum}, {maximum}]")
        _fail(owner, name, allowed + (" or None" if optional else ""), value)


def choice(owner: str, name: str, value, options: Iterable) -> None:
    """One of ``options`` (compared with ``==``; the message lists them)."""
    options = tuple(options)
    if not any(value == o and type(value) is type(o) for o in options):
        _fail(owner, name, f"one of {', '.join(map(str, options))}", value)


def seed_list(name: str, seeds) -> tuple[int, ...]:
    """A non-empty sequence (list, tuple, range, 1-d array) of distinct integer seeds in
    [0, SEED_MAX], as a tuple of ints.

    Refuses a bare number (``seeds=5``: five seeds, or seed 5?), a string, a set (no order),
    and entries that are bools, floats or out of range, rather than coercing them.
    """
    if isinstance(seeds, (str, bytes, numbers.Number, set, frozenset, dict)) \
            or not hasattr(seeds, "__iter__"):
        raise ConfigError(f"{name} must be a list of distinct integer seeds in [0, {SEED_MAX}], "
                          f"got {seeds!r}")
    out = []
    for s in seeds:
        if isinstance(s, numbers.Integral) and not isinstance(s, bool):
            s = int(s)                  # numpy integers are integers; floats and bools are not
        integer("", name + " entries", s, 0, SEED_MAX)
        out.append(s)
    if not out or len(set(out)) != len(out):
        raise ConfigError(f"{name} must be distinct seeds, at least one, got {out!r}")
    return tuple(out)


def output_dir(name: str, path) -> None:
    """``path`` is a directory, or can be made one: it is not a file, and its nearest existing
    ancestor is a writable directory. Checked before any work, so a run never ends in
    ``NotADirectoryError`` after its hours are spent."""
    import os
    from pathlib import Path

    if not isinstance(path, (str, os.PathLike)) or not str(path) or "\0" in str(path):
        raise ConfigError(f"{name} must be a directory path, got {path!r}")
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{name} must be a directory, but {p} is a file")
    ancestor = next(a for a in (p, *p.absolute().parents) if a.exists())
    if not ancestor.is_dir():
        raise ConfigError(f"{name}: {p} cannot be a directory ({ancestor} is a file)")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(f"{name}: {p} cannot be created or written ({ancestor} is not "
                          f"writable)")


# -- options generated from dataclass fields --------------------------------------------------

def field_docs(cls) -> dict[str, str]:
    """``name -> text`` from the ``Attributes:`` section of ``cls``'s docstring: one entry per
    ``name: text`` line at the section's indentation, deeper-indented lines joined on, the
    section ending at the first line indented less."""
    docs: dict[str, str] = {}
    lines = (cls.__doc__ or "").splitlines()
    try:
        first = next(i for i, line in enumerate(lines) if line.strip() == "Attributes:")
    except StopIteration:
        return docs
    current, indent = None, None
    for line in lines[first + 1:]:
        if not line.strip():
            continue
        depth = len(line) - len(line.lstrip())
        match = re.match(r"\s*([A-Za-z_]\w*):\s*(.*)", line)
        if match and (indent is None or depth == indent):
            indent, current = depth, match.group(1)
            docs[current] = match.group(2).strip()
        elif current is not None and depth > indent:
            docs[current] += " " + line.strip()
        else:
            break
    return docs


def _base(kind):
    """``Optional[int]`` -> (int, True); ``float`` -> (float, False)."""
    args = typing.get_args(kind)
    optional = type(None) in args
    base = next((a for a in args if a is not type(None)), kind) if args else kind
    return typing.get_origin(base) or base, optional


def parse_value(raw: str, kind) -> object:
    """A command-line string as a field of type ``kind`` (a resolved annotation).

    ``none``/``paper`` is None for an optional field; ints, floats, bools and comma-separated
    tuples are converted. A string that does not parse is returned unchanged, so that the
    config's own check names the field and its range (one message for every way in).
    """
    base, optional = _base(kind)
    text = raw.strip()
    # A string field takes "paper" as itself (TrainConfig.preset = "paper"); only "none" is None.
    if optional and text.lower() in NONE_WORDS and (base is not str or text.lower() == "none"):
        return None
    if base is bool:
        return {"true": True, "1": True, "false": False, "0": False}.get(text.lower(), raw)
    if base is int or base is float:
        return _number_or_raw(text)
    if base is tuple:
        parts = [p.strip() for p in text.split(",")]
        return tuple(_number_or_raw(p) for p in parts) if all(parts) else raw
    return raw


def _number_or_raw(text: str):
    """``text`` as an int, else a float (even for an int field), else unchanged."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)  # "7.0" for an int field stays 7.0: refused by the check, not coerced
    except ValueError:
        return text


def add_options(parser, cls, skip: Iterable[str] = (), title: str | None = None,
                description: str | None = None) -> dict[str, object]:
    """One ``--field-name`` option per field of dataclass ``cls`` (fields that are dataclasses
    themselves and those in ``skip`` left out), grouped under ``title``; help is the field's
    docstring entry and its default. Absent options are absent from the namespace
    (``argparse.SUPPRESS``), so the config's own default applies. Returns ``dest -> type``."""
    docs, hints = field_docs(cls), typing.get_type_hints(cls)
    group = parser.add_argument_group(title or cls.__name__, description)
    kinds = {}
    for field in dataclasses.fields(cls):
        if field.name in skip or dataclasses.is_dataclass(field.default):
            continue
        kind = hints[field.name]
        base, optional = _base(kind)
        default = field.default
        shown = ("none" if default is None else ",".join(map(str, default))
                 if isinstance(default, tuple) else repr(default))
        metavar = {int: "INT", float: "X", str: "NAME", bool: "true|false",
                   tuple: "N[,N]"}.get(base, "VALUE") + ("|none" if optional else "")
        group.add_argument("--" + field.name.replace("_", "-"), dest=field.name,
                           default=argparse.SUPPRESS, metavar=metavar,
                           help=f"{docs.get(field.name, '')} (default: {shown})")
        kinds[field.name] = kind
    return kinds


def option_values(args: argparse.Namespace, kinds: dict[str, object]) -> dict[str, object]:
    """The options of ``add_options`` that were given, as their fields' types."""
    return {name: parse_value(getattr(args, name), kind)
            for name, kind in kinds.items() if hasattr(args, name)}


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Wraps option help without breaking words at hyphens (``eps-greedy`` stays whole)."""

    def _split_lines(self, text, width):
        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False)


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are a one-line ``UsageError``, not usage + exit.

    Subparsers of a ``Parser`` are ``Parser``s too (argparse's default ``parser_class``)."""

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")

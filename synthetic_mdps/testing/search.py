"""The Hypothesis search over one claim: ``search(claim, evaluate)`` draws points, targets the
ratio, and shrinks a confirmed violation to a minimal one (within a time budget)."""

from __future__ import annotations

import math
import time
from typing import Callable, NamedTuple

import hypothesis
from hypothesis import HealthCheck, Phase, Verbosity
from hypothesis import strategies as st

from ..core import InvalidMDPError
from ..errors import FamilyDefect
from .points import Finding

DEFAULT_EXAMPLES = 30


class SearchResult(NamedTuple):
    """What a search over one claim found.

    examples: examples evaluated until the first violation (all of them when none was
    found); seconds: wall time, shrinking included; worst: the checked Finding with the
    largest ratio; violation: the minimal confirmed violation (after shrinking), or None;
    error: why the search could not run, or "not checked, because ..." (one line), or None;
    shrinks: examples evaluated while shrinking; checked: examples that made a claim to test
    (up to the first violation); covers: ((kind of weight, examples), ...) of those;
    found_seconds: wall time until the first confirmed violation (None when none was found).
    """

    claim: str
    examples: int
    seconds: float
    worst: Finding | None
    violation: Finding | None
    error: str | None = None
    shrinks: int = 0
    checked: int = 0
    covers: tuple = ()
    found_seconds: float | None = None


class _Violation(Exception):
    pass


def search(claim: str, evaluate: Callable, *, max_examples: int = DEFAULT_EXAMPLES,
           seconds: float | None = None, seed: int = 0,
           shrink_seconds: float = 10.0) -> SearchResult:
    """Run Hypothesis on ``evaluate(data) -> Finding`` (it draws from ``data``).

    Budget: ``max_examples`` examples in one run, or, with ``seconds``, runs of 25 examples
    (seeds ``seed``, ``seed + 1``, ...) until that much time has passed. Shrinking a found
    violation stops after ``shrink_seconds`` (the smallest violation confirmed so far is the
    result). Hypothesis ``target``s the (scale-aware) ratio of each checked example. A
    ``FamilyDefect`` raised by ``evaluate`` (the family's own code is broken) ends the search
    and is raised again: it is bad input, not a verdict.
    """
    _check_budget(max_examples, seconds)
    state = dict(n=0, worst=None, violation=None, found=None, error=None, defect=None,
                 checked=0, covers={})
    start = time.perf_counter()

    def body(data):
        if state["defect"] is not None or (state["found"] is not None and
                                           time.perf_counter() - state["found"] > shrink_seconds):
            raise _Violation()                  # stop: keep what was confirmed
        try:
            finding = evaluate(data)
        except FamilyDefect as err:
            state["defect"] = err
            raise _Violation() from None
        state["n"] += 1
        if not finding.checked:
            if state["found"] is None:
                state["covers"].setdefault(finding.cover, 0)
            return
        if state["found"] is None:
            state["checked"] += 1
            state["covers"][finding.cover] = state["covers"].get(finding.cover, 0) + 1
        if state["worst"] is None or finding.ratio > state["worst"].ratio:
            state["worst"] = finding
        if math.isfinite(finding.ratio):
            hypothesis.target(float(finding.ratio))
        if finding.violated:
            state["violation"] = finding
            if state["found"] is None:
                state["found"], state["n_found"] = time.perf_counter(), state["n"]
            raise _Violation()

    def run(n: int, run_seed: int) -> None:
        test = hypothesis.given(st.data())(body)
        test = hypothesis.settings(
            max_examples=n, database=None, deadline=None, verbosity=Verbosity.quiet,
            phases=(Phase.explicit, Phase.generate, Phase.target, Phase.shrink),
            suppress_health_check=list(HealthCheck), report_multiple_bugs=False)(test)
        test = hypothesis.seed(run_seed)(test)
        try:
            test()
        except _Violation:
            pass
        except hypothesis.errors.Unsatisfiable:
            if state["n"] == 0:
                state["error"] = "every drawn instance was refused (its parameters conflict)"
        except Exception:  # noqa: BLE001 - Hypothesis may wrap our _Violation (flaky replay)
            if state["violation"] is None and state["defect"] is None:
                raise

    if seconds is None:
        run(max_examples, seed)
    else:
        k = 0
        while state["violation"] is None and state["defect"] is None \
                and time.perf_counter() - start < seconds:
            run(25, seed + k)
            k += 1
    if state["defect"] is not None:
        raise state["defect"]
    found = state.get("n_found")
    return SearchResult(claim, state["n"] if found is None else found,
                        time.perf_counter() - start, state["worst"], state["violation"],
                        state["error"], 0 if found is None else state["n"] - found,
                        state["checked"], tuple(state["covers"].items()),
                        None if found is None else state["found"] - start)


def _check_budget(max_examples, seconds) -> None:
    """A budget the search can spend: examples an integer >= 1, seconds a number > 0."""
    if seconds is None:
        if isinstance(max_examples, bool) or not isinstance(max_examples, int) \
                or max_examples < 1:
            raise InvalidMDPError(f"max_examples must be an integer >= 1, got {max_examples!r}")
    elif isinstance(seconds, bool) or not isinstance(seconds, (int, float)) \
            or not math.isfinite(seconds) or seconds <= 0:
        raise InvalidMDPError(f"seconds must be a finite number > 0, got {seconds!r}")


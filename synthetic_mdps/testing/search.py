"""The Hypothesis search over one claim: ``search(claim, evaluate)`` draws points, targets the
ratio, and shrinks a confirmed violation to a minimal one (within a time budget)."""

from __future__ import annotations

import math
import time
from typing import Callable, NamedTuple

import hypothesis
from hypothesis import HealthCheck, Phase, Verbosity
from hypothesis import strategies as st

from ..derived_map import FamilyDefect
from .points import Finding

DEFAULT_EXAMPLES = 30


class SearchResult(NamedTuple):
    """What a search over one claim found.

    examples: points evaluated until the first violation (all of them when none was found);
    seconds: wall time, shrinking included; worst: the Finding with the largest ratio;
    violation: the minimal confirmed violation (after shrinking), or None; error: why the
    search could not run (one line), or None; shrinks: points evaluated while shrinking.
    """

    claim: str
    examples: int
    seconds: float
    worst: Finding | None
    violation: Finding | None
    error: str | None = None
    shrinks: int = 0


class _Violation(Exception):
    pass


def search(claim: str, evaluate: Callable, *, max_examples: int = DEFAULT_EXAMPLES,
           seconds: float | None = None, seed: int = 0,
           shrink_seconds: float = 10.0) -> SearchResult:
    """Run Hypothesis on ``evaluate(data) -> Finding`` (it draws from ``data``).

    Budget: ``max_examples`` examples in one run, or, with ``seconds``, runs of 25 examples
    (seeds ``seed``, ``seed + 1``, ...) until that much time has passed. Shrinking a found
    violation stops after ``shrink_seconds`` (the smallest violation confirmed so far is the
    result).
    """
    state = dict(n=0, worst=None, violation=None, found=None, error=None)
    start = time.perf_counter()

    def body(data):
        if state["found"] is not None and time.perf_counter() - state["found"] > shrink_seconds:
            raise _Violation()                  # stop shrinking: keep what was confirmed
        try:
            finding = evaluate(data)
        except FamilyDefect as err:
            finding = Finding(True, math.inf, "making the instance", " ".join(str(err).split()))
        state["n"] += 1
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
            if state["violation"] is None:
                raise

    if seconds is None:
        run(max_examples, seed)
    else:
        k = 0
        while state["violation"] is None and time.perf_counter() - start < seconds:
            run(25, seed + k)
            k += 1
    found = state.get("n_found")
    return SearchResult(claim, state["n"] if found is None else found,
                        time.perf_counter() - start, state["worst"], state["violation"],
                        state["error"], 0 if found is None else state["n"] - found)


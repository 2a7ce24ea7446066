"""The errors of the MDP layer, below every module that raises them: ``InvalidMDPError`` (a
parameter or an instance breaks a stated property) and ``FamilyDefect`` (a user family's own code
is wrong), and ``call_family``, which turns anything a family's code raises into one of them."""

from __future__ import annotations


class InvalidMDPError(ValueError):
    """An MDP, or a parameter asked of a family, breaks a stated property.

    The message is one line that says which property failed and where.
    """


class FamilyDefect(InvalidMDPError):
    """A family's own code is wrong (bad shape, off the simplex, not differentiable, constants
    not finite numbers), as opposed to parameters it refuses: one line naming the family."""


def call_family(family: str, what: str, fn, *args):
    """``fn(*args)``, a function of the family named ``family``; anything it raises becomes one
    line naming the family and ``what`` (an ``InvalidMDPError`` where the family refuses the
    parameters, a ``FamilyDefect`` where its code fails)."""
    try:
        return fn(*args)
    except FamilyDefect:
        raise
    except InvalidMDPError as err:      # the family refuses these parameters: not a defect
        raise InvalidMDPError(f"family {family!r}: {what}: {err}") from None
    except Exception as err:  # noqa: BLE001 - user code: any failure is reported, not a traceback
        first = (str(err).strip().splitlines() or [""])[0]
        raise FamilyDefect(f"family {family!r}: {what} failed: "
                           f"{type(err).__name__}: {first}") from None

"""A value that must be one of a few choices: the one place that checks it and words the refusal.

    expected_one_of(value, choices, what="", shown=None) -> str   "<what>'x' (expected one of a, b, c)"
    check_choice(value, choices, where=None, what="", shown=None, optional=False) -> value
        InputError(where, that) for bad input (a session field, a CLI option, a wizard choice);
        without `where`, ValueError(that): a caller passed an argument the function does not take

what: the words before the value ("unknown trial kind ", "method "); shown: the value as the message
shows it (default repr(value)); choices: any iterable of strings (a dict: its keys), listed in order.
"""
from __future__ import annotations

from typing import Iterable

from handcal.core.errors import InputError


def expected_one_of(value, choices: Iterable[str], what: str = "", shown: str | None = None) -> str:
    """The refusal of `value` (not one of `choices`) in the words every check uses."""
    return f"{what}{repr(value) if shown is None else shown} (expected one of {', '.join(choices)})"


def check_choice(value, choices: Iterable[str], where=None, *, what: str = "", shown: str | None = None,
                 optional: bool = False):
    """`value` if it is one of `choices` (or None, with optional=True); else InputError(where, ...), or
    ValueError without `where` (`expected_one_of` words both)."""
    if (optional and value is None) or value in choices:
        return value
    problem = expected_one_of(value, choices, what, shown)
    if where is None:
        raise ValueError(problem)
    raise InputError(where, problem)

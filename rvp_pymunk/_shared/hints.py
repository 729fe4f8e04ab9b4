"""Hints for error messages."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["did_you_mean"]


def did_you_mean(word: object, choices: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the choice closest to ``word``, or ``""`` if none is close.

    Examples
    --------
    >>> did_you_mean("radus", ["radius", "center"])
    " (did you mean 'radius'?)"
    >>> did_you_mean("zzz", ["radius"])
    ''
    """
    near = difflib.get_close_matches(str(word), sorted(choices), n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""

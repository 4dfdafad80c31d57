"""Numbers written as text, in ASCII digits only: the one place funnelkit turns
text (an option, a ``seedN`` forest name, a field of ``results.csv``) into a
number.

Python's ``int`` and ``float`` read any Unicode decimal digit: ``int("١٢")``
(Arabic-Indic) and ``int("１２")`` (full-width) are 12, and ``int("1_2")`` is 12
too.  A seed, a density or a count that only reads as a number to Python is
refused here instead, so what a user sees is what funnelkit flies.
"""

from __future__ import annotations

import re

from funnelkit.core.errors import shown

# [0-9], not \d: \d matches every Unicode decimal digit.
_INTEGER = re.compile(r"-?[0-9]+")
_DECIMAL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: The words ``float`` reads and funnelkit writes (``repr`` of infinities).
_SPECIAL = frozenset({"inf", "-inf", "+inf", "nan"})


def parse_int(text: str) -> int:
    """The integer ``text`` writes in ASCII digits (an optional ``-``, no spaces,
    no ``_``); ValueError otherwise."""
    if not isinstance(text, str) or not _INTEGER.fullmatch(text):
        raise ValueError(f"expected an integer in ASCII digits, found {shown(text)}")
    return int(text)


def parse_float(text: str) -> float:
    """The number ``text`` writes in ASCII digits (``0.02``, ``-1.5e-3``; ``inf``,
    ``nan``), no spaces, no ``_``; ValueError otherwise."""
    if not isinstance(text, str) or not (
        _DECIMAL.fullmatch(text) or text.lower() in _SPECIAL
    ):
        raise ValueError(f"expected a number in ASCII digits, found {shown(text)}")
    return float(text)

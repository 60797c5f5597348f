"""Is a regenerated results page the committed one? Text equal, numbers equal to their last digit.

``avs claims --check`` regenerates a published page and compares it with the committed one. A
byte-for-byte comparison reports a page as stale on a machine whose floating point rounds one
printed digit the other way (another CPU, another BLAS), although nothing the page says has
changed. :func:`page_differences` compares the pages line by line: everything but the numbers
must be identical (every word, verdict, table cell and hash), and each number must have the
same digits after the point and differ by at most one unit of its last printed digit (``7.4``
against ``7.5`` passes, ``7.4`` against ``7.6`` or ``7.40`` does not). A number in e-notation
(``3.7e-05``) must have the same exponent, and its mantissa obeys the same rule. Numbers are the
tokens that stand alone (not inside a word or a hexadecimal hash).
"""

from __future__ import annotations

import re
from decimal import Decimal

#: a number standing alone: not part of a word, a hash or a longer number
NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]\d+)?(?![\w.]|\.\d)")


def _split(line: str) -> tuple[list[str], list[str]]:
    """(the text between the numbers, the numbers as printed)."""
    return NUMBER.split(line), NUMBER.findall(line)


def _close(a: str, b: str) -> bool:
    (a, _, exp_a), (b, _, exp_b) = a.partition("e"), b.partition("e")
    if exp_a != exp_b:
        return False
    decimals = len(a.partition(".")[2])
    if len(b.partition(".")[2]) != decimals:
        return False
    return abs(Decimal(a) - Decimal(b)) <= Decimal(1).scaleb(-decimals)


def page_differences(committed: str, fresh: str) -> list[str]:
    """Where ``fresh`` says something else than ``committed``: one line per difference
    (``line N: ...``), empty when the pages agree to their last printed digits."""
    old, new = committed.splitlines(), fresh.splitlines()
    out: list[str] = []
    if len(old) != len(new):
        out.append(f"{len(old)} lines committed, {len(new)} regenerated")
    for n, (a, b) in enumerate(zip(old, new), start=1):
        if a == b:
            continue
        (text_a, nums_a), (text_b, nums_b) = _split(a), _split(b)
        if text_a != text_b or len(nums_a) != len(nums_b):
            out.append(f"line {n}: {a!r} -> {b!r}")
            continue
        far = [(x, y) for x, y in zip(nums_a, nums_b) if not _close(x, y)]
        if far:
            out.append(f"line {n}: " + ", ".join(f"{x} -> {y}" for x, y in far))
    return out

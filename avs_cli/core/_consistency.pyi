"""Types of the compiled quick loss check (``_consistency.c``; see its header and ``recovery.py``)."""

from numpy.typing import NDArray

def surely(
    previous: NDArray, points: NDArray, held: NDArray, limit_px: float, guard_px: float, min_spread: float
) -> bool: ...

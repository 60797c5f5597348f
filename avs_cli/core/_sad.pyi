"""Types of the compiled tracker search (``_sad.c``; see its header and ``tracker.py``)."""

from collections.abc import Sequence

from numpy.typing import NDArray

def best(
    image: NDArray, cols: int, templates: NDArray, side: int, windows: Sequence[tuple[int, int, int, int] | None]
) -> list[tuple[int, int, int, int, int, int, int] | None]: ...

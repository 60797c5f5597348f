"""Types of the compiled tracker search and refinement (``_sad.c``; see its header and ``tracker.py``)."""

from collections.abc import Sequence

from numpy.typing import NDArray

def best(
    image: NDArray, cols: int, templates: NDArray, side: int, windows: Sequence[tuple[int, int, int, int] | None]
) -> list[tuple[int, int, int, int, int, int, int] | None]: ...
def track(
    image: NDArray,
    cols: int,
    templates: NDArray,
    side: int,
    positions: NDArray,
    offsets: NDArray,
    reach: int,
    subpixel: bool,
    lost_score: float,
    points: NDArray,
    scores: NDArray,
    lost: NDArray,
) -> None: ...

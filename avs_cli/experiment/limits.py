"""The bounds every scenario number must respect, in one place (the README lists them).

Each bound is either physical (a rotation beyond 180° is the same as a smaller one the other
way; a target beyond the camera's far plane is never rendered) or practical (a run that would
need more ticks, or a log larger on disk, than these limits is refused before it starts,
with the estimate). All numbers must also be finite: NaN and ±inf are refused everywhere.
"""

from __future__ import annotations

from typing import Final

#: longest run [s] (an hour of simulated time)
MAX_DURATION_S: Final = 3600.0
#: shortest and longest control (and camera) period [s]
MIN_PERIOD_S: Final = 0.001
MAX_PERIOD_S: Final = 1.0
#: most control ticks in one run (duration_s / period_s)
MAX_TICKS: Final = 1_000_000
#: largest estimated log on disk [bytes]: ticks x (one mono8 image + the rest of a tick)
MAX_LOG_BYTES: Final = 32 * 1024**3
#: bytes a tick adds to the log besides its image (joint state, step and truth records; a generous
#: allowance: the estimate is before compression, which shrinks the simulated images a lot)
LOG_BYTES_PER_TICK_EXTRA: Final = 4096

#: image side [px]
MIN_IMAGE_PX: Final = 32
MAX_IMAGE_PX: Final = 4096
#: largest template side and search half-width [px]; the template plus twice the search
#: half-width must also fit inside the image
MAX_TEMPLATE_PX: Final = 101
MAX_SEARCH_PX: Final = 100
#: most dark markers the tracker follows
MAX_MARKERS: Final = 64
#: largest pixel-noise standard deviation [grey levels]
MAX_NOISE_STD: Final = 255.0

#: largest translation of one target motion [m] and rotation [deg]
MAX_TRANSLATION_M: Final = 5.0
MAX_ROTATION_DEG: Final = 180.0
#: most target motions in one scenario
MAX_MOTIONS: Final = 100
#: farthest target [m] (the camera's far plane is at 10 m) and largest target length [m]
MAX_DISTANCE_M: Final = 8.0
MAX_LENGTH_M: Final = 5.0
#: largest camera offset from the flange [m]
MAX_CAMERA_OFFSET_M: Final = 1.0
#: largest |start angle| of a joint [deg]
MAX_JOINT_DEG: Final = 360.0

#: largest |entry| of every matrix, gain and estimator number (J_a0, J_x0, K_a, K_x, k_r,
#: rho, W0, rate limits, tolerances, ...)
MAX_ABS_ENTRY: Final = 1e9

#: seeds are unsigned 32-bit integers
MAX_SEED: Final = 2**32 - 1
#: latest log epoch [ns] (int64 stamps must not overflow over MAX_DURATION_S)
MAX_EPOCH_NS: Final = 2**63 - 1 - int(MAX_DURATION_S * 1e9) - 1
#: longest name and description [characters]
MAX_NAME_CHARS: Final = 100
MAX_DESCRIPTION_CHARS: Final = 10_000
#: deepest YAML nesting and most YAML values (after anchors are expanded) in one file
MAX_NESTING_DEPTH: Final = 16
MAX_YAML_VALUES: Final = 100_000


def estimated_log_bytes(n_ticks: int, width_px: int, height_px: int) -> int:
    """Bytes on disk of a log of ``n_ticks`` ticks at that image size, before compression."""
    return n_ticks * (width_px * height_px + LOG_BYTES_PER_TICK_EXTRA)


def human_bytes(n: float) -> str:
    """``17.6 TiB`` style."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"

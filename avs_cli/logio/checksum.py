"""CRC-32 (the zlib / MCAP polynomial) of what a reader verifies.

Reading the paper run's log verifies the CRCs of ~0.67 GB (every chunk's uncompressed
records, the images mostly; and the 8 MB data section). ``zlib.crc32`` does ~1.5 GB/s here,
Intel ISA-L's (the ``isal`` package, a dependency) ~8 GB/s: the same values, a test compares
them. Without ``isal`` importable, zlib's is used.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable

#: crc32(data, value=0) -> int, as ``zlib.crc32``
crc32: Callable[..., int]
try:
    from isal.isal_zlib import crc32
except ImportError:  # pragma: no cover - isal is a dependency; this keeps a broken install reading
    crc32 = zlib.crc32

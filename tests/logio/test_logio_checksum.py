"""The readers' CRC-32 is zlib's, value for value, whatever the buffer and the running value."""

from __future__ import annotations

import zlib

from hypothesis import given
from hypothesis import strategies as st

from avs_cli.logio.checksum import crc32


@given(st.binary(max_size=4096), st.binary(max_size=512), st.integers(0, 2**32 - 1))
def test_the_crc_is_zlibs_chained_and_on_memoryviews(data, prefix, start):
    assert crc32(data) == zlib.crc32(data)
    assert crc32(data, crc32(prefix, start)) == zlib.crc32(data, zlib.crc32(prefix, start))
    assert crc32(memoryview(data)) == zlib.crc32(data)


def test_a_large_buffer():
    data = bytes(range(256)) * 40_000  # 10 MB, past any small-buffer path
    assert crc32(data) == zlib.crc32(data)

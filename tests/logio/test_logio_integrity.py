"""Corrupted logs are never read silently: a chunk that fails its CRC (or does not decompress)
is skipped with a warning naming the ticks lost, refused where every tick is needed, and kept
out of ``recover``'s copy; recover never writes over, or into, its input."""

from __future__ import annotations

import hashlib
import os
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from logio_factories import METADATA, build_tick
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from avs_cli.errors import LogError, LogWarning, OutputError
from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.reader import read_ticks
from avs_cli.logio.recover import recover_log

TICKS = 48
SHAPE = (256, 256)  # 64 KiB noise images: ~15 ticks per 1 MiB chunk, 4 chunks
#: chunk record: opcode u8, length u64, then start u64, end u64, size u64, crc u32
_CRC_OFFSET = 1 + 8 + 8 + 8 + 8


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> tuple[Path, list]:
    rng = np.random.default_rng(8)
    ticks = [build_tick(k, rng, shape=SHAPE, noise_image=True) for k in range(TICKS)]
    path = tmp_path_factory.mktemp("integrity") / "run.mcap"
    with McapSink(path, METADATA) as sink:
        for tick in ticks:
            sink.write(tick)
    return path, ticks


def _chunks(path: Path) -> list:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 3
    return summary.chunk_indexes


def _damaged_copy(
    path: Path, chunk: int, *, zero_crc: bool = False, name: str = "bad.mcap", at: int | None = None
) -> Path:
    """A copy with one byte flipped in chunk ``chunk``'s compressed records (in the middle, or
    ``at`` bytes into the zstd frame)."""
    data = bytearray(path.read_bytes())
    index = _chunks(path)[chunk]
    start = index.chunk_start_offset
    frame = start + _CRC_OFFSET + 4 + 4 + len(b"zstd") + 8
    data[start + index.chunk_length // 2 if at is None else frame + at] ^= 0x40
    if zero_crc:  # a writer that sets no CRC: decompression and framing checks remain
        struct.pack_into("<I", data, start + _CRC_OFFSET, 0)
    out = path.with_name(name)
    out.write_bytes(bytes(data))
    return out


def _steps_in_chunk(path: Path, chunk: int) -> set[int]:
    """Servo step indices of the ticks with at least one message in chunk ``chunk``."""
    index = _chunks(path)[chunk]
    first_ns, period_ns = 1_700_000_000_000_000_000, None
    with open(path, "rb") as f:
        stamps = sorted({m.log_time for _, _, m in make_reader(f).iter_messages()})
    period_ns = stamps[2] - stamps[1]
    first_ns = stamps[0]
    return {
        (t - first_ns) // period_ns
        for t in stamps
        if index.message_start_time <= t <= index.message_end_time
    }


def test_a_chunk_failing_its_crc_is_skipped_with_a_warning_naming_the_ticks_lost(log) -> None:
    path, ticks = log
    bad = _damaged_copy(path, 1)
    with pytest.warns(LogWarning, match=r"chunk 1 \(ticks \d+–\d+\) failed its CRC; skipped") as caught:
        read = [t.servo.step for t in read_ticks(bad)]
    lost = _steps_in_chunk(path, 1)
    assert read == [k for k in range(TICKS) if k not in lost]
    first, last = (int(x) for x in str(caught[0].message).split("(ticks ")[1].split(")")[0].split("–"))
    assert set(range(first, last + 1)) == lost


def test_a_command_that_needs_every_tick_refuses_a_damaged_log(log) -> None:
    path, _ = log
    bad = _damaged_copy(path, 2)
    with pytest.raises(LogError, match="chunk 2 .*failed its CRC: this command needs every tick"):
        list(read_ticks(bad, complete=True))


def test_corrupt_compressed_data_without_a_crc_is_a_warning_not_a_zstd_traceback(log) -> None:
    path, _ = log
    # noise images are stored raw by zstd: the byte that breaks decompression is in the frame header
    bad = _damaged_copy(path, 1, zero_crc=True, name="nocrc.mcap", at=4)
    with pytest.warns(LogWarning, match=r"chunk 1 \(ticks .*skipped"):
        read = list(read_ticks(bad))
    assert 0 < len(read) < TICKS


def test_recover_keeps_a_damaged_chunk_out_and_writes_a_copy_with_valid_crcs(log, tmp_path) -> None:
    path, _ = log
    bad = _damaged_copy(path, 1, name="recover_in.mcap")
    before = _sha(bad)
    fixed = tmp_path / "fixed.mcap"
    recovered = recover_log(bad, fixed)
    assert [d.index for d in recovered.damaged] == [1]
    assert _sha(bad) == before
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)  # the copy itself is clean
        kept = [t.servo.step for t in read_ticks(fixed)]
    with pytest.warns(LogWarning):
        assert kept == [t.servo.step for t in read_ticks(bad)]
    assert recovered.ticks == len(kept)
    with open(fixed, "rb") as f:
        list(StreamReader(f, validate_crcs=True).records)


def test_recover_refuses_a_hard_link_of_its_input_and_leaves_it_whole(log, tmp_path) -> None:
    path, _ = log
    source = tmp_path / "t.mcap"
    source.write_bytes(path.read_bytes())
    before = _sha(source)
    os.link(source, tmp_path / "hard.mcap")
    with pytest.raises(OutputError, match="the same file"):
        recover_log(source, tmp_path / "hard.mcap")
    assert _sha(source) == before and _sha(tmp_path / "hard.mcap") == before


def test_recover_refuses_an_existing_output_and_a_folder_inside_an_input_bag(log, tmp_path) -> None:
    path, _ = log
    existing = tmp_path / "notes.mcap"
    existing.write_text("keep me")
    with pytest.raises(OutputError, match="exists"):
        recover_log(path, existing)
    assert existing.read_text() == "keep me"
    bag = tmp_path / "killed_bag"
    bag.mkdir()
    (bag / "killed_bag_0.mcap").write_bytes(path.read_bytes())
    with pytest.raises(OutputError, match="inside the input"):
        recover_log(bag, bag / "metadata.yaml")
    assert sorted(p.name for p in bag.iterdir()) == ["killed_bag_0.mcap"]


def test_recover_of_a_log_with_no_whole_tick_writes_nothing(log, tmp_path) -> None:
    path, _ = log
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:4096])
    with pytest.raises(LogError, match="no whole tick: nothing to recover"):
        recover_log(cut, tmp_path / "fixed.mcap")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.mcap"]


# -- every format: a damaged file is read, or refused in one line, never a traceback -----------

BAG_VARIANTS = {
    "mcap": ("mcap", "mcap", "run.mcap"),
    "rosbag2-mcap": ("rosbag2", "mcap", "run_rosbag2"),
    "rosbag2-sqlite3": ("rosbag2", "sqlite3", "run_rosbag2_sqlite3"),
    "rosbag1": ("rosbag1", "mcap", "run.bag"),
}
#: seeded corruptions per format: a run of flipped bytes at a random offset
CASES_PER_FORMAT = 12


@pytest.fixture(scope="module")
def every_format(tmp_path_factory) -> dict[str, Path]:
    from avs_cli.logio.sinks import open_sink

    rng = np.random.default_rng(21)
    ticks = [build_tick(k, rng, shape=(128, 128), noise_image=True) for k in range(40)]
    folder = tmp_path_factory.mktemp("formats")
    paths = {}
    for variant, (fmt, storage, name) in BAG_VARIANTS.items():
        paths[variant] = folder / name
        with open_sink(fmt, paths[variant], METADATA, storage) as sink:
            for tick in ticks:
                sink.write(tick)
    return paths


def _storage_file(path: Path) -> Path:
    if not path.is_dir():
        return path
    return max((p for p in path.iterdir() if p.suffix in (".mcap", ".db3")), key=lambda p: p.stat().st_size)


@pytest.mark.parametrize("variant", BAG_VARIANTS)
def test_a_corrupted_log_of_any_format_reads_or_is_refused_in_one_line(every_format, tmp_path, variant) -> None:
    import shutil

    source = every_format[variant]
    rng = np.random.default_rng(sum(map(ord, variant)))
    outcomes = {"read": 0, "refused": 0}
    for case in range(CASES_PER_FORMAT):
        copy = tmp_path / f"{case}_{source.name}"
        if source.is_dir():
            shutil.copytree(source, copy)
        else:
            shutil.copy(source, copy)
        target = _storage_file(copy)
        data = bytearray(target.read_bytes())
        start = int(rng.integers(64, len(data) - 64))
        for i in range(int(rng.integers(1, 16))):
            data[start + i] ^= int(rng.integers(1, 256))
        target.write_bytes(bytes(data))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", LogWarning)
                list(read_ticks(copy))
            outcomes["read"] += 1
        except LogError as error:
            assert "\n" not in str(error) and str(error), (case, start, str(error))
            outcomes["refused"] += 1
    assert sum(outcomes.values()) == CASES_PER_FORMAT


def test_a_ros2_mcap_bag_carries_chunk_crcs_and_a_flipped_byte_is_refused_in_one_line(tmp_path) -> None:
    from rosbags.highlevel import AnyReader

    from avs_cli.logio.sinks import open_sink

    rng = np.random.default_rng(4)
    bag = tmp_path / "bag"
    with open_sink("rosbag2", bag, METADATA, "mcap") as sink:
        for k in range(TICKS):
            sink.write(build_tick(k, rng, shape=SHAPE, noise_image=True))
    storage = next(bag.glob("*.mcap"))
    with open(storage, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    data = bytearray(storage.read_bytes())
    crcs = [struct.unpack_from("<I", data, c.chunk_start_offset + _CRC_OFFSET)[0] for c in chunks]
    assert len(crcs) >= 3 and all(crcs)  # rosbags alone writes 0 (no check) for every chunk
    with AnyReader([bag]) as reader:  # rosbags checks them and accepts the bag
        assert sum(1 for _ in reader.messages()) > TICKS
    with open(storage, "rb") as f:
        list(StreamReader(f, validate_crcs=True).records)
    data[chunks[1].chunk_start_offset + chunks[1].chunk_length // 2] ^= 0x10
    storage.write_bytes(bytes(data))
    with pytest.raises(LogError, match=r"the bag is corrupt: .*checksum mismatch") as caught:
        list(read_ticks(bag))
    assert "\n" not in str(caught.value)

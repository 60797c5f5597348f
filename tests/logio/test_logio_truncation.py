"""Logs cut short (a killed run, a full disk) and failed runs still read up to the cut."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from logio_factories import METADATA, SCENARIO_YAML, build_tick
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from test_logio_roundtrip import assert_same_tick

import avs_cli
from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.reader import (
    is_truncated,
    read_metadata,
    read_scenario_yaml,
    read_ticks,
    summarize,
)

TICKS = 24
SHAPE = (256, 256)  # 64 KiB images: a 1 MiB chunk holds ~15 ticks, so 24 ticks make 2 chunks


def complete_chunk_ticks(path: Path, cut: int) -> int:
    """Ticks whose last message (/truth/step) lies in a chunk wholly before byte ``cut``."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        truth_ids = {c.id for c in summary.channels.values() if c.topic == "/truth/step"}
        count = 0
        for index in summary.chunk_indexes:
            if index.chunk_start_offset + index.chunk_length > cut:
                break
            f.seek(index.chunk_start_offset + 1 + 8)
            records = breakup_chunk(Chunk.read(ReadDataStream(f)))
            count += sum(isinstance(r, Message) and r.channel_id in truth_ids for r in records)
    return count


def cut_copy(path: Path, cut: int) -> Path:
    out = path.with_name(f"cut_{cut}.mcap")
    out.write_bytes(path.read_bytes()[:cut])
    return out


@pytest.fixture(scope="module")
def full_log(tmp_path_factory):
    rng = np.random.default_rng(3)
    ticks = [build_tick(k, rng, shape=SHAPE, noise_image=True) for k in range(TICKS)]
    path = tmp_path_factory.mktemp("trunc") / "full.mcap"
    with McapSink(path, METADATA) as sink:
        for tick in ticks:
            sink.write(tick)
    return path, ticks


@pytest.mark.parametrize("fraction", [0.01, 0.2, 0.45, 0.6, 0.75, 0.9, 0.97, 0.999])
def test_a_log_cut_anywhere_yields_exactly_the_ticks_of_its_complete_chunks(
    full_log, fraction
) -> None:
    path, ticks = full_log
    cut = int(path.stat().st_size * fraction)
    cut_path = cut_copy(path, cut)
    read = list(read_ticks(cut_path))
    assert len(read) == complete_chunk_ticks(path, cut)
    for written, back in zip(ticks[: len(read)], read, strict=True):
        assert_same_tick(written, back)
    assert is_truncated(cut_path)


def test_a_cut_inside_the_closing_magic_still_counts_as_truncated(full_log) -> None:
    path, ticks = full_log
    cut_path = cut_copy(path, path.stat().st_size - 3)
    assert is_truncated(cut_path)
    assert len(list(read_ticks(cut_path))) == len(ticks)


def test_a_finished_log_is_not_truncated(full_log) -> None:
    path, _ = full_log
    assert not is_truncated(path)
    assert not summarize(path).truncated


def test_summarize_scans_a_truncated_log(full_log) -> None:
    path, _ = full_log
    cut = int(path.stat().st_size * 0.75)
    summary = summarize(cut_copy(path, cut))
    assert summary.truncated
    assert summary.count("/truth/step") == complete_chunk_ticks(path, cut)
    assert summary.count("/avs/scenario") == 1


def test_a_log_cut_before_its_first_chunk_still_has_metadata_and_scenario(full_log) -> None:
    path, _ = full_log
    cut_path = cut_copy(path, 4096)  # header + metadata (~200 bytes) made it, no whole chunk did
    assert list(read_ticks(cut_path)) == []
    assert read_metadata(cut_path) == METADATA
    assert read_scenario_yaml(cut_path) == SCENARIO_YAML


def test_an_exception_inside_the_with_block_leaves_a_finished_readable_log(
    tmp_path, make_tick
) -> None:
    path = tmp_path / "failed.mcap"
    ticks = [make_tick(k) for k in range(3)]
    with pytest.raises(RuntimeError, match="servo diverged"):
        with McapSink(path, METADATA) as sink:
            for tick in ticks:
                sink.write(tick)
            raise RuntimeError("servo diverged")
    assert not is_truncated(path)
    read = list(read_ticks(path))
    assert len(read) == 3
    for written, back in zip(ticks, read, strict=True):
        assert_same_tick(written, back)


_KILLED_WRITER = textwrap.dedent(
    """
    import os, signal, sys
    import numpy as np
    sys.path.insert(0, sys.argv[2])
    from logio_factories import METADATA, build_tick
    from avs_cli.logio.mcap_sink import McapSink
    rng = np.random.default_rng(5)
    with McapSink(sys.argv[1], METADATA) as sink:
        for k in range(int(sys.argv[3])):
            sink.write(build_tick(k, rng, shape=(512, 512), noise_image=True))
        os.kill(os.getpid(), signal.SIGKILL)
    """
)


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_a_sigkilled_run_loses_at_most_one_chunk_of_ticks(tmp_path) -> None:
    path = tmp_path / "killed.mcap"
    written = 40
    repo = Path(avs_cli.__file__).resolve().parents[1]
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(repo), os.environ.get("PYTHONPATH", "")]),
    }
    result = subprocess.run(
        [sys.executable, "-c", _KILLED_WRITER, str(path), str(Path(__file__).parent), str(written)],
        env=env,
        capture_output=True,
        check=False,
    )
    assert result.returncode == -signal.SIGKILL, result.stderr.decode()
    assert is_truncated(path)
    read = [t.servo.step for t in read_ticks(path)]
    ticks_per_chunk = 4  # 1 MiB chunks of 256 KiB images
    assert read == list(range(len(read)))
    assert len(read) >= written - ticks_per_chunk
    assert read_scenario_yaml(path) == SCENARIO_YAML

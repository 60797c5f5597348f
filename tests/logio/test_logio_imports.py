"""The import graph is the architecture: logio sees only core.records, errors and the shared
geometry of ours; and a re-run that reads a log loads no writer and no bag reader."""

from __future__ import annotations

import subprocess
import sys

ALLOWED = {"avs_cli", "avs_cli.core", "avs_cli.core.records", "avs_cli.errors", "avs_cli.geometry"}


def _modules_after(statement: str) -> list[str]:
    script = f"import sys; {statement}; print(*sys.modules)"
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout.split()


def test_logio_imports_nothing_of_ours_but_core_records_and_errors() -> None:
    # every submodule: the package itself imports its names lazily
    listing = _modules_after(
        "import importlib, pkgutil, avs_cli.logio as p; "
        "[importlib.import_module(f'{p.__name__}.{m.name}') for m in pkgutil.iter_modules(p.__path__)]"
    )
    assert "avs_cli.logio.bag_reader" in listing  # the walk reached the submodules
    ours = {m for m in listing if m.startswith("avs_cli") and not m.startswith("avs_cli.logio")}
    assert ours <= ALLOWED


def test_the_package_names_load_where_they_live() -> None:
    import avs_cli.logio as logio
    from avs_cli.logio.mcap_sink import McapSink
    from avs_cli.logio.reader import read_ticks

    assert logio.McapSink is McapSink and logio.read_ticks is read_ticks
    assert set(logio.__all__) == set(logio._HOMES)
    try:
        logio.no_such_name  # noqa: B018
    except AttributeError as error:
        assert "no_such_name" in str(error)
    else:
        raise AssertionError("an unknown name must raise AttributeError")


def test_a_rerun_loads_no_log_writer_and_no_bag_reader() -> None:
    # avs reprocess --no-log and avs compare --offline read an MCAP log's frames: the writers
    # (mcap's Writer, the bag sinks) and rosbags' bag readers (with their YAML) load only
    # when a log is written or a bag read
    listing = set(_modules_after("import avs_cli.experiment.reprocess, avs_cli.logio.frames"))
    heavy = {"mcap.writer", "avs_cli.logio.mcap_sink", "avs_cli.logio.sinks", "avs_cli.logio.bag_reader",
             "rosbags.rosbag1", "rosbags.rosbag2", "rosbags.highlevel", "ruamel.yaml"}
    assert not listing & heavy

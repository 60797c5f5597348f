"""Log I/O: each control tick as standard ROS 2 messages in an MCAP file, and back.

Write::

    with McapSink(path, {"scenario_yaml": yaml_text, "avs_version": __version__}) as sink:
        for tick in ticks:
            sink.write(tick)

Read: ``read_ticks(path)``, ``read_metadata(path)``, ``read_scenario_yaml(path)``,
``summarize(path)``, ``is_truncated(path)``. Topics and message types: :mod:`.convert`;
message definitions: :mod:`.msgs`. Imports nothing of ours but ``core.records`` and ``errors``.
"""

from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.reader import (
    LogSummary,
    TopicSummary,
    is_truncated,
    read_metadata,
    read_scenario_yaml,
    read_ticks,
    summarize,
)
from avs_cli.logio.records import JointState, Tick, TruthStep
from avs_cli.logio.sink import LogSink

__all__ = [
    "JointState",
    "LogSink",
    "LogSummary",
    "McapSink",
    "Tick",
    "TopicSummary",
    "TruthStep",
    "is_truncated",
    "read_metadata",
    "read_scenario_yaml",
    "read_ticks",
    "summarize",
]

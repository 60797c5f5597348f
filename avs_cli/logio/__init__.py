"""Log I/O: each control tick as standard ROS 2 messages in an MCAP file, and back.

Write::

    with McapSink(path, {"scenario_yaml": yaml_text, "avs_version": __version__}) as sink:
        for tick in ticks:
            sink.write(tick)

A sink also takes extra ServoStep topics (``sink.write_step("/reprocess/step", tick, step)``)
and messages copied byte for byte from a log of the same serialization
(``sink.write_recorded(recorded.messages)``).

Read: ``read_ticks(path)``, ``read_recorded_ticks(path)`` (ticks with their raw messages),
``read_steps(path, topic)``, ``read_metadata(path)``, ``read_scenario_yaml(path)``,
``summarize(path)``, ``is_truncated(path)``. Topics and message types: :mod:`.convert`;
message definitions: :mod:`.msgs`. Imports nothing of ours but ``core.records`` and ``errors``.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from avs_cli.logio.mcap_sink import McapSink
    from avs_cli.logio.reader import (
        LogSummary,
        RecordedTick,
        TopicSummary,
        is_truncated,
        read_metadata,
        read_recorded_ticks,
        read_scenario_yaml,
        read_steps,
        read_ticks,
        summarize,
    )
    from avs_cli.logio.records import JointState, Tick, TruthStep
    from avs_cli.logio.sink import LogSink

#: where each name of ``__all__`` lives: imported when first asked for, so that importing one
#: submodule (``avs_cli.logio.records``, say) does not load the writers and the bag readers
_HOMES = {
    "JointState": "records",
    "LogSink": "sink",
    "LogSummary": "reader",
    "McapSink": "mcap_sink",
    "RecordedTick": "reader",
    "Tick": "records",
    "TopicSummary": "reader",
    "TruthStep": "records",
    "is_truncated": "reader",
    "read_metadata": "reader",
    "read_recorded_ticks": "reader",
    "read_scenario_yaml": "reader",
    "read_steps": "reader",
    "read_ticks": "reader",
    "summarize": "reader",
}


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f"{__name__}.{home}"), name)


__all__ = [
    "JointState",
    "LogSink",
    "LogSummary",
    "McapSink",
    "RecordedTick",
    "Tick",
    "TopicSummary",
    "TruthStep",
    "is_truncated",
    "read_metadata",
    "read_recorded_ticks",
    "read_scenario_yaml",
    "read_steps",
    "read_ticks",
    "summarize",
]

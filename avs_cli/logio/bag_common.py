"""What the sinks share besides their lifecycle: checking the run's metadata and making room
for a new log (rosbags' writers refuse to overwrite).

rosbags' writers refuse to overwrite, while ``avs run`` into an existing output folder replaces
its ``log.mcap``; :func:`replace_previous_log` gives the bags the same behaviour, but only
removes what is recognisably a previous log (never a folder of other files).
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Final

from avs_cli.errors import LogError

#: Metadata key holding the fully resolved scenario YAML (the MCAP sink's key, too).
SCENARIO_YAML_KEY: Final = "scenario_yaml"
#: Name of the MCAP metadata record that holds the run's metadata (the scenario YAML, ...).
METADATA_NAME: Final = "avs"
#: The file that makes a directory a ROS 2 bag.
ROSBAG2_METADATA: Final = "metadata.yaml"
#: Files a ROS 2 bag directory written by rosbags holds.
_ROSBAG2_SUFFIXES: Final = frozenset({".yaml", ".mcap", ".db3", ".db3-journal", ".db3-wal", ".tmp"})


def checked_metadata(kind: str, metadata: Mapping[str, str]) -> dict[str, str]:
    """A copy of ``metadata``; LogError unless it maps str to str and holds the scenario YAML."""
    for key, value in metadata.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise LogError(f"{kind} metadata must map str to str; {key!r} maps to {value!r}")
    if SCENARIO_YAML_KEY not in metadata:
        raise LogError(f"{kind} metadata lacks {SCENARIO_YAML_KEY!r}: a log must carry its scenario")
    return dict(metadata)


def replace_previous_log(path: Path) -> None:
    """Remove a previous log at ``path`` (a file, or a bag directory of bag files only)."""
    if path.is_dir():
        entries = list(path.iterdir())
        if any(e.is_dir() or e.suffix not in _ROSBAG2_SUFFIXES for e in entries):
            raise LogError(f"{path} exists and is not a previous ROS 2 bag; not overwriting it")
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


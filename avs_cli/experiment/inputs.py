"""Input paths checked before anything opens them.

Opening a FIFO blocks until someone writes to it, and reading a device never ends, so every
command that reads a file first checks, with ``stat`` (which never blocks), that it is a
regular file (or, for a ROS 2 bag, a directory whose storage files are regular files).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from avs_cli.errors import AvsError, LogError, ScenarioError

#: in a ROS 2 bag directory, the files a reader opens
_BAG_MEMBER_SUFFIXES = (".mcap", ".db3", ".yaml")


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISDIR(mode):
        return "a directory"
    return "not a regular file"


def _stat(path: Path, what: str, missing: str, error: type[AvsError]) -> os.stat_result:
    try:
        return os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: {missing}") from None
    except NotADirectoryError:
        raise error(f"{path}: {missing} (a parent is not a directory)") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc.__class__.__name__})") from None


def regular_file(path: Path, what: str = "scenario", error: type[AvsError] = ScenarioError) -> Path:
    """``path`` if it is an existing regular file; otherwise one-line ``error`` saying what it is."""
    path = Path(path)
    mode = _stat(path, what, f"no such {what} file", error).st_mode
    if not stat.S_ISREG(mode):
        raise error(f"{path}: a {what} file must be a regular file; this is {_kind(mode)}")
    if not os.access(path, os.R_OK):
        raise error(f"{path}: cannot read the {what} (permission denied)")
    return path


def log_path(path: Path) -> Path:
    """A log: a regular file (.mcap, .bag) or a ROS 2 bag directory of regular files; LogError
    (one line) otherwise, before anything opens it."""
    path = Path(path)
    mode = _stat(path, "log", "no such log", LogError).st_mode
    if stat.S_ISDIR(mode):
        try:
            members = sorted(os.scandir(path), key=lambda e: e.name)
        except OSError as exc:
            raise LogError(f"{path}: cannot read the log ({exc.strerror or exc.__class__.__name__})") from None
        for entry in members:
            if entry.name.endswith(_BAG_MEMBER_SUFFIXES) and not entry.is_file():
                member_mode = entry.stat().st_mode
                raise LogError(f"{Path(entry.path)}: a log's files must be regular files; this is {_kind(member_mode)}")
        return path
    if not stat.S_ISREG(mode):
        raise LogError(f"{path}: a log must be a regular file or a ROS 2 bag directory; this is {_kind(mode)}")
    if not os.access(path, os.R_OK):
        raise LogError(f"{path}: cannot read the log (permission denied)")
    return path

"""``avs inspect``: what a log holds, from the log alone (any of the three formats).

Format, duration, topics with counts and rates, the embedded scenario's name and key
parameters, and how the run ended: complete (every tick the scenario asks for), ended early
(the run diverged or was interrupted: the log is finished but shorter), or truncated (an MCAP
without footer: the run was killed; read up to its last complete chunk).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import yaml

from avs_cli.errors import LogError
from avs_cli.logio.convert import TOPIC_SERVO_STEP, TOPICS
from avs_cli.logio.reader import LogSummary, read_scenario_yaml, summarize

_NS_PER_S = 1e9
#: The ``schema`` value of ``avs inspect --json``; bumped when a key changes meaning or goes.
JSON_SCHEMA: Final = "avs.inspect/1"

#: (label, path in the scenario mapping) of the parameters ``avs inspect`` shows.
KEY_PARAMETERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("law", ("controller", "law")),
    ("K_a", ("controller", "K_a")),
    ("K_x", ("controller", "K_x")),
    ("estimator", ("estimator", "kind")),
    ("null damping", ("controller", "null_damping")),
    ("rate limit", ("controller", "rate_limit")),
    ("period_s", ("period_s",)),
    ("duration_s", ("duration_s",)),
    ("seed", ("seed",)),
)


@dataclass(frozen=True)
class TopicReport:
    topic: str
    msgtype: str
    message_count: int
    #: mean message rate over the topic's log [Hz]; None for fewer than two messages
    rate_hz: float | None


@dataclass(frozen=True)
class LogReport:
    """What ``avs inspect`` prints. Times [s, simulated]."""

    path: Path
    format: str
    duration_s: float
    topics: tuple[TopicReport, ...]
    ticks: int
    scenario_name: str
    parameters: dict[str, Any]
    #: "complete", "ended early" or "truncated"
    ended: str
    ended_detail: str
    scenario_yaml: str


def _lookup(raw: Any, keys: tuple[str, ...]) -> Any:
    for key in keys:
        if not isinstance(raw, dict) or key not in raw:
            return None
        raw = raw[key]
    return raw


def _expected_ticks(raw: dict[str, Any]) -> int | None:
    try:
        return int(round(float(raw["duration_s"]) / float(raw["period_s"])))
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return None


def _ending(summary: LogSummary, ticks: int, expected: int | None) -> tuple[str, str]:
    if summary.truncated:
        return "truncated", (
            f"no footer or index (the run was killed); read up to its last complete chunk:"
            f" {ticks} ticks. Most other readers refuse such a file: `avs recover` writes a"
            " complete copy"
        )
    if expected is not None and ticks < expected:
        return "ended early", f"{ticks} of {expected} ticks (the run diverged or was interrupted)"
    of = f" of {expected}" if expected is not None else ""
    return "complete", f"{ticks}{of} ticks"


def inspect_log(path: str | Path) -> LogReport:
    """Report on the log at ``path``; LogError if it is no avs log."""
    path = Path(path)
    summary = summarize(path, verify=True)  # counts from the chunks, each one checked
    if summary.truncated and summary.message_count == 0:
        raise LogError(
            f"{path} is truncated before its first complete chunk: it holds no messages"
        )
    if not {t.topic for t in summary.topics} & set(TOPICS):
        raise LogError(f"{path} holds none of the avs topics ({', '.join(TOPICS)}): not an avs log")
    scenario_yaml = read_scenario_yaml(path)
    try:
        raw = yaml.safe_load(scenario_yaml)
    except yaml.YAMLError as error:
        raise LogError(f"{path}: the embedded scenario is not valid YAML: {error}") from error
    raw = raw if isinstance(raw, dict) else {}
    duration_s = (
        (summary.end_ns - summary.start_ns) / _NS_PER_S
        if summary.start_ns is not None and summary.end_ns is not None
        else 0.0
    )
    topics = tuple(
        TopicReport(
            t.topic,
            t.msgtype,
            t.message_count,
            (t.message_count - 1) / duration_s if t.message_count > 1 and duration_s > 0 else None,
        )
        for t in summary.topics
    )
    ticks = summary.count(TOPIC_SERVO_STEP)
    ended, detail = _ending(summary, ticks, _expected_ticks(raw))
    return LogReport(
        path=path,
        format=summary.format,
        duration_s=duration_s,
        topics=topics,
        ticks=ticks,
        scenario_name=str(raw.get("name", "")),
        parameters={label: _lookup(raw, keys) for label, keys in KEY_PARAMETERS},
        ended=ended,
        ended_detail=detail,
        scenario_yaml=scenario_yaml,
    )


def report_json(report: LogReport) -> dict[str, Any]:
    """``avs inspect --json``: the report as one JSON object (schema ``avs.inspect/1``).

    Keys (stable; new keys may be added, none removed or changed in meaning without a new
    schema value):

    - ``schema`` (str): ``"avs.inspect/1"``
    - ``path`` (str): the log as given; ``format`` (str): ``mcap``, ``rosbag2`` or ``rosbag1``
    - ``duration_s`` (float): last minus first message stamp [s, simulated time]
    - ``ticks`` (int): control ticks in the log (``/avs/step`` messages)
    - ``ended`` (str): ``complete``, ``ended early`` or ``truncated``; ``ended_detail`` (str)
    - ``scenario`` (object): ``name`` (str) and ``parameters`` (object: ``law``, ``K_a``,
      ``K_x``, ``estimator``, ``null damping``, ``rate limit``, ``period_s``, ``duration_s``,
      ``seed`` as the embedded scenario gives them, ``null`` if absent)
    - ``topics`` (array, log order): ``topic`` (str), ``type`` (str, e.g.
      ``sensor_msgs/msg/Image``), ``messages`` (int), ``rate_hz`` (float [Hz] or ``null``
      for fewer than two messages)
    """
    return {
        "schema": JSON_SCHEMA,
        "path": str(report.path),
        "format": report.format,
        "duration_s": report.duration_s,
        "ticks": report.ticks,
        "ended": report.ended,
        "ended_detail": report.ended_detail,
        "scenario": {"name": report.scenario_name, "parameters": report.parameters},
        "topics": [
            {"topic": t.topic, "type": t.msgtype, "messages": t.message_count, "rate_hz": t.rate_hz}
            for t in report.topics
        ],
    }

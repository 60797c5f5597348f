"""A run's time series in compact arrays, built tick by tick (live) or from a log (replay).

Metrics and figures read only this, so a live run and a log read back give the same summary.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avs_cli.core.step import NO_FRAME
from avs_cli.logio.records import Tick


@dataclass
class TraceBuilder:
    """Accumulates per-tick values; ``build()`` freezes them into a :class:`Trace`."""

    start_ns: int | None = None
    _rows: dict[str, list] = field(default_factory=lambda: {k: [] for k in Trace.FIELDS})
    #: per tick, the faults active (``/faults/active``'s ``active``; empty without faults)
    _faults: list[tuple[str, ...]] = field(default_factory=list)

    def add(self, tick: Tick, clipped_by_sim: bool = False) -> None:
        s = tick.servo
        if self.start_ns is None:
            self.start_ns = tick.stamp_ns
        r = self._rows
        r["t_s"].append((tick.stamp_ns - self.start_ns) * 1e-9)
        r["affine"].append(s.affine)
        r["point_error_px"].append(np.linalg.norm(s.points - s.points_desired, axis=1))
        r["command"].append(s.command)
        r["command_applied"].append(s.command_applied)
        r["clipped"].append(bool(np.any(s.command != s.command_applied)) or clipped_by_sim)
        r["lost"].append(np.asarray(s.tracker_lost, bool))
        r["scores"].append(s.tracker_scores)
        r["J_a_err"].append(float(np.linalg.norm(s.J_a_hat - tick.truth.J_a_true)))
        r["J_x_err"].append(float(np.linalg.norm(s.J_x_hat - tick.truth.J_x_true)))
        r["J_a_norm"].append(float(np.linalg.norm(s.J_a_hat)))
        r["J_x_norm"].append(float(np.linalg.norm(s.J_x_hat)))
        r["status"].append(np.asarray(s.tracker_status, np.uint8))
        r["stopped"].append(s.safe_stop_reason != "")
        r["stop_reason"].append(s.safe_stop_reason)
        r["no_frame"].append(s.skip_reason == NO_FRAME)
        self._faults.append(tuple(tick.faults.active) if tick.faults is not None else ())

    def build(self) -> Trace:
        arrays = {k: np.asarray(v) for k, v in self._rows.items()}
        return Trace(**arrays, faults=tuple(self._faults))

    def __len__(self) -> int:
        return len(self._rows["t_s"])


@dataclass(frozen=True, eq=False)
class Trace:
    """Per-tick arrays, K ticks: t_s (K,) [s since the first tick], affine (K, 4),
    point_error_px (K, P), command / command_applied (K, n), clipped (K,), lost (K, P),
    scores (K, P), J_a_err / J_x_err (K,) Frobenius ‖Ĵ - J‖, J_a_norm / J_x_norm (K,)."""

    FIELDS = (
        "t_s", "affine", "point_error_px", "command", "command_applied", "clipped", "lost",
        "scores", "J_a_err", "J_x_err", "J_a_norm", "J_x_norm", "status", "stopped", "stop_reason",
        "no_frame",
    )

    t_s: np.ndarray
    affine: np.ndarray
    point_error_px: np.ndarray
    command: np.ndarray
    command_applied: np.ndarray
    clipped: np.ndarray
    lost: np.ndarray
    scores: np.ndarray
    J_a_err: np.ndarray
    J_x_err: np.ndarray
    J_a_norm: np.ndarray
    J_x_norm: np.ndarray
    #: (K, P) uint8 tracker status codes (avs_cli.core.recovery.TRACK_*; (K, 0) if not logged)
    status: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.uint8))
    #: (K,) the monitor had stopped the arm; (K,) its reason ("" while running)
    stopped: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    stop_reason: np.ndarray = field(default_factory=lambda: np.zeros(0, str))
    #: (K,) no image reached the servo (a skipped frame: no command, no update)
    no_frame: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    #: per tick, the faults active there (empty tuples without faults)
    faults: tuple[tuple[str, ...], ...] = ()

    @property
    def affine_error(self) -> np.ndarray:
        """(K, 4) x_a - x_ad."""
        return self.affine - np.array([0.0, 0.0, 1.0, 0.0])


def trace_from_log(path: str | Path) -> Trace:
    """The trace of a log read back (any format the reader opens; a truncated log up to its
    last complete chunk). It equals the live run's trace tick for tick except ``clipped``,
    which here counts only the servo's own command limit (the simulation's joint-limit
    clipping is not in the log)."""
    from avs_cli.logio.reader import read_ticks

    builder = TraceBuilder()
    for tick in read_ticks(path):
        builder.add(tick)
    return builder.build()

"""The divergence monitor: when the loop cannot be trusted, hold, and when it is lost, stop.

The paper's loop has no such guard: a template lost for good freezes x(k) and x_a(k), and the
frozen error e_a = x_ad - x_a keeps commanding the same increment, tick after tick, into the
joint limits. The monitor looks only at what the servo itself has (its points, its commands,
its Ĵ), never at the truth, and:

- **holds** (u = 0 at this tick, the estimator skips) while fewer than three points are held
  or the affine fit is degenerate: eqs. (9)-(14) have nothing trustworthy to act on;
- **stops** (u = 0 at this and every later tick) on the first of, each switchable off:

  ``no_points``: the hold has lasted ``no_points_ticks`` ticks;
  ``error_growth``: the RMS point error ‖x_d - x‖/√P of the held points exceeds both
  ``error_floor_px`` and ``error_growth`` times its smallest value over the last
  ``error_window_ticks`` ticks;
  ``clipped_streak``: the command limit cut u(k) at ``clipped_streak_ticks`` ticks in a row;
  ``command_limit``: some |u_j(k)| of the command to be sent (after the rate limit, so a
  limited loop never trips it) exceeds ``max_command`` [joint unit per tick], an increment no
  motor follows (the stop comes before it is sent: u(k) = 0);
  ``ill_conditioned``: the condition number of Ĵ_a (the task Jacobian of eq. (13)/(14))
  exceeds ``max_condition``;
  ``non_finite``: u(k) or Ĵ holds NaN or ±inf (always checked when the monitor is on).

The reason is a fixed word (``STOP_REASONS``) that the log and summary.json carry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from avs_cli.core.linalg import condition

STOP_REASONS = ("no_points", "error_growth", "clipped_streak", "command_limit", "ill_conditioned", "non_finite")


@dataclass(frozen=True)
class MonitorConfig:
    """Thresholds of the monitor (0 switches a criterion off; ``enabled`` False: the paper's
    plain loop, no hold and no stop)."""

    enabled: bool = False
    no_points_ticks: int = 30
    error_growth: float = 0.0
    error_window_ticks: int = 60
    error_floor_px: float = 40.0
    clipped_streak_ticks: int = 0
    max_command: float = 0.0
    max_condition: float = 0.0


@dataclass(frozen=True, eq=False)
class MonitorState:
    """Streak counters, the recent point errors [px] and, once stopped, the reason."""

    blind_ticks: int = 0
    clipped_ticks: int = 0
    errors_px: tuple[float, ...] = ()
    stop_reason: str = ""
    #: the tick index k at which the stop happened (-1 while running)
    stop_step: int = -1

    @property
    def stopped(self) -> bool:
        return self.stop_reason != ""


@dataclass(frozen=True, eq=False)
class Verdict:
    """What the monitor decided at one tick: ``hold`` (u = 0 now) and the new state."""

    state: MonitorState
    hold: bool
    reason: str = field(default="")


def before_control(state: MonitorState, config: MonitorConfig, step: int, trusted: bool,
                   point_error_rms_px: float) -> Verdict:
    """The checks that need no command: the blind streak and the error growth."""
    if not config.enabled:
        return Verdict(state, False)
    if state.stopped:
        return Verdict(state, True, state.stop_reason)
    blind = 0 if trusted else state.blind_ticks + 1
    errors = state.errors_px
    reason = ""
    if not trusted:
        if config.no_points_ticks > 0 and blind >= config.no_points_ticks:
            reason = "no_points"
    elif config.error_growth > 0.0:
        window = errors[-config.error_window_ticks:] if config.error_window_ticks > 0 else ()
        if (window and point_error_rms_px > config.error_floor_px
                and point_error_rms_px > config.error_growth * min(window)):
            reason = "error_growth"
        errors = (window + (point_error_rms_px,))[-config.error_window_ticks:]
    new = MonitorState(blind, state.clipped_ticks, errors, reason, step if reason else -1)
    return Verdict(new, (not trusted) or bool(reason), reason)


def after_control(state: MonitorState, config: MonitorConfig, step: int, u: np.ndarray,
                  clipped: bool, J_hats: tuple[np.ndarray, ...]) -> Verdict:
    """The checks on the command and the estimate of this tick."""
    if not config.enabled:
        return Verdict(state, False)
    if state.stopped:
        return Verdict(state, True, state.stop_reason)
    clipped_ticks = state.clipped_ticks + 1 if clipped else 0
    reason = ""
    peak = float(abs(u).max()) if u.size else 0.0  # NaN where any is NaN, inf where any is inf
    # a finite sum: every entry finite (NaN and ±inf make it NaN or ±inf); else look entry by entry
    if not (math.isfinite(peak) and all([math.isfinite(J.sum()) or bool(np.isfinite(J).all()) for J in J_hats])):
        reason = "non_finite"
    elif config.clipped_streak_ticks > 0 and clipped_ticks >= config.clipped_streak_ticks:
        reason = "clipped_streak"
    elif config.max_command > 0.0 and peak > config.max_command:
        reason = "command_limit"
    elif config.max_condition > 0.0 and condition(J_hats[0]) > config.max_condition:
        reason = "ill_conditioned"
    new = MonitorState(state.blind_ticks, clipped_ticks, state.errors_px, reason, step if reason else -1)
    return Verdict(new, bool(reason), reason)

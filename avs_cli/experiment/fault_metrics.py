"""summary.json's fault sections: what was injected, when it was detected, recovered, or stopped.

Sections (each rule written here, so a reader of summary.json need not open this file):

- ``safe_stop``: ``{stopped, t_s, reason}``: when the divergence monitor stopped the arm and
  why (``reason`` "none" while it never did);
- ``recovery``: ticks with a template lost by its score, lost by a jump, re-acquisitions
  (held again after a loss), ticks whose command was held at zero, non-finite commands;
- ``faults``: per injected fault its window, ``detection_ticks`` (from its start to the first
  tick with a lost template, within the window or ``DETECTION_GRACE_S`` after it; null:
  never), ``reacquire_ticks`` (from its end to the first tick with every template held;
  null: never), ``back_s`` (from its end until the view is within the tolerances and stays
  so for ``SETTLE_WINDOW_S`` or to the run's end; null: never), ``peak_point_error_px``
  (from its start to ``back_s`` or the run's end); and over all faults the largest of each;
- ``robustness.verdict``: ``failed`` (diverged, a non-finite command, or the view not back
  over the last ``SETTLE_WINDOW_S`` without a safe stop), ``stopped`` (a safe stop),
  ``recovered`` (a template was lost, and the view is back at the end), ``tracked`` (no
  template lost, the view back at the end).
"""

from __future__ import annotations

import numpy as np

from avs_cli.core.recovery import TRACK_LOST_JUMP, TRACK_LOST_SCORE, TRACK_REACQUIRED
from avs_cli.experiment.metrics import SETTLE_WINDOW_S, _tolerances, _within
from avs_cli.experiment.scenario import Scenario
from avs_cli.experiment.trace import Trace

DETECTION_GRACE_S = 1.0
VERDICTS = ("tracked", "recovered", "stopped", "failed")



def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def _back_from(within: np.ndarray, start: int, settle: int) -> int | None:
    """First tick i >= start from which ``within`` holds for ``settle`` ticks (None when no
    such run of ticks begins before the end: a view within the tolerances for less than the
    settle window when the run ends is not back, as ``back_at_end`` says too)."""
    i = start
    for b in np.flatnonzero(~within[start:]) + start:
        if b - i >= settle:
            return i
        i = int(b) + 1
    return i if within.size - i >= settle else None


def fault_summary(trace: Trace, scenario: Scenario, outcome: str) -> dict:
    """The sections of the module docstring, for one run."""
    t = trace.t_s
    period = scenario.period_s
    settle = max(1, int(round(SETTLE_WINDOW_S / period)))
    within = _within(trace, _tolerances(scenario), scenario.tolerances.points_px)
    lost = trace.lost.any(axis=1) if trace.lost.size else np.zeros(t.size, bool)
    status = trace.status if trace.status.size else np.zeros((t.size, 0), np.uint8)
    stopped = trace.stopped if trace.stopped.size else np.zeros(t.size, bool)
    no_frame = trace.no_frame if trace.no_frame.size else np.zeros(t.size, bool)
    held_all = ~lost
    first_stop = _first(stopped)
    safe_stop = {
        "stopped": first_stop is not None,
        "t_s": None if first_stop is None else float(t[first_stop]),
        "reason": "none" if first_stop is None else str(trace.stop_reason[first_stop]),
    }
    finite = np.all(np.isfinite(trace.command), axis=1) & np.all(np.isfinite(trace.command_applied), axis=1)
    zero = ~np.any(trace.command_applied != 0.0, axis=1)
    recovery = {
        "lost_score_ticks": int(np.any(status == TRACK_LOST_SCORE, axis=1).sum()),
        "lost_jump_ticks": int(np.any(status == TRACK_LOST_JUMP, axis=1).sum()),
        "reacquisitions": int((status == TRACK_REACQUIRED).sum()),
        # a skipped frame's zero command is the camera's doing, not a hold of the monitor's
        "hold_ticks": int((zero & ~stopped & lost & ~no_frame).sum()) if scenario.recovery.monitor.enabled else 0,
        "no_frame_ticks": int(no_frame.sum()),
        "nonfinite_commands": int((~finite).sum()),
    }
    items = []
    for i, f in enumerate(scenario.faults):
        start_s, end_s = f.window(scenario.duration_s)
        start = int(np.searchsorted(t, start_s - 1e-9))
        end = int(np.searchsorted(t, end_s - 1e-9))
        grace = int(np.searchsorted(t, end_s + DETECTION_GRACE_S - 1e-9))
        det = _first(lost[start:grace])
        reacq = _first(held_all[end:]) if end < t.size else None
        back = _back_from(within, end, settle) if end < t.size else None
        stop_at = back if back is not None else t.size
        peak = trace.point_error_px[start:max(stop_at, start + 1)]
        items.append({
            "index": i,
            "kind": f.kind,
            "start_s": start_s,
            "end_s": end_s,
            "detection_ticks": det,
            "reacquire_ticks": None if reacq is None else int(reacq),
            "back_s": None if back is None else float(max(0.0, t[back] - end_s)),
            "peak_point_error_px": float(peak.max()) if peak.size else 0.0,
        })

    def largest(key):
        vals = [it[key] for it in items]
        if not vals:
            return 0
        return None if any(v is None for v in vals) else max(vals)

    lost_in_windows = [it for it in items if it["detection_ticks"] is not None]
    faults = {
        "count": len(items),
        "detected": bool(lost_in_windows),
        "max_detection_ticks": max((it["detection_ticks"] for it in lost_in_windows), default=None),
        "max_reacquire_ticks": largest("reacquire_ticks"),
        "max_back_s": largest("back_s"),
        "peak_point_error_px": max((it["peak_point_error_px"] for it in items), default=0.0),
        "items": items,
    }
    back_at_end = bool(t.size >= settle and np.all(within[-settle:]))
    if outcome != "completed" or recovery["nonfinite_commands"]:
        verdict = "failed"
    elif safe_stop["stopped"]:
        verdict = "stopped"
    elif not back_at_end:
        verdict = "failed"
    elif lost.any():
        verdict = "recovered"
    else:
        verdict = "tracked"
    return {
        "safe_stop": safe_stop,
        "recovery": recovery,
        "faults": faults,
        "robustness": {
            "verdict": verdict,
            "back_at_end": back_at_end,
            "peak_point_error_px": float(trace.point_error_px.max()) if trace.point_error_px.size else 0.0,
        },
        "fault_rules": __doc__.split("Sections (", 1)[1].strip() if __doc__ else "",
    }

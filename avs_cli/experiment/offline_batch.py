"""K parameter sets re-run over one log as stacked arrays (``reprocess_many``'s inner loop).

Sets are grouped by what makes their steps differ in *structure*: the tracker and feature
parameters, the control law, the estimator kinds, the dimensions, the desired points and the
recovery/monitor settings. Within a group the tracked points, x(k), x_a(k) (eqs. (9)-(12)) and
the estimator's skip decision are the same for every set, so one set of the group, the
*probe*, runs the real :func:`~avs_cli.core.step.servo_update` (which gives those shared
fields, exactly as a single re-run would), and eq. (4), the control law and the limit run for
all of the group's sets at once (:mod:`avs_cli.core.batch`).

A group falls back to one :func:`servo_update` per set (the single re-run's own path) when
it has one set, when its sets hold or stop the arm (the divergence monitor) or fit masked
features (their commands then depend on per-set state the stacked form does not carry),
and from the tick on where a stacked call fails numerically (an SVD that does not
converge): from there each set runs alone and fails alone, as in a single re-run.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from avs_cli.core import batch
from avs_cli.core.estimator import EstimatorConfig, EstimatorState
from avs_cli.core.features import AFFINE_DESIRED
from avs_cli.core.records import ServoStep
from avs_cli.core.step import ServoParams, ServoState, Tracked, servo_update

#: what a set's numerical failure may raise (as in a single re-run)
NUMERICAL_ERRORS = (np.linalg.LinAlgError, FloatingPointError, ValueError)


def _describe(value: object) -> str:
    if isinstance(value, np.ndarray):
        return f"{value.dtype}{value.shape}:{value.tobytes().hex()}"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return json.dumps({f.name: _describe(getattr(value, f.name)) for f in dataclasses.fields(value)},
                          sort_keys=True)
    return repr(value)


def structure_key(params: ServoParams) -> str:
    """The parameters that must agree for sets to share one stacked re-run: everything except
    the gains, ρ, W0, the skip threshold, rcond, the damping and the limit."""
    c, ea, ex = params.controller, params.estimator_a, params.estimator_x
    parts = {
        "law": c.law,
        "kinds": (ea.kind, ex.kind),
        "shapes": (params.J_a0.shape, params.J_x0.shape),
        "features": _describe(params.features),
        "tracker": _describe(params.tracker),
        "initial_points": _describe(params.initial_points),
        "points_desired": _describe(params.points_desired),
        "others": {f.name: _describe(getattr(params, f.name)) for f in dataclasses.fields(params)
                   if f.name not in ("J_a0", "J_x0", "controller", "estimator_a", "estimator_x", "features",
                                     "tracker", "initial_points", "points_desired", "joint_unit")},
    }
    return json.dumps(parts, sort_keys=True, default=str)


#: ServoStep fields that are the same for every set of a group (the probe's), and the fields
#: the stacked form computes per set; a record with any other field is not stacked (the
#: stacked form would not know how to fill it), so a new per-set field cannot go wrong silently.
SHARED_FIELDS = frozenset({
    "step", "points", "points_desired", "affine", "affine_desired", "affine_valid", "tracker_scores",
    "tracker_lost", "estimator_skipped", "tracker_status", "points_used", "skip_reason", "shear", "aspect",
})
PER_SET_FIELDS = frozenset({"J_a_hat", "J_x_hat", "command", "command_applied", "safe_stop_reason", "null_share"})
#: controller parameters the stacked form handles; any other must be at its default
STACKED_CONTROLLER = frozenset({"law", "K_a", "K_x", "k_r", "rcond", "null_damping", "rate_limit", "limit_mode"})
STACKED_LAWS = ("eq5", "eq13", "eq14")
#: the monitor's stop reasons decided before the command (the same for every set of a group)
_BEFORE_CONTROL_STOPS = ("no_points", "error_growth")


def stackable(params: ServoParams) -> bool:
    """Whether the stacked form reproduces this set's steps: a law it knows, no controller
    option it does not know, and a step record whose every field it can fill."""
    record_fields = {f.name for f in dataclasses.fields(ServoStep)}
    if not record_fields <= SHARED_FIELDS | PER_SET_FIELDS:
        return False
    c = params.controller
    if c.law not in STACKED_LAWS:
        return False
    if getattr(params.features, "lambda_scale", 1.0) != 1.0:  # units.lambda: percent (single path)
        return False
    default = type(c)()
    return all(_describe(getattr(c, f.name)) == _describe(getattr(default, f.name))
               for f in dataclasses.fields(c) if f.name not in STACKED_CONTROLLER)


def _rows(config: EstimatorConfig, rows: int) -> np.ndarray:
    return np.array(np.broadcast_to(np.asarray(config.rho, float), (rows,)))


@dataclass
class Segment:
    """Ticks a group ran stacked: per tick the probe's record and the (K, ...) results of the
    group's sets (column ``col`` of each array belongs to the group's ``col``-th set)."""

    records: list[ServoStep] = field(default_factory=list)
    J_a: list[np.ndarray] = field(default_factory=list)
    J_x: list[np.ndarray] = field(default_factory=list)
    command: list[np.ndarray] = field(default_factory=list)
    applied: list[np.ndarray] = field(default_factory=list)
    u_null: list[np.ndarray] = field(default_factory=list)


@dataclass
class Stacked:
    """A set's ticks ``start`` to ``end`` (exclusive) of a segment, in column ``col``."""

    segment: Segment
    col: int
    start: int
    end: int | None = None

    def __len__(self) -> int:
        return (len(self.segment.records) if self.end is None else self.end) - self.start


def _record(seg: Segment, t: int, col: int) -> ServoStep:
    changes: dict[str, Any] = {
        "J_a_hat": seg.J_a[t][col], "J_x_hat": seg.J_x[t][col],
        "command": seg.command[t][col], "command_applied": seg.applied[t][col],
    }
    rec = seg.records[t]
    if hasattr(rec, "safe_stop_reason"):
        changes["safe_stop_reason"] = rec.safe_stop_reason  # shared while the set is stacked
    if hasattr(rec, "null_share"):  # ‖u_null‖ / ‖u‖ as core.controller.null_share, when built
        u = seg.command[t][col]
        norm = float(np.linalg.norm(u))
        changes["null_share"] = float(np.linalg.norm(seg.u_null[t][col])) / norm if norm > 0.0 else 0.0
    return dataclasses.replace(rec, **changes)


@dataclass
class History:
    """One set's steps: stacked stretches and single steps, in tick order."""

    parts: list[Stacked | list[ServoStep]] = field(default_factory=list)

    def single(self) -> list[ServoStep]:
        if not self.parts or not isinstance(self.parts[-1], list):
            self.parts.append([])
        return self.parts[-1]  # type: ignore[return-value]

    def __len__(self) -> int:
        return sum(len(p) for p in self.parts)

    def steps(self) -> tuple[ServoStep, ...]:
        out: list[ServoStep] = []
        for part in self.parts:
            if isinstance(part, list):
                out.extend(part)
            else:
                out.extend(_record(part.segment, t, part.col) for t in range(part.start, part.start + len(part)))
        return tuple(out)

    def commands(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(T, n) u(k) and u_applied(k), without building the step records."""
        us: list[np.ndarray] = [np.zeros((0, n))]
        applied: list[np.ndarray] = [np.zeros((0, n))]
        for part in self.parts:
            if isinstance(part, list):
                if part:
                    us.append(np.asarray([s.command for s in part], float))
                    applied.append(np.asarray([s.command_applied for s in part], float))
            elif len(part):
                sl = slice(part.start, part.start + len(part))
                us.append(np.asarray(part.segment.command[sl])[:, part.col])
                applied.append(np.asarray(part.segment.applied[sl])[:, part.col])
        return np.concatenate(us), np.concatenate(applied)


class StackedGroup:
    """The sets ``members`` of one group, their Ĵ, W, gains and limits as (K, ...) arrays.

    Sets leave the group (:attr:`left`: set index → its ServoState to go on alone) when the
    monitor stops them; the group ends when none is left."""

    def __init__(self, members: list[int], params: Sequence[ServoParams], states: Sequence[ServoState],
                 histories: Sequence[History]) -> None:
        self.members = list(members)
        self.params = [params[i] for i in members]
        first = self.params[0]
        self.first = first
        m, n = first.J_x0.shape
        self.n = n
        self.probe: ServoState = states[members[0]]
        self.J_a = np.stack([states[i].est_a.J_hat for i in members])
        self.W_a = np.stack([states[i].est_a.W for i in members])
        self.J_x = np.stack([states[i].est_x.J_hat for i in members])
        self.W_x = np.stack([states[i].est_x.W for i in members])
        self.rho_a = np.stack([_rows(p.estimator_a, 4) for p in self.params])
        self.rho_x = np.stack([_rows(p.estimator_x, m) for p in self.params])
        self.rls_a = first.estimator_a.kind == "rls"
        self.rls_x = first.estimator_x.kind == "rls"
        self.min_norm_a = np.array([p.estimator_a.min_command_norm for p in self.params])
        self.min_norm_x = np.array([p.estimator_x.min_command_norm for p in self.params])
        ctl = [p.controller for p in self.params]
        self.law = first.controller.law
        self.K_a = np.stack([np.asarray(c.K_a, float) for c in ctl])
        self.K_x = np.stack([np.asarray(c.K_x, float) if c.K_x is not None else np.zeros((m, m)) for c in ctl])
        self.k_r = np.stack([np.asarray(c.k_r, float) if c.k_r is not None else np.zeros(n) for c in ctl])
        self.rcond = np.array([c.rcond for c in ctl])
        self.mu = np.array([c.null_damping for c in ctl])
        self.rate = np.array([c.rate_limit for c in ctl])
        self.clip = np.array([c.limit_mode == "clip" for c in ctl])
        self.monitor: Any = getattr(first, "monitor", None)
        self.monitoring = bool(getattr(self.monitor, "enabled", False))
        self.masked = bool(getattr(getattr(first, "recovery", None), "masked_features", False))
        self.clipped_ticks = np.array([getattr(states[i].monitor, "clipped_ticks", 0) if self.monitoring else 0
                                       for i in members])
        self.u_prev: np.ndarray | None = None
        self.histories = histories
        self.left: dict[int, ServoState] = {}
        self._start_segment()

    def _shared_hold(self, state: ServoState, record: ServoStep, tracked: Tracked) -> tuple[bool, np.ndarray]:
        """The monitor's verdict before the command (the same for every set) and the points
        the point task uses (the lost ones replaced by the affine prediction with masked
        features), as servo_update computes them."""
        points = np.asarray(tracked.points, float)
        held = ~np.asarray(tracked.lost, bool)
        points_ctrl = points
        if self.masked and not held.all():
            from avs_cli.core import recovery

            _, points_ctrl, _ = recovery.fit_held(points, held, state.affine, self.first.features)
        if not self.monitoring:
            return False, points_ctrl
        from avs_cli.core import monitor, recovery

        trusted = bool(record.affine_valid) and record.points_used >= recovery.MIN_AFFINE_POINTS
        residual = (state.points_desired - points_ctrl)[held]
        error_rms = float(np.sqrt(np.mean(residual**2) * 2.0)) if residual.size else 0.0
        verdict = monitor.before_control(state.monitor, self.monitor, state.step, trusted, error_rms)
        return verdict.hold, points_ctrl

    def step(self, tracked: Tracked, applied_prev: np.ndarray | None) -> None:
        """One tick for all sets: the probe's servo_update, then eq. (4), the law, the limit
        and the monitor's checks on each command. ``applied_prev`` (n,) is the recorded
        applied command of the previous tick (the estimator's u; required from the second
        tick on)."""
        before = self.probe
        k = before.step
        x_a_prev, x_prev = before.x_a_prev, before.x_prev
        probe, record = servo_update(before, tracked, self.first, applied_prev)
        hold_all, points_ctrl = self._shared_hold(before, record, tracked)
        J_a, W_a, J_x, W_x = self.J_a, self.W_a, self.J_x, self.W_x
        if k > 0 and not record.estimator_skipped:
            if applied_prev is None:
                raise ValueError("a stacked re-run feeds the estimator the recorded applied command")
            if self.from_probe:  # every set's estimate is the probe's (_probe_estimates): so is its update
                count = len(self.members)
                J_a, W_a = batch.repeated(probe.est_a.J_hat[None], count), batch.repeated(probe.est_a.W[None], count)
                J_x, W_x = batch.repeated(probe.est_x.J_hat[None], count), batch.repeated(probe.est_x.W[None], count)
            else:
                u = np.asarray(applied_prev, float)
                norm = float(np.sqrt(u @ u))
                active_a = ~((self.min_norm_a > 0.0) & (norm <= self.min_norm_a))
                active_x = ~((self.min_norm_x > 0.0) & (norm <= self.min_norm_x))
                x = np.asarray(record.points, float).reshape(-1)
                J_a, W_a = batch.estimator_update_batch(J_a, W_a, record.affine - x_a_prev, u, self.rho_a,
                                                        self.rls_a, active_a)
                J_x, W_x = batch.estimator_update_batch(J_x, W_x, x - x_prev, u, self.rho_x, self.rls_x, active_x)
        x_a = np.asarray(record.affine, float)
        x_ctrl = np.asarray(points_ctrl, float).reshape(-1)
        x_d = np.asarray(record.points_desired, float).reshape(-1)
        e_a = AFFINE_DESIRED - x_a
        e_x = x_d - x_ctrl
        singular: list[np.ndarray] = []  # Ĵ_a's singular values from the law's SVD (the monitor's cond)
        if self.law == "eq14":
            u_k, u_null = batch.control_eq14_batch(J_a, J_x, e_a, e_x, self.K_a, self.K_x, self.rcond, self.mu,
                                                   terms=True, singular_out=singular)
        elif self.law == "eq13":
            u_k = batch.control_eq13_batch(J_a, e_a, self.K_a, self.k_r, self.rcond, singular_out=singular)
            u_null = batch.redundancy_term_batch(J_a, self.k_r, self.rcond)
        else:
            u_k = batch.control_eq5_batch(J_x, x_ctrl, x_d, self.K_x, self.k_r, self.rcond)
            u_null = batch.redundancy_term_batch(J_x, self.k_r, self.rcond)
        applied, limited = batch.limit_command_batch(u_k, self.rate, self.clip, with_mask=True)
        clipped_ticks = self.clipped_ticks
        stops = np.zeros(len(self.members), dtype=object)
        stops[:] = ""
        if self.monitoring and not hold_all:
            clipped_ticks = np.where(limited, clipped_ticks + 1, 0)
            stops = batch.monitor_stops_batch(applied, J_a, J_x, clipped_ticks, self.monitor.clipped_streak_ticks,
                                              self.monitor.max_condition, singular[0] if singular else None,
                                              getattr(self.monitor, "max_command", 0.0))
        hold = np.full(len(self.members), hold_all) | (stops != "")
        if np.any(hold):
            u_k = np.where(hold[:, None], 0.0, u_k)
            applied = np.where(hold[:, None], 0.0, applied)
        # nothing above changed self: a failure leaves the group at the start of this tick
        self.probe, self.J_a, self.W_a, self.J_x, self.W_x = probe, J_a, W_a, J_x, W_x
        self.u_prev, self.clipped_ticks = applied, clipped_ticks
        seg = self.segment
        seg.records.append(record)
        seg.J_a.append(J_a)
        seg.J_x.append(J_x)
        seg.command.append(u_k)
        seg.applied.append(applied)
        seg.u_null.append(u_null)
        stopped_all = hold_all and getattr(probe.monitor, "stopped", False)
        if stopped_all or np.any(stops != ""):
            self._leave(np.ones(len(self.members), bool) if stopped_all else stops != "", stops, k)

    def _state(self, col: int, stop: str = "", step: int = -1) -> ServoState:
        """Set ``col``'s ServoState after the last tick (to go on alone, or as the probe)."""
        probe = self.probe
        changes: dict[str, Any] = {
            "est_a": EstimatorState(J_hat=self.J_a[col], W=self.W_a[col]),
            "est_x": EstimatorState(J_hat=self.J_x[col], W=self.W_x[col]),
            "u_applied_prev": probe.u_applied_prev if self.u_prev is None else self.u_prev[col],
        }
        if self.monitoring:
            mon_state = probe.monitor
            if not (mon_state.stopped and mon_state.stop_reason in _BEFORE_CONTROL_STOPS):
                mon_state = dataclasses.replace(mon_state, clipped_ticks=int(self.clipped_ticks[col]),
                                                stop_reason=stop, stop_step=step if stop else -1)
            changes["monitor"] = mon_state
        return dataclasses.replace(probe, **changes)

    def _leave(self, leaving: np.ndarray, stops: np.ndarray, k: int) -> None:
        """The sets the monitor stopped at tick k go on alone from the next tick; the others
        go on stacked in a new segment (the first of them the probe)."""
        last = len(self.segment.records) - 1
        states = [self._state(col, str(stops[col]), k) for col in range(len(self.members))]
        for col in np.flatnonzero(leaving):
            i = self.members[col]
            self.stretches[col].end = last  # its record at k carries its own stop reason
            own = _record(self.segment, last, int(col))
            if hasattr(own, "safe_stop_reason") and states[col].monitor.stop_reason:
                own = dataclasses.replace(own, safe_stop_reason=states[col].monitor.stop_reason)
            self.histories[i].single().append(own)
            self.left[i] = states[col]
        keep = np.flatnonzero(~leaving)
        for col in keep:
            self.stretches[col].end = last + 1
        self.members = [self.members[c] for c in keep]
        self.params = [self.params[c] for c in keep]
        if not self.members:
            return
        for name in ("J_a", "W_a", "J_x", "W_x", "rho_a", "rho_x", "min_norm_a", "min_norm_x", "K_a", "K_x", "k_r",
                     "rcond", "mu", "rate", "clip", "clipped_ticks"):
            setattr(self, name, getattr(self, name)[keep])
        if self.u_prev is not None:
            self.u_prev = self.u_prev[keep]
        self.probe = states[int(keep[0])]
        self.first = self.params[0]
        self._start_segment()

    def _probe_estimates(self) -> bool:
        """Whether every set's Ĵ_a, W_a, Ĵ_x and W_x are the probe's, bit for bit, and stay so:
        the sets share their estimator parameters (gain-only sets do) and their stacks hold the
        probe's estimate. Then the probe's own eq. (4) update, in its servo_update, is each
        set's: the numbers each set's single re-run computes, without a stacked update."""
        first = self.params[0]
        if not all(_describe(p.estimator_a) == _describe(first.estimator_a)
                   and _describe(p.estimator_x) == _describe(first.estimator_x) for p in self.params):
            return False
        probe = self.probe
        return all(stack.shape[1:] == np.shape(one)
                   and np.ascontiguousarray(stack).tobytes() == np.broadcast_to(one, stack.shape).tobytes()
                   for stack, one in ((self.J_a, probe.est_a.J_hat), (self.W_a, probe.est_a.W),
                                      (self.J_x, probe.est_x.J_hat), (self.W_x, probe.est_x.W)))

    def _start_segment(self) -> None:
        self.from_probe = self._probe_estimates()
        self.segment = Segment()
        self.stretches = [Stacked(self.segment, col, 0) for col in range(len(self.members))]
        for i, stretch in zip(self.members, self.stretches):
            self.histories[i].parts.append(stretch)

    def single_states(self) -> list[ServoState]:
        """Each set's ServoState at the start of the current tick (to go on one by one)."""
        return [self._state(col) for col in range(len(self.members))]

"""The servo step: tracker → features → estimator → controller, one control tick.

This is the one function both drivers call: the live simulation (``avs run``) and the offline
re-run of recorded images (``avs reprocess``). It sees an image and its own past commands,
nothing else: no intrinsics, no kinematics, no ground truth.

Tick k (``servo_step``):
1. track the templates in image I(k) → points x(k) (P, 2) [px];
2. affine features x_a(k) from eqs. (9)-(12) (a degenerate fit holds the last valid x_a);
3. for k > 0, eq. (4) updates Ĵ_a and Ĵ_x side by side from Δx_a, Δx and the command
   applied at k-1 (skipped while a template is lost or the fit is degenerate);
4. the control law (eq. (5), (13) or (14)) gives u(k); the rate limit gives u_applied(k).

A tick without a new image (the camera skipped it: ``servo_no_frame``) sends no new command,
u(k) = u_applied(k) = 0, and neither tracks nor updates the estimate; the next image's update
of eq. (4) then spans the skipped ticks, whose increments are the last applied one and zeros.

What a view that goes wrong changes (:mod:`~avs_cli.core.recovery`, :mod:`~avs_cli.core.monitor`,
each off in the defaults of ``ServoParams``, so the paper's plain loop is the default here; the
scenario layer chooses its own defaults): step 1 may also declare jumps lost and re-acquire lost
templates, step 2 may fit the held points only, and the monitor may hold (u = 0 at k) or stop
(u = 0 from k on) the arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from avs_cli.core import monitor as mon
from avs_cli.core import recovery as rec
from avs_cli.core import tracker as trk
from avs_cli.core.controller import (
    ControllerConfig,
    control_eq5,
    control_eq13,
    control_oracle_ibvs,
    eq14_terms,
    excitation,
    limit_command,
    null_share,
)
from avs_cli.core.estimator import EstimatorConfig, EstimatorState, initial_estimator, update
from avs_cli.core.features import (
    AFFINE_DESIRED,
    AffineModel,
    FeatureConfig,
    affine_distortion,
    affine_model,
    affine_point_map,
    feature_origin,
    fit_affine,
)
from avs_cli.core.frozen import evolve
from avs_cli.core.linalg import frobenius, identity, pinv_damped, pinv_truncated
from avs_cli.core.records import ServoStep
from avs_cli.errors import ServoError

JointUnit = Literal["deg", "rad"]
#: ``ServoStep.skip_reason`` of a tick that got no new image (:func:`servo_no_frame`)
NO_FRAME = "no_frame"
#: how Ĵ_a(0) is formed: ``given`` (J_a0 as written), ``from_J_x0`` (M Ĵ_x(0), the equal
#: initialisation of :func:`~avs_cli.core.features.affine_point_map`, at the desired view)
JaInit = Literal["given", "from_J_x0"]


@dataclass(frozen=True, eq=False)
class ServoParams:
    """Everything that parameterises the pipeline. ``J_a0`` (4, n) and ``J_x0`` (m, n) are
    Ĵ_a(0) and Ĵ_x(0); ``initial_points`` (P, 2) [px] seeds the templates (None: detect the
    dark markers in the first image); ``points_desired`` (P, 2) [px] is x_d (None: the view in
    the first image, i.e. keep the view unchanged)."""

    J_a0: np.ndarray
    J_x0: np.ndarray
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    estimator_a: EstimatorConfig = field(default_factory=EstimatorConfig)
    estimator_x: EstimatorConfig = field(default_factory=EstimatorConfig)
    features: FeatureConfig = field(default_factory=FeatureConfig)
    tracker: trk.TrackerConfig = field(default_factory=trk.TrackerConfig)
    recovery: rec.RecoveryConfig = field(default_factory=rec.RecoveryConfig)
    monitor: mon.MonitorConfig = field(default_factory=mon.MonitorConfig)
    joint_unit: JointUnit = "deg"
    initial_points: np.ndarray | None = None
    points_desired: np.ndarray | None = None
    J_a0_rule: JaInit = "given"

    @property
    def n_joints(self) -> int:
        return int(self.J_a0.shape[1])


@dataclass(frozen=True, eq=False)
class ServoState:
    """What the pipeline carries from tick to tick. ``step`` is the index of the next tick."""

    step: int
    tracker: trk.TrackerState
    points_desired: np.ndarray
    est_a: EstimatorState
    est_x: EstimatorState
    #: X̃_d, its least-squares solver and the origin of X and X_d, factored once (x_d is fixed)
    affine: AffineModel
    x_prev: np.ndarray | None = None
    x_a_prev: np.ndarray | None = None
    u_applied_prev: np.ndarray | None = None
    monitor: mon.MonitorState = field(default_factory=mon.MonitorState)
    #: (P,) the templates lost at k-1 (None before the first tick)
    lost_prev: np.ndarray | None = None
    #: the record of the last tick that had an image (None before the first tick)
    last_record: ServoStep | None = None


def initial_state(image: np.ndarray, params: ServoParams) -> ServoState:
    """Register the templates on the first image (before the run, as the paper's tracker).

    The desired points default to where the tracker itself reports the templates in that
    image, so that x(0) = x_d exactly in the tracker's own frame.
    """
    m, n = params.J_x0.shape
    if params.J_a0.shape != (4, n):
        raise ServoError(f"J_a0 must be 4x{n} to match J_x0 ({m}x{n}), got {params.J_a0.shape}")
    points0 = (
        np.asarray(params.initial_points, float)
        if params.initial_points is not None
        else trk.detect_markers(image, params.tracker)
    )
    if 2 * len(points0) != m:
        raise ServoError(
            f"{len(points0)} tracked points give m = {2 * len(points0)} coordinates, "
            f"but J_x0 has {m} rows"
        )
    tracker_state = rec.with_wide_tiles(trk.register(image, points0, params.tracker), params.recovery)
    if params.points_desired is not None:
        desired = np.asarray(params.points_desired, float)
    else:
        _, desired, _, lost = trk.track(tracker_state, image, params.tracker)
        if np.any(lost):
            raise ServoError("the templates do not match the image they were cut from")
    origin = feature_origin(desired, image.shape[:2], params.features.origin)
    affine = affine_model(desired, origin, params.features)
    J_a0 = params.J_a0
    if params.J_a0_rule == "from_J_x0":  # eq. (5) and eq. (14) start from the same guess
        J_a0 = affine_point_map(affine, params.features) @ np.asarray(params.J_x0, float)
    return ServoState(
        step=0,
        tracker=tracker_state,
        points_desired=desired,
        est_a=initial_estimator(J_a0, params.estimator_a),
        est_x=initial_estimator(params.J_x0, params.estimator_x),
        affine=affine,
    )


def _lambda_row(value: np.ndarray, params: ServoParams, power: int) -> np.ndarray:
    """``value`` (4,) or (4, n) with its λ row times lambda_scale**power (``units.lambda:
    percent``: the servo's λ is 100 λ; the record keeps λ in 1). Unchanged for scale 1."""
    scale = params.features.lambda_scale
    if scale == 1.0:
        return value
    out = np.array(value, float)
    out[2] = out[2] * scale**power
    return out


def _control(params: ServoParams, J_a: np.ndarray, J_x: np.ndarray, e_a, e_x, x, x_d,
             J_x_true: np.ndarray | None = None, k_r_given: np.ndarray | None = None):
    """(u, u_null): the command and its point/redundancy term (the null-space part)."""
    c = params.controller
    n = params.n_joints
    m = J_x.shape[0]
    K_x = c.K_x if c.K_x is not None else np.zeros((m, m))
    k_r = k_r_given if k_r_given is not None else (c.k_r if c.k_r is not None else np.zeros(n))
    if c.law == "eq14":
        u_a, u_null = eq14_terms(J_a, J_x, e_a, e_x, c.K_a, K_x, c.rcond, c.null_damping)
        if k_r_given is not None:  # the redundancy left after both tasks (7 joints)
            N_a = identity(n) - pinv_truncated(J_a, c.rcond) @ J_a
            M = J_x @ N_a
            N_2 = identity(n) - pinv_damped(M, c.null_damping, c.rcond, frobenius(J_x)) @ M
            u_null = u_null + N_a @ N_2 @ k_r
        return u_a + u_null, u_null
    no_null = np.zeros(n)
    if c.law == "eq13":
        u = control_eq13(J_a, e_a, c.K_a, k_r, c.rcond)
        return u, (k_r - pinv_truncated(J_a, c.rcond) @ (J_a @ k_r)) if np.any(k_r) else no_null
    if c.law == "oracle_ibvs":
        if J_x_true is None:
            raise ServoError("controller.law oracle_ibvs needs the true J_x (J_x_true), "
                             "which only the simulation can hand in")
        return control_oracle_ibvs(J_x_true, e_x, K_x, c.rcond), no_null
    # The task keeps the view unchanged: x_d is constant, so x_d(k+1) = x_d(k).
    u = control_eq5(J_x, x, x_d, x_d, K_x, k_r, c.rcond)
    return u, (k_r - pinv_truncated(J_x, c.rcond) @ (J_x @ k_r)) if np.any(k_r) else no_null


@dataclass(frozen=True, eq=False)
class Tracked:
    """The tracker's output for one image: its new state, points (P, 2) [px], scores (P,)
    [grey levels] and lost flags (P,). It depends on the images and tracker parameters only,
    never on gains, so an offline re-run of many gain sets tracks once."""

    tracker: trk.TrackerState
    points: np.ndarray
    scores: np.ndarray
    lost: np.ndarray
    #: (P,) uint8 ``recovery.TRACK_*`` codes: held, lost by score, lost by a jump, re-acquired
    status: np.ndarray | None = None


def track_image(tracker_state: trk.TrackerState, image: np.ndarray, params: ServoParams) -> Tracked:
    """Step 1 of the tick: the templates located in image I(k) (and checked, re-acquired:
    :func:`~avs_cli.core.recovery.track_checked`)."""
    new_state, points, scores, lost, status = rec.track_checked(
        tracker_state, image, params.tracker, params.recovery
    )
    return Tracked(tracker=new_state, points=points, scores=scores, lost=lost, status=status)


def servo_step(
    state: ServoState,
    image: np.ndarray,
    params: ServoParams,
    applied_prev: np.ndarray | None = None,
    *,
    J_x_true: np.ndarray | None = None,
    k_r: np.ndarray | None = None,
) -> tuple[ServoState, ServoStep]:
    """One tick of the pipeline on image I(k) (H, W) uint8: :func:`track_image` then
    :func:`servo_update`.

    ``applied_prev`` overrides the command the estimator assumes moved the robot between
    k-1 and k (the offline re-run feeds the recorded applied command); None uses the
    pipeline's own last applied command. ``J_x_true`` (m, n): the TRUE point Jacobian, used by
    the ``oracle_ibvs`` baseline only (ground truth the caller chooses to hand in; every other
    law ignores it). ``k_r`` (n,): a redundancy vector computed by the caller (the
    joint-limit gradient from the arm's encoders) in place of ``controller.k_r``.
    """
    return servo_update(state, track_image(state.tracker, image, params), params, applied_prev,
                        J_x_true=J_x_true, k_r=k_r)


def servo_update(
    state: ServoState,
    tracked: Tracked,
    params: ServoParams,
    applied_prev: np.ndarray | None = None,
    *,
    J_x_true: np.ndarray | None = None,
    k_r: np.ndarray | None = None,
) -> tuple[ServoState, ServoStep]:
    """Steps 2-4 of the tick, from the tracker's output: features, eq. (4), the control law
    (``J_x_true``, ``k_r``: see :func:`servo_step`)."""
    tracker_state, points, scores, lost = tracked.tracker, tracked.points, tracked.scores, tracked.lost
    status = tracked.status
    if status is None:
        status = np.where(lost, rec.TRACK_LOST_SCORE, rec.TRACK_HELD).astype(np.uint8)
    x = points.reshape(-1)
    x_d = state.points_desired.reshape(-1)
    held = ~np.asarray(lost, bool)
    recovering = params.recovery.tracks or params.recovery.masked_features
    if recovering and state.lost_prev is not None and state.lost_prev.any():
        # lost at k-1, held at k: found again (by the normal search when it lies within reach)
        status = np.where(state.lost_prev & held & (status == rec.TRACK_HELD), rec.TRACK_REACQUIRED, status)
        status = status.astype(np.uint8)
    any_lost = bool(lost.any())
    if params.recovery.masked_features and any_lost:  # with every point held it is fit_affine
        fit, points_ctrl, points_used = rec.fit_held(points, held, state.affine, params.features)
    else:
        fit, points_ctrl, points_used = fit_affine(points, state.affine, params.features), points, len(points)
    x_a = fit.x_a if (fit.valid or state.x_a_prev is None) else state.x_a_prev
    trusted = fit.valid and points_used >= rec.MIN_AFFINE_POINTS
    residual = (state.points_desired - points_ctrl)[held] if any_lost else state.points_desired - points_ctrl
    error_rms = math.sqrt(np.add.reduce(residual**2, axis=None) / residual.size * 2.0) if residual.size else 0.0
    verdict = mon.before_control(state.monitor, params.monitor, state.step, trusted, error_rms)

    est_a, est_x = state.est_a, state.est_x
    skipped, skip_reason = False, ""
    if state.x_prev is not None:
        u_prev = state.u_applied_prev if applied_prev is None else np.asarray(applied_prev, float)
        assert u_prev is not None  # the state sets it together with x_prev
        if verdict.state.stopped:
            skip_reason = "stopped"
        elif not fit.valid:
            skip_reason = "degenerate"
        elif any_lost:
            skip_reason = "lost"
        elif recovering and bool((status == rec.TRACK_REACQUIRED).any()):  # only the recovery re-acquires
            skip_reason = "reacquired"
        skipped = skip_reason != ""
        if not skipped:
            est_a = update(est_a, _lambda_row(x_a - state.x_a_prev, params, 1), u_prev, params.estimator_a)
            est_x = update(est_x, x - state.x_prev, u_prev, params.estimator_x)

    e_a = _lambda_row(AFFINE_DESIRED - x_a, params, 1)
    x_ctrl = points_ctrl.reshape(-1)
    e_x = x_d - x_ctrl
    u, u_null = _control(params, est_a.J_hat, est_x.J_hat, e_a, e_x, x_ctrl, x_d, J_x_true, k_r)
    c = params.controller
    if c.excitation_amplitude > 0.0 and state.step < c.excitation_until_step:
        u = u + excitation(state.step, params.n_joints, c.excitation_amplitude)
    shear, aspect = affine_distortion(fit.A)
    u_applied, clipped = limit_command(u, params.controller.rate_limit, params.controller.limit_mode)
    monitor_state = verdict.state
    if not verdict.hold:
        # the command that would be sent (after the rate limit) is what must stay followable
        after = mon.after_control(monitor_state, params.monitor, state.step, u_applied, clipped,
                                  (est_a.J_hat, est_x.J_hat))
        monitor_state, hold = after.state, after.hold
    else:
        hold = True
    if hold:  # u = 0: the arm keeps its motor targets (a hold, or the safe stop)
        u = np.zeros_like(u)
        u_applied = np.zeros_like(u_applied)

    record = ServoStep(
        step=state.step,
        points=points,
        points_desired=state.points_desired,
        affine=x_a,
        affine_desired=AFFINE_DESIRED.copy(),
        affine_valid=bool(fit.valid),
        J_a_hat=_lambda_row(est_a.J_hat, params, -1),
        J_x_hat=est_x.J_hat,
        command=u,
        command_applied=u_applied,
        tracker_scores=scores,
        tracker_lost=lost,
        estimator_skipped=skipped,
        tracker_status=status,
        points_used=points_used,
        skip_reason=skip_reason,
        safe_stop_reason=monitor_state.stop_reason,
        shear=shear,
        aspect=aspect,
        null_share=null_share(u, u_null),
    )
    new_state = evolve(
        state,
        step=state.step + 1,
        tracker=tracker_state,
        est_a=est_a,
        est_x=est_x,
        x_prev=x,
        x_a_prev=x_a,
        u_applied_prev=u_applied,
        monitor=monitor_state,
        lost_prev=~held,
        last_record=record,
    )
    return new_state, record


def servo_no_frame(state: ServoState, params: ServoParams) -> tuple[ServoState, ServoStep]:
    """Tick k without a new image (the camera skipped it): no command, no tracking, no update.

    u(k) = u_applied(k) = 0, as a real servo that gets no frame sends no new motor target; the
    record repeats what the last image gave (points, x_a, Ĵ, scores, lost flags; a template
    re-acquired then is held now) with ``skip_reason`` :data:`NO_FRAME`. The state keeps x(k-1),
    x_a(k-1) and u_applied(k-1), so the next image's eq. (4) update takes the change since the
    last image against the increments sent since (this tick's is zero).
    """
    last = state.last_record
    if last is None:
        raise ServoError(f"tick {state.step} has no image, and no earlier tick had one")
    zero = np.zeros(params.n_joints)
    status = np.where(last.tracker_status == rec.TRACK_REACQUIRED, rec.TRACK_HELD, last.tracker_status)
    record = replace(
        last,
        step=state.step,
        command=zero,
        command_applied=zero.copy(),
        estimator_skipped=True,
        tracker_status=status.astype(np.uint8),
        skip_reason=NO_FRAME,
        safe_stop_reason=state.monitor.stop_reason,
        null_share=0.0,
    )
    return replace(state, step=state.step + 1), record

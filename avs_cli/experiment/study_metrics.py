"""The study's measurements (issue 12): what the summary's phases gain besides the paper checks.

Per tick the recorder keeps what the servo logged (shear, aspect, the null-space share of u,
Ĵ_a, Ĵ_x) next to the log's truth (J_a, J_x) and the *uncompensated* view: the markers at
the target's current pose projected by the camera where it started (the view the camera would
see with the arm still), fitted by the servo's own eqs. (9)-(12). It also hands the step what
a study option needs from outside the servo, by name (:meth:`StudyRecorder.handed_in`).

Per phase (added to summary.json's ``phases``; names registered in ``expect.STUDY_PHASE_FIELDS``):

- ``peak.shear``, ``peak.aspect``: largest |shear|, |aspect| of the fitted A
  (``core.features.affine_distortion``), the parts of A that x_a leaves out;
- ``uncompensated``: the same peaks (and d_x, d_y, λ, φ, points_px) of the uncompensated view,
  relative to its first tick;
- ``null_share_median``, ``null_share_max``: ‖u_null‖/‖u‖ over the phase's ticks with u ≠ 0;
- ``gain_eig_min``, ``gain_eig_max``: the smallest and largest real part over the phase of the
  effective-gain eigenvalues, the eigenvalues of J Ĵ⁺ (4x4, J_a Ĵ_a⁺, for eqs. (13)/(14); the
  non-zero ones of J_x Ĵ_x⁺, i.e. of Ĵ_x⁺ J_x, for eq. (5) and the oracle). 1 everywhere is
  the nominal loop (each feature converges at its own gain); ≤ 0 is a direction that does not
  converge, or diverges; ``gain_eig_end``: all of them (real parts, sorted) at the phase's end;
  ``lambda_loop_gain``: (J_a Ĵ_a⁺)_λλ at the end (the λ loop's share of its nominal gain);
- ``J_a_rel_error``, ``J_x_rel_error``: ‖Ĵ − J‖/‖J‖ (Frobenius) at the phase's end;
  ``lambda_row_ratio``: ‖Ĵ_a's λ row‖ / ‖J_a's λ row‖ there;
- ``residual_ratio``: the motion's own feature (``metrics.own_feature``): its peak |error|
  over the phase divided by its peak uncompensated change (null for a tilt, which has no own
  feature in x_a); ``point_residual_ratio``: the peak point error over the peak uncompensated
  point displacement. 0 is perfect compensation, 1 is an arm that did nothing, > 1 made it worse;
- ``return_time_rel_s``: from the motion's end until the largest point error stays below
  ``RETURN_FRACTION`` of the phase's peak uncompensated point displacement (null: never).

Why these are fair readings of the paper's Figs. 9-12: the figures show each feature's error
against time while the target moves; how good that is depends on how much the view would have
moved without the servo. Dividing by the uncompensated change puts every motion (and every
feature, whatever its unit) on one scale, and a servo that lags (φ behind the rotation) cannot
pass by being slow, as it can with "its own feature moves most".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from avs_cli.core.controller import joint_limit_gradient
from avs_cli.core.features import AffineModel, FeatureConfig, affine_distortion, fit_affine
from avs_cli.core.linalg import pinv_truncated
from avs_cli.core.records import ServoStep
from avs_cli.experiment.metrics import FEATURES, own_feature, phases
from avs_cli.experiment.scenario import PA10_JOINT_NAMES, Scenario
from avs_cli.experiment.trace import Trace
from avs_cli.experiment.truth import truth_step
from avs_cli.logio.records import TruthStep

#: the relative return time: the point error must stay below this share of the uncompensated peak
RETURN_FRACTION = 0.1
#: pseudo-inverse cut-off of the effective-gain matrices (relative to the largest singular value)
EIG_RCOND = 1e-9


def effective_gain_eigs(law: str, J_a: np.ndarray, J_a_hat: np.ndarray, J_x: np.ndarray,
                        J_x_hat: np.ndarray) -> np.ndarray:
    """Real parts (sorted) of the effective-gain eigenvalues (module docstring): of J_a Ĵ_a⁺
    (4,) for eqs. (13)/(14); of Ĵ_x⁺ J_x (n,), whose non-zero eigenvalues are those of
    J_x Ĵ_x⁺, for eq. (5) and the oracle (whose Ĵ_x is its own estimate, not the J it uses)."""
    if law in ("eq13", "eq14"):
        G = J_a @ pinv_truncated(J_a_hat, EIG_RCOND)
    else:
        G = pinv_truncated(J_x_hat, EIG_RCOND) @ J_x
        if law == "oracle_ibvs":
            G = pinv_truncated(J_x, EIG_RCOND) @ J_x
    return np.sort(np.linalg.eigvals(G).real)


def uncompensated_points(c_R_w0: np.ndarray, p0: np.ndarray, K: np.ndarray, markers_w: np.ndarray) -> np.ndarray:
    """(P, 2) [px]: the markers ``markers_w`` (P, 3) [m, world] projected by the pinhole K with
    the camera at its start pose (rotation columns ``c_R_w0`` = R0, position ``p0``)."""
    c = (np.asarray(markers_w, float) - p0) @ c_R_w0
    uvw = c @ K.T
    return uvw[:, :2] / uvw[:, 2:3]


@dataclass
class StudyRecorder:
    """Per-tick study data of a live run (module docstring)."""

    world: object
    scenario: Scenario
    affine: AffineModel
    features: FeatureConfig
    rows: dict[str, list] = field(default_factory=dict)

    def __post_init__(self) -> None:
        w_T_c = self.world.w_T_c()
        self._R0, self._p0 = w_T_c[:3, :3].copy(), w_T_c[:3, 3].copy()
        self._K = self.world.intrinsics()
        c = self.scenario.controller
        self.law = c.law
        self.jla = c.k_r == "joint_limit_avoidance"
        if self.jla:
            from avs_cli.experiment.build import joint_unit_in_rad

            lower, upper = self.world.joint_limits_rad
            mask = np.array([n != self.scenario.arm.locked_joint for n in PA10_JOINT_NAMES])
            unit = joint_unit_in_rad(self.scenario.units.joint)
            self._limits = (lower[mask] / unit, upper[mask] / unit, unit)
        self.rows = {k: [] for k in ("shear", "aspect", "null_share", "u_norm", "uncomp_xa", "uncomp_pts",
                                     "J_a_hat", "J_x_hat", "J_a", "J_x")}

    def handed_in(self, world, k: int, state, params, rad_per_unit: float) -> tuple[TruthStep | None, dict]:
        """What the step takes from outside the servo for a study option, by name: the TRUE
        J_x at this tick's pose for ``oracle_ibvs`` (ground truth, the truth record of the tick
        is returned too so it is computed once), the joint-limit k_r from the encoders for
        ``k_r: joint_limit_avoidance``. ({}, None) for the paper's laws."""
        handed: dict = {}
        truth = None
        if self.law == "oracle_ibvs":
            truth = truth_step(world, k, state.affine, params.features, rad_per_unit)
            handed["J_x_true"] = truth.J_x_true
        if self.jla:
            lower, upper, unit = self._limits
            q = world.controlled_positions_rad() / unit
            handed["k_r"] = joint_limit_gradient(q, lower, upper, self.scenario.controller.k_r_gain)
        return truth, handed

    def add(self, world, step: ServoStep, truth: TruthStep) -> None:
        r = self.rows
        r["shear"].append(float(step.shear))
        r["aspect"].append(float(step.aspect))
        r["null_share"].append(float(step.null_share))
        r["u_norm"].append(float(np.linalg.norm(step.command)))
        pts = uncompensated_points(self._R0, self._p0, self._K, world.marker_points_world())
        fit = fit_affine(pts, self.affine, self.features)
        r["uncomp_xa"].append(np.concatenate([fit.x_a, affine_distortion(fit.A)]))
        r["uncomp_pts"].append(pts)
        r["J_a_hat"].append(np.asarray(step.J_a_hat, float))
        r["J_x_hat"].append(np.asarray(step.J_x_hat, float))
        r["J_a"].append(np.asarray(truth.J_a_true, float))
        r["J_x"].append(np.asarray(truth.J_x_true, float))

    def summary(self, trace: Trace, summary: dict) -> dict:
        """The study fields added to ``summary``'s phases (in place) and a ``study`` section."""
        arrays = {k: np.asarray(v) for k, v in self.rows.items()}
        return study_summary(arrays, trace, self.scenario, summary)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    nb = float(np.linalg.norm(b))
    return float(np.linalg.norm(a - b)) / nb if nb > 0.0 else float("nan")


def study_summary(rows: dict[str, np.ndarray], trace: Trace, scenario: Scenario, summary: dict) -> dict:
    """See the module docstring. ``rows`` as the recorder keeps them, one entry per tick of
    ``trace``; the phases of ``summary`` gain the study fields; returns {"study": {...}}."""
    t = trace.t_s
    K = t.size
    law = scenario.controller.law
    eigs = np.array([effective_gain_eigs(law, rows["J_a"][k], rows["J_a_hat"][k], rows["J_x"][k], rows["J_x_hat"][k])
                     for k in range(K)])
    uncomp_xa = rows["uncomp_xa"] - rows["uncomp_xa"][0]  # change since the first tick
    uncomp_disp = np.linalg.norm(rows["uncomp_pts"] - rows["uncomp_pts"][0], axis=2)  # (K, P)
    err = np.abs(trace.affine_error)
    by_name = {p["name"]: p for p in summary.get("phases", [])}
    series = []
    for ph in phases(scenario):
        entry = by_name.get(ph.name)
        sel = (t >= ph.start_s) & (t < ph.end_s)
        if entry is None or not np.any(sel):
            continue
        idx = np.flatnonzero(sel)
        end = idx[-1]
        entry.setdefault("peak", {})
        entry["peak"]["shear"] = float(np.max(np.abs(rows["shear"][sel])))
        entry["peak"]["aspect"] = float(np.max(np.abs(rows["aspect"][sel])))
        un = np.abs(uncomp_xa[sel]).max(axis=0)
        un_pts = float(uncomp_disp[sel].max())
        entry["uncompensated"] = {**{f: float(v) for f, v in zip(FEATURES, un[:4], strict=True)},
                                  "shear": float(un[4]), "aspect": float(un[5]), "points_px": un_pts}
        moving = rows["u_norm"][sel] > 0.0
        shares = rows["null_share"][sel][moving]
        entry["null_share_median"] = float(np.median(shares)) if shares.size else 0.0
        entry["null_share_max"] = float(np.max(shares)) if shares.size else 0.0
        entry["gain_eig_min"] = float(eigs[sel].min())
        entry["gain_eig_max"] = float(eigs[sel].max())
        entry["gain_eig_end"] = [float(v) for v in eigs[end]]
        G_end = rows["J_a"][end] @ pinv_truncated(rows["J_a_hat"][end], EIG_RCOND)
        entry["lambda_loop_gain"] = float(G_end[2, 2])
        entry["J_a_rel_error"] = _rel(rows["J_a_hat"][end], rows["J_a"][end])
        entry["J_x_rel_error"] = _rel(rows["J_x_hat"][end], rows["J_x"][end])
        true_row = float(np.linalg.norm(rows["J_a"][end][2]))
        hat_row = float(np.linalg.norm(rows["J_a_hat"][end][2]))
        entry["lambda_row_ratio"] = hat_row / true_row if true_row > 0.0 else None
        pe = trace.point_error_px[sel]
        entry["point_residual_ratio"] = float(pe.max() / un_pts) if un_pts > 0.0 else None
        if ph.motion is not None:
            own = own_feature(ph.motion)
            if own in FEATURES:
                i = FEATURES.index(own)
                entry["residual_ratio"] = float(err[sel, i].max() / un[i]) if un[i] > 0.0 else None
            else:
                entry["residual_ratio"] = None
            after = idx[t[idx] >= ph.motion_end_s]
            ret = None
            if after.size and un_pts > 0.0:
                ok = trace.point_error_px[after].max(axis=1) < RETURN_FRACTION * un_pts
                if ok[-1]:
                    bad = np.flatnonzero(~ok)
                    first = after[0] if bad.size == 0 else after[bad[-1] + 1]
                    ret = float(max(0.0, t[first] - ph.motion_end_s))
            entry["return_time_rel_s"] = ret
        series.append({"phase": ph.name, "t_s": float(t[end]), "J_a_rel_error": entry["J_a_rel_error"],
                       "J_x_rel_error": entry["J_x_rel_error"], "gain_eigs": entry["gain_eig_end"]})
    first = {"t_s": 0.0, "J_a_rel_error": _rel(rows["J_a_hat"][0], rows["J_a"][0]),
             "J_x_rel_error": _rel(rows["J_x_hat"][0], rows["J_x"][0]), "gain_eigs": [float(v) for v in eigs[0]]}
    moving = rows["u_norm"] > 0.0
    return {"study": {
        "law": law,
        "uses_ground_truth": law == "oracle_ibvs",
        "null_share_median": float(np.median(rows["null_share"][moving])) if np.any(moving) else 0.0,
        "gain_eig_min": float(eigs.min()),
        "start": first,
        "phase_ends": series,
        "rules": __doc__.split("Per phase", 1)[1].split("Why these", 1)[0].strip() if __doc__ else "",
    }}

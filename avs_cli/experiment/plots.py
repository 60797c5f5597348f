"""Figures: affine.png (the paper's Figures 9-12 in one), points.png, and the overlays of
``avs compare`` and ``avs reprocess``."""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from avs_cli.experiment.metrics import phases
from avs_cli.experiment.scenario import Scenario
from avs_cli.experiment.trace import Trace
from avs_cli.logio.safe_io import atomic_path

PHASE_COLOURS = ("#dde8f6", "#f6e6d8", "#e2f2dc", "#efdff2", "#f2f0d6", "#dff2f1")


#: injected faults (scenario ``faults:``): hatched red windows, a camera bump a dashed line
FAULT_COLOUR = "#d62728"


def _shade(ax, scenario: Scenario) -> None:
    for i, ph in enumerate(p for p in phases(scenario) if p.motion is not None):
        ax.axvspan(ph.motion.start_s, ph.motion.end_s, color=PHASE_COLOURS[i % len(PHASE_COLOURS)], lw=0)
    for f in scenario.faults:
        start, end = f.window(scenario.duration_s)
        if f.kind == "camera_bump":
            ax.axvline(start, color=FAULT_COLOUR, lw=0.8, ls="--")
        else:
            ax.axvspan(start, end, facecolor="none", edgecolor=FAULT_COLOUR, hatch="//", alpha=0.35, lw=0)


def _tolerance(scenario: Scenario, feature: int) -> float:
    t = scenario.tolerances
    if feature < 2:
        return t.d_px
    if feature == 2:
        return t.lambda_
    return t.phi_deg if scenario.units.angle == "deg" else math.radians(t.phi_deg)


#: the margins [in] of the figures every run draws: fixed, since tight_layout's extra pass
#: over every text took ~0.45 s of a short run's ~3 s (left: tick labels and y label;
#: top: the title)
RUN_MARGINS_IN = {"left": 1.0, "right": 0.2, "top": 0.5, "bottom": 0.6}


#: the space between the affine figure's four rows (they share the time axis)
AFFINE_HSPACE = 0.12


def _fixed_margins(fig, hspace: float) -> None:
    width, height = fig.get_size_inches()
    m = RUN_MARGINS_IN
    fig.subplots_adjust(left=m["left"] / width, right=1.0 - m["right"] / width,
                        bottom=m["bottom"] / height, top=1.0 - m["top"] / height, hspace=hspace)


def _save(fig, path: Path, *, hspace: float | None = None) -> Path:
    """Write ``fig`` to ``path`` (whole or not at all) and close it. ``hspace`` (a run's
    figures): the fixed margins of :func:`_fixed_margins` with that space between rows; None:
    tight_layout places them."""
    if hspace is None:
        fig.tight_layout()
    else:
        _fixed_margins(fig, hspace)
    with atomic_path(path) as temp:  # a reader never sees half a PNG
        fig.savefig(temp, dpi=110)
    plt.close(fig)
    return path


def warm_up() -> None:
    """Draw a tiny figure into memory: matplotlib's font look-up and its mathtext parser
    (built on the first label with ``$...$``, ~0.2 s) are then ready for every figure after,
    in this process and in those forked from it."""
    fig = plt.figure(figsize=(1.0, 1.0))
    fig.text(0.1, 0.5, r"$d_x$ $\lambda$ $\phi$ [px]")
    fig.savefig(io.BytesIO(), dpi=20, format="png")
    plt.close(fig)


class AffineOverTime(Protocol):
    """What a figure of the affine features reads of a run: a :class:`Trace`, or the
    ``executor.AffineSeries`` an outcome brings back. t_s (K,) [s], affine (K, 4)."""

    t_s: np.ndarray
    affine: np.ndarray


def _affine_axes(traces: Mapping[str, AffineOverTime], scenario: Scenario, title: str) -> plt.Figure:
    """d_x, d_y, λ, φ of one or more runs (label → trace), tolerance bands shaded grey."""
    angle = "deg" if scenario.units.angle == "deg" else "rad"
    labels = ("$d_x$ [px]", "$d_y$ [px]", r"$\lambda$", rf"$\phi$ [{angle}]")
    desired = (0.0, 0.0, 1.0, 0.0)
    single = len(traces) == 1
    fig, axes = plt.subplots(4, 1, figsize=(9, 8.5), sharex=True)
    for i, ax in enumerate(axes):
        _shade(ax, scenario)
        tol = _tolerance(scenario, i)
        ax.axhspan(desired[i] - tol, desired[i] + tol, color="0.85", alpha=0.5, lw=0)
        for c, (label, trace) in enumerate(traces.items()):
            if len(trace.t_s):
                ax.plot(trace.t_s, trace.affine[:, i], lw=1.2 if single else 1.0, color=f"C{c % 10}", label=label)
        ax.axhline(desired[i], color="k", lw=0.6, ls="--")
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    if not single and traces:
        axes[0].legend(fontsize=7, loc="upper right", ncol=2)
    axes[-1].set_xlabel("time [s] (coloured: target motions; grey band: the 'back' tolerance)")
    fig.suptitle(title)
    return fig


def affine_figure(trace: Trace, scenario: Scenario, path: Path, title: str | None = None) -> Path:
    """affine.png: the paper's Figures 9-12 in one."""
    title = title or f"{scenario.name}: affine image features (cf. the paper's Figs. 9-12)"
    return _save(_affine_axes({scenario.name: trace}, scenario, title), path, hspace=AFFINE_HSPACE)


def overlay_figure(traces: Mapping[str, AffineOverTime], scenario: Scenario, path: Path,
                   title: str | None = None) -> Path:
    """d_x, d_y, λ, φ of several runs (label → trace) on shared axes (avs compare)."""
    return _save(_affine_axes(traces, scenario, title or f"{scenario.name}: affine features, all gain sets"), path,
                 hspace=AFFINE_HSPACE)


def points_figure(trace: Trace, scenario: Scenario, path: Path, title: str | None = None) -> Path:
    fig, ax = plt.subplots(figsize=(9, 3.6))
    _shade(ax, scenario)
    for j in range(trace.point_error_px.shape[1]):
        ax.plot(trace.t_s, trace.point_error_px[:, j], lw=1.0, label=f"point {j + 1}")
    ax.axhline(scenario.tolerances.points_px, color="k", lw=0.6, ls="--", label='"back" tolerance')
    ax.set_xlabel("time [s] (shaded: target motions; hatched red: faults)")
    ax.set_ylabel(r"$\|x_i - x_{id}\|$ [px]")
    ax.set_yscale("symlog", linthresh=1.0)
    peak = float(trace.point_error_px.max()) if trace.point_error_px.size else 1.0
    ax.set_ylim(0.0, 6.0 * max(peak, scenario.tolerances.points_px))  # headroom for the legend
    ax.grid(alpha=0.3)
    ax.legend(ncol=5, fontsize=8, loc="upper right")
    fig.suptitle(title or f"{scenario.name}: image-point error")
    return _save(fig, path, hspace=0.2)


def command_overlay_figure(t_s, recorded, counterfactual: dict, joints, scenario: Scenario, path: Path,
                           title: str | None = None) -> Path:
    """Per joint: the recorded applied command (K, n) and each counterfactual one (label →
    (K', n)) over time; open loop (avs reprocess, avs compare --offline)."""
    n = recorded.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.5 * n + 1.2), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        _shade(ax, scenario)
        ax.plot(t_s, recorded[:, j], lw=1.4, color="k", label="recorded (sent)")
        for c, (label, cmd) in enumerate(counterfactual.items()):
            ax.plot(t_s[: len(cmd)], cmd[:, j], lw=0.9, color=f"C{(c + 3) % 10}", ls="--", label=label)
        ax.set_ylabel(f"{joints[j] if j < len(joints) else j} [{scenario.units.joint}]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right", ncol=3)
    axes[-1, 0].set_xlabel("time [s] (shaded: target motions)")
    fig.suptitle(title or f"{scenario.name}: applied commands per gain set (open loop)")
    return _save(fig, path)


def command_diff_figure(t_s, recorded, counterfactual, joints, scenario: Scenario, path: Path,
                        title: str | None = None) -> Path:
    """Per joint: recorded vs counterfactual commands (K, n) over time (avs reprocess)."""
    title = title or f"{scenario.name}: commands per tick, recorded vs counterfactual"
    return command_overlay_figure(t_s, recorded, {"counterfactual": counterfactual}, joints, scenario, path, title)

"""The scenario's ``faults:`` list and ``recovery:`` section (issue 11), validated at the edge.

``faults:`` says what goes wrong in the camera and the plant, each entry a mapping with a
``kind`` (the discriminator), a time window and finite, bounded numbers. ``recovery:`` says
what the pipeline does about it (each part switchable off; the defaults and why are in
:class:`RecoveryModel`). Both go into the resolved scenario, so a log says what was injected
and what the pipeline was allowed to do.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from avs_cli.experiment import expect

#: longest window, largest offsets: bounds that keep a typo from becoming a silent monster
MAX_FAULT_TIME_S = 1e5
MAX_BUMP_TRANSLATION_M = 0.2
MAX_BUMP_ROTATION_DEG = 30.0
MAX_LATENCY_FRAMES = 60
MAX_BLUR_PX = 64
MAX_FAULTS = 32


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class _Windowed(_Strict):
    """A fault active for start_s <= t < end_s (end_s omitted: to the end of the run)."""

    start_s: float = Field(0.0, ge=0.0, le=MAX_FAULT_TIME_S)
    end_s: float | None = Field(None, gt=0.0, le=MAX_FAULT_TIME_S)

    @model_validator(mode="after")
    def _ordered(self):
        if self.end_s is not None and self.end_s <= self.start_s:
            raise ValueError(f"end_s ({self.end_s}) must be after start_s ({self.start_s})")
        return self

    def window(self, duration_s: float) -> tuple[float, float]:
        return self.start_s, duration_s if self.end_s is None else self.end_s


class OcclusionFault(_Windowed):
    """Markers hidden (drawn over where the sim projects them) or an image region covered."""

    kind: Literal["occlusion"]
    markers: list[Annotated[int, Field(ge=0, le=63)]] | None = Field(None, min_length=1, max_length=64)
    #: [column, row, width, height] of the covered rectangle [px]
    region_px: tuple[Annotated[int, Field(ge=0, le=8192)], ...] | None = None
    #: grey level of the occluder [0-255] (omitted: the plate's, so a marker simply vanishes)
    grey: int | None = Field(None, ge=0, le=255)
    #: radius of the disc drawn over a marker, in marker radii (covers its anti-aliased rim)
    cover_scale: float = Field(1.5, ge=1.0, le=5.0)

    @model_validator(mode="after")
    def _one_target(self):
        if (self.markers is None) == (self.region_px is None):
            raise ValueError("an occlusion needs exactly one of markers: [i, ...] or region_px: [col, row, w, h]")
        if self.region_px is not None and (len(self.region_px) != 4 or min(self.region_px[2:]) < 1):
            raise ValueError("region_px must be [column, row, width, height] with width, height >= 1")
        return self


class NoiseFault(_Windowed):
    """Pixel noise: gaussian (``std`` grey levels) or salt_pepper (a ``rate`` of pixels 0 or 255)."""

    kind: Literal["noise"]
    model: Literal["gaussian", "salt_pepper"] = "gaussian"
    std: float = Field(0.0, ge=0.0, le=128.0)
    rate: float = Field(0.0, ge=0.0, le=0.5)

    @model_validator(mode="after")
    def _strength(self):
        if self.model == "gaussian" and self.std <= 0.0:
            raise ValueError("gaussian noise needs std > 0 (grey levels)")
        if self.model == "salt_pepper" and self.rate <= 0.0:
            raise ValueError("salt_pepper noise needs rate > 0 (a fraction of the pixels)")
        return self


class LightingFault(_Windowed):
    """I' = gain·I + offset, reached linearly over ``ramp_s`` after start_s and undone over
    ``ramp_s`` before end_s."""

    kind: Literal["lighting"]
    gain: float = Field(1.0, gt=0.0, le=10.0)
    offset: float = Field(0.0, ge=-255.0, le=255.0)
    ramp_s: float = Field(0.0, ge=0.0, le=MAX_FAULT_TIME_S)


class BlurFault(_Windowed):
    """Linear motion blur over ``length_px`` pixels at ``angle_deg`` (0: along the rows)."""

    kind: Literal["blur"]
    length_px: int = Field(ge=2, le=MAX_BLUR_PX)
    angle_deg: float = Field(0.0, ge=-360.0, le=360.0)


class DropFramesFault(_Windowed):
    """Each tick, with probability ``rate``, a frame is lost: ``mode: repeat`` (the default)
    delivers the previous frame again (the servo ticks on it); ``mode: skip`` delivers none
    (the servo sends no new command that tick and does not update its estimate)."""

    kind: Literal["drop_frames"]
    rate: float = Field(gt=0.0, le=1.0)
    mode: Literal["repeat", "skip"] = "repeat"


class LatencyFault(_Windowed):
    """The servo sees the image of ``frames`` ticks ago."""

    kind: Literal["latency"]
    frames: int = Field(ge=1, le=MAX_LATENCY_FRAMES)


class CameraBumpFault(_Strict):
    """At ``at_s`` the camera moves on its mount, for good: ``translation_m`` along the camera
    axes (x right, y down, z optical) and ``rotation_deg`` a rotation vector in the camera frame."""

    kind: Literal["camera_bump"]
    translation_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    at_s: float = Field(ge=0.0, le=MAX_FAULT_TIME_S)

    @model_validator(mode="after")
    def _bounded(self):
        if max(abs(v) for v in self.translation_m) > MAX_BUMP_TRANSLATION_M:
            raise ValueError(f"translation_m: each component at most {MAX_BUMP_TRANSLATION_M} m")
        if max(abs(v) for v in self.rotation_deg) > MAX_BUMP_ROTATION_DEG:
            raise ValueError(f"rotation_deg: each component at most {MAX_BUMP_ROTATION_DEG} deg")
        return self

    def window(self, duration_s: float) -> tuple[float, float]:
        return self.at_s, duration_s


class ActuatorFault(_Windowed):
    """A joint stuck (its increments dropped), or its increments scaled by ``gain`` and shifted
    by ``offset`` [the scenario's joint unit per tick]."""

    kind: Literal["actuator"]
    joint: Literal["S1", "S2", "S3", "E1", "E2", "W1", "W2"]
    stuck: bool = False
    gain: float = Field(1.0, ge=-10.0, le=10.0)
    offset: float = Field(0.0, ge=-10.0, le=10.0)

    @model_validator(mode="after")
    def _does_something(self):
        if not self.stuck and self.gain == 1.0 and self.offset == 0.0:
            raise ValueError("an actuator fault needs stuck: true, a gain other than 1 or an offset")
        return self


FaultModel = Annotated[
    OcclusionFault | NoiseFault | LightingFault | BlurFault | DropFramesFault | LatencyFault
    | CameraBumpFault | ActuatorFault,
    Field(discriminator="kind"),
]
FAULT_KINDS = ("occlusion", "noise", "lighting", "blur", "drop_frames", "latency", "camera_bump", "actuator")


class MonitorModel(_Strict):
    """The divergence monitor (avs_cli.core.monitor); 0 switches a criterion off."""

    enabled: bool = True
    no_points_ticks: int = Field(60, ge=1, le=100_000)
    error_growth: float = Field(3.0, ge=0.0, le=1e6)
    error_window_ticks: int = Field(60, ge=1, le=100_000)
    error_floor_px: float = Field(40.0, ge=0.0, le=1e6)
    clipped_streak_ticks: int = Field(0, ge=0, le=1_000_000)
    #: the largest |u_j| per tick [deg, whatever units.joint]; 5 deg/tick = 150 deg/s at 33 ms
    max_command_deg: float = Field(5.0, ge=0.0, le=1e6)
    max_condition: float = Field(1e6, ge=0.0, le=1e300)


class RecoveryModel(_Strict):
    """What the pipeline does about a view that goes wrong (avs_cli.core.recovery).

    Defaults: every part is on, because each one acts only once something is already wrong
    (a template lost or jumping, fewer than three points, a non-finite or ill-conditioned
    step); on a run where nothing goes wrong the loop is the paper's, bit for bit. The
    exception is the consistency check, which looks at every tick: its 6 px threshold is
    several times the largest inter-point motion mismatch of the paper's path (perspective
    and sub-pixel noise), so it does not fire there either. Setting ``consistency_px: 0``,
    ``reacquire_search_px: 0``, ``masked_features: false`` and ``monitor.enabled: false``
    gives the paper's plain loop whatever happens.
    """

    consistency_px: float = Field(6.0, ge=0.0, le=1e4)
    reacquire_search_px: int = Field(36, ge=0, le=512)
    masked_features: bool = True
    monitor: MonitorModel = Field(default_factory=MonitorModel)


def check_faults(faults, duration_s: float, n_markers: int, locked_joint: str) -> None:
    """Faults that fit the scenario: inside the run, markers that exist, a controlled joint."""
    if len(faults) > MAX_FAULTS:
        raise ValueError(f"faults: at most {MAX_FAULTS} entries, got {len(faults)}")
    for i, fault in enumerate(faults):
        start, end = fault.window(duration_s)
        if start >= duration_s or end > duration_s:
            raise ValueError(f"faults[{i}] ({fault.kind}): its window [{start}, {end}] s is not inside the run "
                             f"(duration_s = {duration_s})")
        if fault.kind == "occlusion" and fault.markers is not None and max(fault.markers) >= n_markers:
            raise ValueError(f"faults[{i}] (occlusion): marker {max(fault.markers)} does not exist "
                             f"(markers are 0..{n_markers - 1})")
        if fault.kind == "actuator" and fault.joint == locked_joint:
            raise ValueError(f"faults[{i}] (actuator): {fault.joint} is the locked joint; fault a controlled one")
        if fault.kind == "lighting" and 2 * fault.ramp_s > end - start:
            raise ValueError(f"faults[{i}] (lighting): ramp_s = {fault.ramp_s} s up and down does not fit "
                             f"its {end - start:g} s window")


# summary.json's fault sections (avs_cli.experiment.fault_metrics), named for ``expect:``
for _name, _unit, _meaning in (
    ("safe_stop.stopped", "bool", "the divergence monitor stopped the arm"),
    ("safe_stop.reason", "word", "why: none, no_points, error_growth, clipped_streak, command_limit, "
                                 "ill_conditioned, non_finite"),
    ("safe_stop.t_s", "s", "when the arm was stopped (null: never)"),
    ("recovery.lost_score_ticks", "count", "ticks with a template lost by its score"),
    ("recovery.lost_jump_ticks", "count", "ticks with a template lost by a jump (consistency)"),
    ("recovery.reacquisitions", "count", "templates found again after a loss"),
    ("recovery.hold_ticks", "count", "ticks whose command the monitor held at zero"),
    ("recovery.no_frame_ticks", "count", "ticks the camera skipped (drop_frames mode: skip): no image, no command"),
    ("recovery.nonfinite_commands", "count", "ticks with a NaN or infinite command"),
    ("faults.count", "count", "faults injected"),
    ("faults.detected", "bool", "a lost template was detected in some fault's window (+ 1 s)"),
    ("faults.max_detection_ticks", "count", "largest ticks from a fault's start to its detection"),
    ("faults.max_reacquire_ticks", "count", "largest ticks from a fault's end until every template is held"),
    ("faults.max_back_s", "s", "largest time from a fault's end until the view is back (null: one never is, "
                               "or a fault lasts to the run's end)"),
    ("faults.peak_point_error_px", "px", "largest point error from a fault's start until the view is back"),
    ("robustness.verdict", "word", "tracked, recovered, stopped or failed"),
):
    expect.register(_name, _unit, _meaning)

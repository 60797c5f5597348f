"""The scenario: a YAML file that is the whole experiment, validated once when loaded.

Everything that changes a result lives here and is embedded, fully resolved, in the log.
Conversions from the YAML's units happen here, once (to the sim's radians, to numpy arrays).
Bad input raises :class:`~avs_cli.errors.ScenarioError` with one line naming the file, the
field and what is wrong.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from avs_cli.errors import ScenarioError
from avs_cli.experiment import limits
from avs_cli.experiment.fault_models import FaultModel, RecoveryModel, check_faults
from avs_cli.experiment.inputs import regular_file
from avs_cli.experiment.validation import YamlProblem, format_errors, load_yaml, yaml_problem

#: every matrix, gain and estimator number: finite (the models refuse NaN and ±inf) and bounded
Num = Annotated[float, Field(ge=-limits.MAX_ABS_ENTRY, le=limits.MAX_ABS_ENTRY)]
Matrix = list[list[Num]]
AXIS_NAMES: dict[str, tuple[float, float, float]] = {
    # directions in the initial camera frame: x right in the image, y down, z away
    "right": (1.0, 0.0, 0.0),
    "left": (-1.0, 0.0, 0.0),
    "up": (0.0, -1.0, 0.0),
    "down": (0.0, 1.0, 0.0),
    "away": (0.0, 0.0, 1.0),
    "toward": (0.0, 0.0, -1.0),
    "optical": (0.0, 0.0, 1.0),
}
PA10_JOINT_NAMES = ("S1", "S2", "S3", "E1", "E2", "W1", "W2")


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class UnitsModel(StrictModel):
    """Units of the servo pipeline's numbers. ``joint``: unit of the joint increments u and of
    the columns of Ĵ(0); ``angle``: unit of φ in x_a."""

    joint: Literal["deg", "rad"] = "deg"
    angle: Literal["deg", "rad"] = "deg"
    #: unit of λ inside the servo: ``1`` (the paper) or ``percent`` (λ × 100, so its row of
    #: Ĵ_a, its error and its gain act on a number 100 times larger; logs keep λ in 1)
    lambda_: Literal["1", "percent"] = Field("1", alias="lambda")
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)


class CameraModel(StrictModel):
    width_px: int = Field(512, ge=limits.MIN_IMAGE_PX, le=limits.MAX_IMAGE_PX)
    height_px: int = Field(512, ge=limits.MIN_IMAGE_PX, le=limits.MAX_IMAGE_PX)
    fov_deg: float = Field(40.0, gt=1.0, lt=170.0)
    offset_m: float = Field(0.08, ge=0.0, le=limits.MAX_CAMERA_OFFSET_M)
    #: std of additive Gaussian pixel noise [grey levels], drawn from the scenario seed
    noise_std: float = Field(0.0, ge=0.0, le=limits.MAX_NOISE_STD)
    #: the image model: pybullet's tiny renderer or the projective warp of the target's texture
    #: (avs_cli.sim.warp_camera); the arm, motors and poses are pybullet's either way
    renderer: Literal["pybullet", "warp"] = "warp"


class ArmModel(StrictModel):
    start_deg: dict[str, Annotated[float, Field(ge=-limits.MAX_JOINT_DEG, le=limits.MAX_JOINT_DEG)]] = Field(
        default_factory=lambda: {"S2": 20.0, "E1": 40.0, "W1": 30.0})
    locked_joint: str = "S3"
    physics_substeps: int = Field(8, ge=1, le=1000)
    gravity: bool = True
    position_gain: float = Field(0.3, gt=0.0, le=1.0)
    velocity_scale: float = Field(1.0, gt=0.0, le=1.0)

    @field_validator("start_deg")
    @classmethod
    def _known_joints(cls, value: dict[str, float]) -> dict[str, float]:
        unknown = sorted(set(value) - set(PA10_JOINT_NAMES))
        if unknown:
            raise ValueError(f"unknown joint(s) {unknown}; the PA-10 has {list(PA10_JOINT_NAMES)}")
        return {name: float(value.get(name, 0.0)) for name in PA10_JOINT_NAMES}

    @field_validator("locked_joint")
    @classmethod
    def _known_locked(cls, value: str) -> str:
        # "none": all seven joints controlled (an option; the paper locks one, S3 by default)
        if value not in PA10_JOINT_NAMES and value != "none":
            raise ValueError(f"must be one of {', '.join(PA10_JOINT_NAMES)} or none, got {value!r}")
        return value


class MotionModel(StrictModel):
    """One target motion there and back: ``translate`` by ``amount`` metres or ``rotate`` by
    ``amount`` degrees about ``axis`` (a name or a 3-vector in the initial camera frame)."""

    kind: Literal["translate", "rotate"]
    axis: Literal["right", "left", "up", "down", "away", "toward", "optical"] | tuple[Num, Num, Num]
    amount: float
    start_s: float = Field(ge=0.0, le=limits.MAX_DURATION_S)
    end_s: float = Field(le=limits.MAX_DURATION_S)
    profile: Literal["cosine", "triangle"] = "cosine"

    @model_validator(mode="after")
    def _ordered(self) -> MotionModel:
        if self.end_s <= self.start_s:
            raise ValueError(f"end_s ({self.end_s}) must be after start_s ({self.start_s})")
        if not isinstance(self.axis, str) and np.linalg.norm(self.axis) == 0.0:
            raise ValueError("axis must not be the zero vector")
        largest, unit = ((limits.MAX_TRANSLATION_M, "m") if self.kind == "translate"
                         else (limits.MAX_ROTATION_DEG, "deg"))
        if abs(self.amount) > largest:
            raise ValueError(f"amount: a {self.kind} of {self.amount:g} {unit}; the limit is {largest:g} {unit}")
        return self

    def axis_vector(self) -> tuple[float, float, float]:
        vec = np.asarray(AXIS_NAMES[self.axis] if isinstance(self.axis, str) else self.axis, float)
        return tuple(float(v) for v in vec / np.linalg.norm(vec))


class TargetModel(StrictModel):
    distance_m: float = Field(2.0, gt=0.2, le=limits.MAX_DISTANCE_M)
    size_m: float = Field(0.5, gt=0.0, le=limits.MAX_LENGTH_M)
    marker_spacing_m: float = Field(0.3, gt=0.0, le=limits.MAX_LENGTH_M)
    marker_radius_m: float = Field(0.03, gt=0.0, le=limits.MAX_LENGTH_M)
    motions: list[MotionModel] = Field(default_factory=list, max_length=limits.MAX_MOTIONS)


class TrackerModel(StrictModel):
    template_px: int = Field(21, ge=5, le=limits.MAX_TEMPLATE_PX)
    search_px: int = Field(12, ge=1, le=limits.MAX_SEARCH_PX)
    lost_score: float = Field(40.0, gt=0.0, le=limits.MAX_ABS_ENTRY)
    subpixel: bool = True
    n_markers: int = Field(4, ge=3, le=limits.MAX_MARKERS)
    dark_threshold: int = Field(100, ge=1, le=254)
    min_marker_area_px: int = Field(8, ge=1, le=limits.MAX_IMAGE_PX**2)

    @field_validator("template_px")
    @classmethod
    def _odd(cls, value: int) -> int:
        if value % 2 == 0:
            raise ValueError(f"must be odd (a centred template), got {value}")
        return value


class FeaturesModel(StrictModel):
    origin: Literal["desired_centroid", "image_centre", "pixel_origin"] = "desired_centroid"


class EstimatorModel(StrictModel):
    """Eq. (4). ``rho_a``/``rho_x``: ρ_i for the rows of Ĵ_a (1 or 4 values) and Ĵ_x (1 or m
    values); ``W0``: W_i(0) = W0·I; ``kind``: fixed W (Broyden-type) or rls (covariance)."""

    kind: Literal["fixed", "rls"] = "fixed"
    rho_a: Num | list[Num] = 1.0
    rho_x: Num | list[Num] = 1.0
    W0: float = Field(1.0, gt=0.0, le=limits.MAX_ABS_ENTRY)
    min_command_norm: float = Field(0.0, ge=0.0, le=limits.MAX_ABS_ENTRY)


class ExcitationModel(StrictModel):
    """A deterministic probing signal added to the command until ``until_s``
    (avs_cli.core.controller.excitation): ``amplitude_deg`` per tick and joint."""

    amplitude_deg: float = Field(gt=0.0, le=10.0)
    until_s: float = Field(gt=0.0, le=limits.MAX_DURATION_S)


class ControllerModel(StrictModel):
    """The control law and its numbers (see avs_cli.core.controller). Study options (never the
    defaults): ``law: oracle_ibvs`` (calibrated IBVS with the simulation's TRUE J_x: a ground-
    truth baseline), ``J_a0: from_J_x0`` (Ĵ_a(0) = M Ĵ_x(0), the equal initialisation),
    ``k_r: joint_limit_avoidance`` (k_r the joint-limit gradient, gain ``k_r_gain``),
    ``excitation``."""

    law: Literal["eq5", "eq13", "eq14", "oracle_ibvs"] = "eq14"
    J_a0: Matrix | Literal["from_J_x0"]
    J_x0: Matrix
    K_a: Num | list[Num] | Matrix = Field(default_factory=lambda: [0.03, 0.03, 0.8, 1.5])
    K_x: Num | list[Num] | Matrix = 0.001
    k_r: list[Num] | Literal["joint_limit_avoidance"] | None = None
    k_r_gain: float = Field(1.0, gt=0.0, le=limits.MAX_ABS_ENTRY)
    excitation: ExcitationModel | None = None
    rcond: float = Field(1e-6, gt=0.0, lt=1.0)
    null_damping: float = Field(0.0, ge=0.0, le=limits.MAX_ABS_ENTRY)
    rate_limit: float = Field(0.0, ge=0.0, le=limits.MAX_ABS_ENTRY)
    limit_mode: Literal["scale", "clip"] = "scale"


class ToleranceModel(StrictModel):
    """When is the view "back": thresholds used by the metrics (summary.json)."""

    d_px: float = Field(2.0, gt=0.0, le=limits.MAX_ABS_ENTRY)
    lambda_: float = Field(0.01, gt=0.0, le=limits.MAX_ABS_ENTRY, alias="lambda")
    phi_deg: float = Field(0.5, gt=0.0, le=limits.MAX_ABS_ENTRY)
    points_px: float = Field(5.0, gt=0.0, le=limits.MAX_ABS_ENTRY)
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)


class LogModel(StrictModel):
    """``format``: plain MCAP, a ROS 2 bag directory or a ROS 1 .bag; ``storage``: the ROS 2
    bag's storage plugin (ignored by the other formats)."""

    format: Literal["mcap", "rosbag2", "rosbag1"] = "mcap"
    storage: Literal["mcap", "sqlite3"] = "mcap"
    start_epoch_ns: int = Field(1_700_000_000_000_000_000, ge=0, le=limits.MAX_EPOCH_NS)


class Scenario(StrictModel):
    """A whole experiment. See the README's scenario reference for every field."""

    # first character not a dot: "..", "." or ".x" would leave results/ or hide the run
    name: str = Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$", max_length=limits.MAX_NAME_CHARS)
    description: str = Field("", max_length=limits.MAX_DESCRIPTION_CHARS)
    seed: int = Field(0, ge=0, le=limits.MAX_SEED)
    duration_s: float = Field(gt=0.0, le=limits.MAX_DURATION_S)
    period_s: float = Field(0.033, ge=limits.MIN_PERIOD_S, le=limits.MAX_PERIOD_S)
    units: UnitsModel = Field(default_factory=UnitsModel)
    camera: CameraModel = Field(default_factory=CameraModel)
    arm: ArmModel = Field(default_factory=ArmModel)
    target: TargetModel = Field(default_factory=TargetModel)
    tracker: TrackerModel = Field(default_factory=TrackerModel)
    features: FeaturesModel = Field(default_factory=FeaturesModel)
    estimator: EstimatorModel = Field(default_factory=EstimatorModel)
    controller: ControllerModel
    tolerances: ToleranceModel = Field(default_factory=ToleranceModel)
    log: LogModel = Field(default_factory=LogModel)
    #: what goes wrong in the camera and the plant (avs_cli.experiment.fault_models)
    faults: list[FaultModel] = Field(default_factory=list)
    #: what the pipeline does about a view that goes wrong (each part switchable off)
    recovery: RecoveryModel = Field(default_factory=RecoveryModel)
    #: what the run must show, one line each (avs_cli.experiment.expect); none: no pass/fail verdict
    expect: list[str] = Field(default_factory=list)

    @property
    def n_joints(self) -> int:
        return len(PA10_JOINT_NAMES) - (0 if self.arm.locked_joint == "none" else 1)

    @property
    def n_ticks(self) -> int:
        return int(round(self.duration_s / self.period_s))

    @model_validator(mode="after")
    def _shapes(self) -> Scenario:
        check_servo_shapes(self.controller, self.estimator, self.n_joints, 2 * self.tracker.n_markers,
                           extendable=self.arm.locked_joint == "none")
        for i, motion in enumerate(self.target.motions):
            if motion.end_s > self.duration_s:
                raise ValueError(
                    f"target.motions[{i}]: ends at {motion.end_s} s, after the run ends "
                    f"(duration_s = {self.duration_s})"
                )
        if self.n_ticks < 2:
            raise ValueError(f"duration_s = {self.duration_s} is less than two periods")
        check_faults(self.faults, self.duration_s, self.tracker.n_markers, self.arm.locked_joint)
        check_budget(self)
        return self

    # ---- conversions at the edge -------------------------------------------------------
    def K_a_matrix(self) -> np.ndarray:
        return gain_matrix("controller.K_a", self.controller.K_a, 4)

    def K_x_matrix(self) -> np.ndarray:
        return gain_matrix("controller.K_x", self.controller.K_x, 2 * self.tracker.n_markers)


def check_budget(s: Scenario) -> None:
    """Refuse a run that would not fit in time or on disk, or whose search window does not
    fit in the image (ValueError naming the fields, with the estimate and the limit)."""
    ticks = s.duration_s / s.period_s
    if ticks > limits.MAX_TICKS:
        raise ValueError(
            f"duration_s: duration_s / period_s = {ticks:.3g} ticks; the limit is {limits.MAX_TICKS:.3g} "
            "(limits.MAX_TICKS): shorten the run or lengthen the period"
        )
    size = limits.estimated_log_bytes(s.n_ticks, s.camera.width_px, s.camera.height_px)
    if size > limits.MAX_LOG_BYTES:
        raise ValueError(
            f"duration_s: the log would take about {limits.human_bytes(size)} on disk ({s.n_ticks} ticks of "
            f"{s.camera.width_px}x{s.camera.height_px} images); the limit is "
            f"{limits.human_bytes(limits.MAX_LOG_BYTES)} "
            "(limits.MAX_LOG_BYTES)"
        )
    window = s.tracker.template_px + 2 * s.tracker.search_px
    side = min(s.camera.width_px, s.camera.height_px)
    if window > side:
        raise ValueError(
            f"tracker.search_px: template_px + 2 x search_px = {window} px does not fit in the "
            f"{s.camera.width_px}x{s.camera.height_px} image"
        )


def check_servo_shapes(c: ControllerModel, e: EstimatorModel, n: int, m: int, extendable: bool = False) -> None:
    """The controller's and estimator's numbers fit n controlled joints and m point
    coordinates (ValueError naming the field otherwise). ``extendable`` (seven joints): Ĵ(0)
    may also have n - 1 columns, extended by :func:`seven_joint_columns`."""
    if extendable and len(c.J_x0) and len(c.J_x0[0]) == n - 1:
        n_given = n - 1
    else:
        n_given = n
    if c.J_a0 != "from_J_x0":
        check_matrix("controller.J_a0", c.J_a0, (4, n_given))
    check_matrix("controller.J_x0", c.J_x0, (m, n_given))
    gain_matrix("controller.K_a", c.K_a, 4)
    gain_matrix("controller.K_x", c.K_x, m)
    if isinstance(c.k_r, list) and len(c.k_r) != n:
        raise ValueError(f"controller.k_r: needs {n} values (one per controlled joint), got {len(c.k_r)}")
    _per_row("estimator.rho_a", e.rho_a, 4, e.kind)
    _per_row("estimator.rho_x", e.rho_x, m, e.kind)


def seven_joint_columns(J: np.ndarray) -> np.ndarray:
    """Ĵ(0) of the six unlocked joints (S1 S2 E1 E2 W1 W2) extended to all seven (the
    ``arm.locked_joint: none`` option): S3's column starts as a copy of S1's. The rule: at
    S2 = 0 the S1 and S3 axes coincide, and at the start pose (S2 = 20°) they are 20° apart,
    so S1's column is the nearest guess of S3's that needs no kinematics; eq. (4) corrects it
    once S3 moves."""
    J = np.asarray(J, float)
    return np.insert(J, PA10_JOINT_NAMES.index("S3"), J[:, 0], axis=1)


def check_matrix(name: str, value: Matrix, shape: tuple[int, int]) -> None:
    rows = len(value)
    cols = {len(r) for r in value}
    if rows != shape[0] or cols != {shape[1]}:
        got = f"{rows}x{sorted(cols)[0]}" if len(cols) == 1 else f"{rows} rows of lengths {sorted(cols)} (ragged)"
        raise ValueError(f"{name}: must be {shape[0]}x{shape[1]}, got {got}")


def gain_matrix(name: str, value: Any, size: int) -> np.ndarray:
    if isinstance(value, (list, tuple)) and any(isinstance(r, (list, tuple)) for r in value):
        check_matrix(name, value, (size, size))  # a ragged matrix: say so, with the field
    arr = np.asarray(value, float)
    if arr.ndim == 0:
        K = float(arr) * np.eye(size)
    elif arr.ndim == 1 and arr.shape == (size,):
        K = np.diag(arr)
    elif arr.shape == (size, size):
        K = arr
    else:
        raise ValueError(f"{name}: must be a number, {size} values or a {size}x{size} matrix, got shape {arr.shape}")
    eig = np.linalg.eigvalsh(0.5 * (K + K.T))
    if np.min(eig) <= 0.0:
        raise ValueError(f"{name}: must be positive definite (all gains > 0)")
    return K


def _per_row(name: str, value: Any, size: int, kind: str) -> None:
    arr = np.atleast_1d(np.asarray(value, float))
    if arr.shape not in ((1,), (size,)):
        raise ValueError(f"{name}: needs 1 or {size} values, got {arr.size}")
    if np.any(arr <= 0.0):
        raise ValueError(f"{name}: rho must be > 0")
    if kind == "rls" and np.any(arr > 1.0):
        raise ValueError(f"{name}: an rls forgetting factor must be in (0, 1]")


# ---- loading and overrides ------------------------------------------------------------

_SET_RE = re.compile(r"^([A-Za-z_][\w]*(?:\[\d+\])*(?:\.[A-Za-z_][\w]*(?:\[\d+\])*)*)=(.*)$", re.S)
_PART_RE = re.compile(r"^([A-Za-z_]\w*)((?:\[\d+\])*)$")


def apply_override(raw: dict[str, Any], assignment: str) -> None:
    """Apply ``a.b[i]=value`` (value parsed as YAML) to the raw scenario mapping in place."""
    match = _SET_RE.match(assignment.strip())
    if not match:
        raise ScenarioError(f"--set {assignment!r}: expected KEY.PATH=VALUE, e.g. controller.K_a='[0.05,0.05,0.8,1.5]'")
    path, text = match.group(1), match.group(2)
    try:
        value = load_yaml(text)
    except (yaml.YAMLError, YamlProblem) as exc:
        raise ScenarioError(f"--set {path}: the value is {yaml_problem(exc)}") from None
    parts = path.split(".")
    node: Any = raw
    for depth, part in enumerate(parts):
        name, brackets = _PART_RE.match(part).groups()  # type: ignore[union-attr]
        indices = [int(i) for i in re.findall(r"\d+", brackets)]
        last = depth == len(parts) - 1
        if not isinstance(node, dict):
            raise ScenarioError(f"--set {path}: {'.'.join(parts[:depth])} is not a mapping")
        if not indices:
            if last:
                node[name] = value
            else:
                node = node.setdefault(name, {})
            continue
        holder, key, where = node, name, name
        for index in indices:
            seq = holder.get(key) if isinstance(holder, dict) else holder[key]
            if not isinstance(seq, list) or index >= len(seq):
                raise ScenarioError(f"--set {path}: {where} has no element [{index}]")
            holder, key, where = seq, index, f"{where}[{index}]"
        if last:
            holder[key] = value
        else:
            node = holder[key]


def format_validation_error(source: str, exc: ValidationError, overrides: Sequence[str] = (),
                            model: type[BaseModel] | None = None) -> str:
    """One line in the scenario's words (see avs_cli.experiment.validation); a problem a
    ``--set`` in ``overrides`` put there is blamed on that ``--set``."""
    return format_errors(source, exc, model or Scenario, overrides)


def scenario_from_mapping(raw: Any, source: str = "<scenario>", overrides: Sequence[str] = ()) -> Scenario:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario is a YAML mapping, got {type(raw).__name__}")
    try:
        scenario = Scenario.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(source, exc, overrides)) from None
    from avs_cli.experiment.expect import for_scenario  # expect reads phases, which read Scenario

    for_scenario(scenario, source)
    return scenario


def load_raw(path: Path, what: str = "scenario") -> dict[str, Any]:
    """The YAML mapping in ``path`` (a ``what`` file: scenario, gain, setup); ScenarioError
    (one line) for a missing or non-regular file, unreadable text, bad or duplicate-key YAML."""
    regular_file(Path(path), what)  # before opening: a FIFO would block the read forever
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the {what} ({exc.__class__.__name__})") from None
    try:
        raw = load_yaml(text)
    except (yaml.YAMLError, YamlProblem) as exc:
        raise ScenarioError(f"{path}: {yaml_problem(exc)}") from None
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: a {what} file is a YAML mapping, got {type(raw).__name__}")
    return raw


def load_scenario(path: Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load, apply ``--set`` overrides and validate; one ScenarioError line on bad input."""
    raw = load_raw(path)
    for assignment in overrides:
        apply_override(raw, assignment)
    return scenario_from_mapping(raw, str(path), overrides)


def scenario_from_yaml(text: str, source: str = "<embedded scenario>") -> Scenario:
    try:
        raw = load_yaml(text)
    except (yaml.YAMLError, YamlProblem) as exc:
        raise ScenarioError(f"{source}: {yaml_problem(exc)}") from None
    return scenario_from_mapping(raw, source)


def resolved_yaml(scenario: Scenario) -> str:
    """The fully resolved scenario (every default filled in) as YAML."""
    data = scenario.model_dump(mode="json", by_alias=True)
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


#: libyaml's safe loader where PyYAML was built with it: the same constructors and resolver as
#: ``yaml.SafeLoader`` (so the same data), its scanner and parser in C
_FAST_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_resolved_yaml(text: str) -> Any:
    """What ``yaml.safe_load`` makes of a text :func:`resolved_yaml` wrote (a log's embedded
    scenario), parsed ~7x faster (2 against 15 ms for the paper's) where libyaml is there. A
    scenario file a user wrote goes through :func:`~.validation.load_yaml` instead (duplicate
    keys, size limits)."""
    return yaml.load(text, Loader=_FAST_SAFE_LOADER)

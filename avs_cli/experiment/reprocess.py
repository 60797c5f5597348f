"""The offline driver: a recorded log's images through the servo step again, open loop.

``avs reprocess LOG --set ...`` answers "what would these parameters have *commanded* at each
recorded view?". The camera did not move differently, so the estimator (eq. (4)) is fed the
*recorded* applied command u_applied(k-1) (what really moved the robot), and the commands
the changed controller computes are counterfactual: never sent, and the views that follow
them are the recorded ones, not the ones they would have produced.

What each result depends on (written into ``diff.json`` as ``depends_on``):

- images only (given the tracker and feature parameters): ``points``, ``points_desired``,
  ``tracker_scores``, ``tracker_lost``, ``affine``, ``affine_valid``;
- images + the recorded applied commands (+ estimator parameters): ``J_a_hat``, ``J_x_hat``,
  ``estimator_skipped`` — the estimate along the recorded path, not a counterfactual one;
- counterfactual: ``command``, ``command_applied``.

Outputs in the output folder: a new log in the format of the recorded one (``reprocess.mcap``,
``reprocess_rosbag2/`` with the recorded bag's storage, or ``reprocess.bag``) holding every
recorded tick unchanged (its messages' bytes copied, ``/avs/step`` the recorded step; the
recording's ``/robot_description`` once and every ``/tf_static`` at its own stamp (a camera
bump writes a second one mid-log, the new mount), copied likewise, where it has them: a log
written without a scene, e.g. before these topics existed, gives a re-run log without them)
plus the re-run's step at each tick's stamp on ``/reprocess/step`` (:data:`REPROCESS_STEP_TOPIC`; read it
with :func:`avs_cli.logio.reader.read_steps`); its ``/avs/scenario`` is the re-run's resolved
scenario and, where the format has metadata (MCAP, ROS 2 bag), ``reprocess_of``,
``reprocess_mode`` and ``reprocess_overrides`` say what it is. Also ``scenario.yaml`` (the
re-run's resolved scenario), ``diff.json`` and ``diff.png`` (recorded vs counterfactual applied
commands).

Only servo parameters can change offline (``OFFLINE_SECTIONS``): the camera, arm, target,
timing and units are fixed by the recording.

``reprocess`` calls :func:`~avs_cli.core.step.servo_step` itself, so an unchanged scenario
reproduces every recorded ``/avs/step`` field bit for bit (tested for eq5, eq13, eq14).
``reprocess_many`` decodes the log once and tracks once per distinct tracker configuration
(:func:`~avs_cli.core.step.track_image`), then runs features → estimator → controller per
parameter set (:func:`~avs_cli.core.step.servo_update`): the two halves ``servo_step`` is made
of, so each set's steps equal a single ``reprocess`` bit for bit (tested).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
from collections.abc import Callable, Iterable, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from avs_cli import __version__
from avs_cli.core import tracker as trk
from avs_cli.core.estimator import initial_estimator
from avs_cli.core.records import ServoStep
from avs_cli.core.step import (
    NO_FRAME,
    ServoParams,
    ServoState,
    initial_state,
    servo_no_frame,
    servo_step,
    servo_update,
    track_image,
)
from avs_cli.errors import AvsError, LogError, ScenarioError
from avs_cli.experiment import build, offline_batch
from avs_cli.experiment.metrics import phases
from avs_cli.experiment.scenario import (
    Scenario,
    apply_override,
    load_resolved_yaml,
    resolved_yaml,
    scenario_from_mapping,
)
from avs_cli.logio import reader
from avs_cli.logio.frames import ServoFrame, read_servo_frames
from avs_cli.logio.reader import LogFormat
from avs_cli.logio.records import Tick
from avs_cli.logio.safe_io import check_apart, create_run_folder, write_atomic

#: Top-level scenario sections an offline re-run may change; the rest is fixed by the recording.
OFFLINE_SECTIONS = ("controller", "estimator", "tracker", "features", "tolerances")
#: Metadata keys of a reprocess log.
REPROCESS_OF_KEY = "reprocess_of"
REPROCESS_MODE_KEY = "reprocess_mode"
REPROCESS_OVERRIDES_KEY = "reprocess_overrides"
#: The topic of the re-run's steps, next to the recorded /avs/step in a reprocess log.
REPROCESS_STEP_TOPIC = "/reprocess/step"
#: Recorded log's format → the reprocess log's name in the output folder (same format).
REPROCESS_LOG_NAMES: dict[str, str] = {
    "mcap": "reprocess.mcap",
    "rosbag2": "reprocess_rosbag2",
    "rosbag1": "reprocess.bag",
}
OPEN_LOOP = (
    "open loop: recorded images, estimator fed the recorded applied commands; "
    "command and command_applied are counterfactual (never sent to the robot)"
)
DEPENDS_ON = {
    "images only (tracker + feature parameters)": [
        "points", "points_desired", "tracker_scores", "tracker_lost", "affine", "affine_valid",
    ],
    "images + recorded applied commands (estimator parameters)": [
        "J_a_hat", "J_x_hat", "estimator_skipped",
    ],
    "counterfactual (never sent to the robot)": ["command", "command_applied"],
}
STEP_FIELDS = tuple(f.name for f in dataclasses.fields(ServoStep))
#: an open-loop command this large (joint units per tick) marks the parameter set as diverged
DIVERGED_COMMAND = 1e6


# ---- the recorded run and the re-run's scenario -------------------------------------------


def check_offline_override(assignment: str) -> None:
    """Refuse an override the recording fixes (camera, arm, target, timing, units, seed)."""
    section = assignment.strip().split("=", 1)[0].split(".", 1)[0].split("[", 1)[0]
    if section not in OFFLINE_SECTIONS:
        raise ScenarioError(
            f"--set {assignment!r}: {section} is fixed by the recording; offline only "
            f"{', '.join(OFFLINE_SECTIONS)} can change (use avs compare for a closed-loop re-run)"
        )


def recorded_scenario(log: Path) -> tuple[str, Scenario]:
    """The log's embedded, resolved scenario (its YAML text and the validated scenario)."""
    text = reader.read_scenario_yaml(log)
    return text, scenario_with_overrides(text, (), f"{log} (embedded scenario)")


def scenario_with_overrides(
    yaml_text: str, overrides: Iterable[str], source: str, parsed: object = None
) -> Scenario:
    """The embedded scenario with ``--set`` overrides, through the same validation as ``avs run``.

    ``parsed``: ``yaml_text`` already parsed (a copy is changed), so that many override sets
    parse the scenario once."""
    if parsed is not None:
        raw = copy.deepcopy(parsed)
    else:
        try:
            raw = load_resolved_yaml(yaml_text)
        except yaml.YAMLError:
            raise ScenarioError(f"{source}: not valid YAML") from None
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario is a YAML mapping, got {type(raw).__name__}")
    overrides = list(overrides)
    for assignment in overrides:
        check_offline_override(assignment)
        apply_override(raw, assignment)
    return scenario_from_mapping(raw, source, overrides)  # a bad --set value is blamed on that --set


def check_offline_law(scenario: Scenario, source: str) -> None:
    """Refuse the study options an offline re-run cannot honour (one line): the oracle law needs
    the plant's true J_x at the re-run's own poses, and the joint-limit k_r the re-run's own
    joint angles; a log holds only the recorded run's."""
    if scenario.controller.law == "oracle_ibvs":
        raise ScenarioError(f"{source}: controller.law oracle_ibvs uses the plant's true Jacobian, "
                            "which a log cannot give for a re-run's poses; run it live with avs run")
    if scenario.controller.k_r == "joint_limit_avoidance":
        raise ScenarioError(f"{source}: controller.k_r joint_limit_avoidance needs the joint angles of the "
                            "re-run's own motion, which a log does not have; run it live with avs run")


def _check_not_a_reprocess_log(log: Path) -> None:
    try:
        metadata = reader.read_metadata(log)
        # ROS 1 bags have no metadata record: their re-run topic tells
        rerun = REPROCESS_OF_KEY in metadata or (
            reader.log_format(log) == "rosbag1"
            and reader.summarize(log).count(REPROCESS_STEP_TOPIC) > 0
        )
    except LogError:
        return  # not every log has our metadata record; read_ticks judges the rest
    if rerun:
        source = metadata.get(REPROCESS_OF_KEY, "a recorded log")
        raise LogError(
            f"{log} is itself an open-loop re-run of {source}: its applied "
            "commands were never sent; reprocess the recorded log instead"
        )


def _reprocess_log_format(log: Path) -> tuple[LogFormat, str]:
    """The recorded log's format and, for a ROS 2 bag, its storage ("mcap" or "sqlite3")."""
    fmt = reader.log_format(log)
    storage = "sqlite3" if fmt == "rosbag2" and any(Path(log).glob("*.db3")) else "mcap"
    return fmt, storage


def _is_truncated(log: Path) -> bool:
    try:
        return reader.is_truncated(log)
    except (AvsError, AttributeError):  # a format without the notion: trust read_ticks
        return False


# ---- differences ------------------------------------------------------------------------


def _bits(value: object) -> bytes:
    arr = np.ascontiguousarray(value)
    return arr.dtype.str.encode() + repr(arr.shape).encode() + arr.tobytes()


def _field_equal(recorded: object, new: object) -> bool:
    if isinstance(recorded, np.ndarray) or isinstance(new, np.ndarray):
        rec = np.asarray(recorded)
        return _bits(rec) == _bits(np.asarray(new, dtype=rec.dtype)) and np.asarray(new).shape == rec.shape
    return recorded == new


def _max_abs(recorded: object, new: object) -> float | None:
    rec, cur = np.asarray(recorded, float), np.asarray(new, float)
    if rec.shape != cur.shape:
        return None
    delta = np.abs(rec - cur)
    delta = delta[np.isfinite(delta)]
    return float(delta.max()) if delta.size else 0.0


def _stacked_difference(
    name: str, recorded: Sequence[ServoStep], new: Sequence[ServoStep]
) -> dict | None:
    """:func:`step_differences` for one field, all ticks at once; None when the field's values
    are not equal-shaped numeric arrays in both (then the per-tick comparison decides)."""
    a0, b0 = getattr(recorded[0], name), getattr(new[0], name)
    if not (isinstance(a0, np.ndarray) and isinstance(b0, np.ndarray)) or a0.dtype.kind not in "fiub":
        return None
    rec_values = [getattr(s, name) for s in recorded]
    cur_values = [getattr(s, name) for s in new]
    values = rec_values + cur_values
    if {type(v) for v in values} == {np.ndarray} and {v.shape for v in values} == {a0.shape} \
            and {v.dtype for v in values} == {a0.dtype}:
        # the common case, one dtype and shape throughout: every tick's bytes in one string each
        rec_bytes = b"".join([v.tobytes() for v in rec_values])
        if rec_bytes == b"".join([v.tobytes() for v in cur_values]):
            return {"ticks_differing": 0, "first_differing_step": None, "max_abs_difference": 0.0}
    try:
        rec = np.stack(rec_values)
        cur = np.stack([np.asarray(v) for v in cur_values])
    except ValueError:  # ragged: shapes vary between ticks
        return None
    if rec.shape != cur.shape:
        return None
    cur_cast = np.ascontiguousarray(cur, dtype=rec.dtype).reshape(len(rec), -1)
    rec_flat = np.ascontiguousarray(rec).reshape(len(rec), -1)
    # bit for bit, per tick (NaN equals NaN, -0.0 differs from 0.0), as _field_equal
    differs = np.any(rec_flat.view(np.uint8).reshape(len(rec), -1) != cur_cast.view(np.uint8).reshape(len(rec), -1),
                     axis=1) if rec_flat.size else np.zeros(len(rec), bool)
    steps = [s.step for s in recorded]
    first = steps[int(np.argmax(differs))] if differs.any() else None
    largest = 0.0
    if differs.any() and rec.dtype.kind != "b":
        delta = np.abs(rec_flat[differs].astype(float) - cur.reshape(len(rec), -1)[differs].astype(float))
        delta = delta[np.isfinite(delta)]
        largest = float(delta.max()) if delta.size else 0.0
    return {"ticks_differing": int(differs.sum()), "first_differing_step": first, "max_abs_difference": largest}


#: plain scalar field types that ``==`` compares exactly (a float NaN never equals itself, as in
#: _field_equal's ``recorded == new``)
_SCALARS = frozenset({bool, int, float, str})


def step_differences(recorded: Sequence[ServoStep], new: Sequence[ServoStep]) -> dict[str, dict]:
    """Per ServoStep field: ticks where it is not bit-identical, first such tick, largest |Δ|.

    Equal-shaped numeric arrays are compared for all ticks at once; other fields tick by tick.
    """
    out: dict[str, dict] = {}
    count = min(len(recorded), len(new))
    recorded, new = recorded[:count], new[:count]
    for name in STEP_FIELDS:
        stacked = _stacked_difference(name, recorded, new) if count else None
        if stacked is not None:
            out[name] = stacked
            continue
        rec_values, new_values = [getattr(s, name) for s in recorded], [getattr(s, name) for s in new]
        if all(type(a) in _SCALARS and type(a) is type(b) and a == b for a, b in zip(rec_values, new_values)):
            out[name] = {"ticks_differing": 0, "first_differing_step": None, "max_abs_difference": 0.0}
            continue  # every tick equal (as _field_equal says of two plain scalars of one type)
        differing, largest, first = 0, 0.0, None
        comparable = True
        for rec, cur in zip(recorded, new):
            a, b = getattr(rec, name), getattr(cur, name)
            if _field_equal(a, b):
                continue
            differing += 1
            first = rec.step if first is None else first
            if isinstance(a, (bool, int, str, np.bool_)) and not isinstance(a, np.ndarray):  # counted only
                continue
            m = _max_abs(a, b)
            if m is None:
                comparable = False
            else:
                largest = max(largest, m)
        out[name] = {
            "ticks_differing": differing,
            "first_differing_step": first,
            "max_abs_difference": largest if comparable else None,
        }
    return out


def command_differences(
    recorded: np.ndarray, new: np.ndarray, t_s: np.ndarray, scenario: Scenario, joints: Sequence[str]
) -> dict:
    """RMS and peak of (counterfactual - recorded) per joint, over the run and per phase."""

    def block(sel: np.ndarray) -> dict:
        d = new[sel] - recorded[sel]
        return {
            "rms": {j: float(v) for j, v in zip(joints, np.sqrt(np.mean(d**2, axis=0)))},
            "peak": {j: float(v) for j, v in zip(joints, np.max(np.abs(d), axis=0))},
        }

    result = {"whole_run": block(np.ones(t_s.shape, bool)), "phases": []}
    for ph in phases(scenario):
        sel = (t_s >= ph.start_s) & (t_s < ph.end_s)
        if np.any(sel):
            result["phases"].append({"name": ph.name, "start_s": ph.start_s, "end_s": ph.end_s, **block(sel)})
    return result


# ---- one re-run -------------------------------------------------------------------------


@dataclass(frozen=True)
class ReprocessResult:
    out_dir: Path
    log_path: Path | None
    diff: dict
    recorded: tuple[ServoStep, ...] = field(repr=False)
    steps: tuple[ServoStep, ...] = field(repr=False)
    t_s: np.ndarray = field(repr=False)

    @property
    def identical(self) -> bool:
        return bool(self.diff["identical"])


def default_out_dir(log: Path, overrides: Sequence[str]) -> Path:
    """``<log folder>/reprocess-<8 hex of the overrides>`` (``reprocess-unchanged`` without)."""
    if not overrides:
        return log.parent / "reprocess-unchanged"
    digest = hashlib.sha1("\n".join(overrides).encode()).hexdigest()[:8]
    return log.parent / f"reprocess-{digest}"


def _stop_note(truncated: bool, read: int, expected: int, period_s: float, stopped: str | None) -> str | None:
    if stopped:
        return stopped
    if truncated:
        return (f"the log is truncated: re-ran the {read} readable ticks of {expected} "
                f"(stopped at t = {max(read - 1, 0) * period_s:.3f} s, its last whole chunk)")
    return None


def reprocess(
    log: Path,
    overrides: Sequence[str] = (),
    out_dir: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    write_log: bool = True,
    figure: bool | None = None,
    force: bool = False,
) -> ReprocessResult:
    """Re-run the recorded images of ``log`` (see :func:`_reprocess_in`) into ``out_dir``: a
    new or empty folder apart from the log, locked while written (``force``: an existing one
    is replaced when done; :func:`~avs_cli.logio.safe_io.create_run_folder`). A re-run needs
    every tick: a log with a damaged chunk is refused, and a failed re-run leaves nothing."""
    log = Path(log)
    out_dir = Path(out_dir) if out_dir is not None else default_out_dir(log, overrides)
    check_apart(out_dir, [log], "--out")
    with create_run_folder(out_dir, force, keep_on_error=False) as folder:
        result = _reprocess_in(log, overrides, folder.work, progress, write_log, figure)
    log_path = None if result.log_path is None else folder.path / result.log_path.name
    return dataclasses.replace(result, out_dir=folder.path, log_path=log_path)


def _reprocess_in(
    log: Path,
    overrides: Sequence[str],
    out_dir: Path,
    progress: Callable[[int, int], None] | None,
    write_log: bool,
    figure: bool | None,
) -> ReprocessResult:
    """Re-run the recorded images of ``log`` through ``servo_step`` with ``overrides``.

    Writes the reprocess log (unless ``write_log`` is False: the recorded ticks unchanged plus
    ``/reprocess/step``, in the recorded log's format, see the module docstring), scenario.yaml,
    diff.json and diff.png (``figure``; None: with the log only, since drawing it costs more
    than the re-run). Without the log only the images and the recorded steps are decoded
    (:func:`~avs_cli.logio.frames.read_servo_frames`).
    """
    if figure is None:
        figure = write_log
    log = Path(log)
    _check_not_a_reprocess_log(log)
    recorded_yaml, rec_scenario = recorded_scenario(log)
    scenario = scenario_with_overrides(recorded_yaml, overrides, f"{log} (embedded scenario)")
    check_offline_law(scenario, f"{log} (embedded scenario)")
    params = build.servo_params(scenario)
    yaml_text = resolved_yaml(scenario)
    write_atomic(out_dir / "scenario.yaml", yaml_text)
    fmt, storage = _reprocess_log_format(log)
    log_path = out_dir / REPROCESS_LOG_NAMES[fmt] if write_log else None
    metadata = {
        "scenario_yaml": yaml_text,
        "avs_version": __version__,
        "scenario_name": scenario.name,
        REPROCESS_OF_KEY: log.name,
        REPROCESS_MODE_KEY: OPEN_LOOP,
        REPROCESS_OVERRIDES_KEY: json.dumps(list(overrides)),
    }
    recorded: list[ServoStep] = []
    steps: list[ServoStep] = []
    stamps: list[int] = []
    joints: tuple[str, ...] = ()
    stopped: str | None = None
    n_expected = rec_scenario.n_ticks
    sink = None
    if log_path is not None:
        # the recording's /tf_static (every one: a bump's lands at its stamp) and
        # /robot_description, bytes unchanged, as a live log has them
        latched = reader.read_scene_messages(log)
        from avs_cli.logio.sinks import open_sink  # the writers load only when a log is written

        sink = open_sink(fmt, log_path, metadata, storage, latched=latched)
    with sink if sink is not None else nullcontext():
        state: ServoState | None = None
        applied_prev: np.ndarray | None = None
        frames = reader.read_recorded_ticks(log, complete=True) if sink is not None else read_servo_frames(log)
        for k, recorded_tick in enumerate(frames):
            # a RecordedTick (its messages are copied into the new log) or a ServoFrame
            tick = recorded_tick.tick if sink is not None else recorded_tick
            if tick.servo.step != k:
                raise LogError(f"{log}: tick {k} holds servo step {tick.servo.step}; the log has a gap")
            if state is None:
                joints = tick.controlled_joints
                _check_dimensions(log, tick, params)
                state = initial_state(np.asarray(tick.image), params)
            no_frame = tick.servo.skip_reason == NO_FRAME  # the camera skipped the tick
            try:
                if no_frame:
                    state, step = servo_no_frame(state, params)
                else:
                    state, step = servo_step(state, tick.image, params, applied_prev)
            except (np.linalg.LinAlgError, FloatingPointError, ValueError) as error:
                stopped = f"the re-run stopped at step {k}: {error.__class__.__name__}: {error}"
                break
            recorded.append(tick.servo)
            steps.append(step)
            stamps.append(tick.stamp_ns)
            if not no_frame:  # as live: the next image's update takes the last sent increment
                applied_prev = tick.servo.command_applied
            if sink is not None:
                # the recorded messages' bytes as they are: no re-encoding, nothing changed
                sink.write_recorded(recorded_tick.messages)
                sink.write_step(REPROCESS_STEP_TOPIC, tick, step)
            if progress is not None:
                progress(k + 1, n_expected)
    if not steps:
        raise LogError(f"{log} holds no whole tick to re-run")
    t_s = (np.asarray(stamps) - stamps[0]) * 1e-9
    note = _stop_note(_is_truncated(log), len(steps), n_expected, rec_scenario.period_s, stopped)
    diff = build_diff(log, overrides, rec_scenario, recorded, steps, t_s, joints, note)
    write_atomic(out_dir / "diff.json", json.dumps(diff, indent=2) + "\n")
    if figure:
        from avs_cli.experiment.plots import (
            command_diff_figure,  # matplotlib: only when drawn
        )

        command_diff_figure(
            t_s,
            np.asarray([s.command_applied for s in recorded]),
            np.asarray([s.command_applied for s in steps]),
            joints,
            rec_scenario,
            out_dir / "diff.png",
            title=f"{rec_scenario.name}: applied commands, recorded vs counterfactual (open loop)",
        )
    return ReprocessResult(out_dir, log_path, diff, tuple(recorded), tuple(steps), t_s)


def _check_dimensions(log: Path, tick: Tick | ServoFrame, params: ServoParams) -> None:
    n_recorded = int(np.size(tick.servo.command_applied))
    if n_recorded != params.n_joints:
        raise ScenarioError(
            f"{log}: the recorded commands have {n_recorded} joints but controller.J_a0 has "
            f"{params.n_joints} columns"
        )
    image = np.asarray(tick.image)
    if image.ndim != 2 or image.dtype != np.uint8:
        raise LogError(f"{log}: the recorded image is {image.ndim}-D {image.dtype}, expected 2-D uint8")


def build_diff(
    log: Path,
    overrides: Sequence[str],
    scenario: Scenario,
    recorded: Sequence[ServoStep],
    steps: Sequence[ServoStep],
    t_s: np.ndarray,
    joints: Sequence[str],
    stopped: str | None,
) -> dict:
    fields = step_differences(recorded, steps)
    return {
        "log": log.name,
        "mode": OPEN_LOOP,
        "overrides": list(overrides),
        "ticks": len(steps),
        "ticks_expected": scenario.n_ticks,
        "stopped": stopped,
        "identical": all(f["ticks_differing"] == 0 for f in fields.values()),
        "depends_on": DEPENDS_ON,
        "joint_unit": scenario.units.joint,
        "joints": list(joints),
        "fields": fields,
        "command": command_differences(
            np.asarray([s.command for s in recorded]), np.asarray([s.command for s in steps]),
            t_s, scenario, joints,
        ),
        "command_applied": command_differences(
            np.asarray([s.command_applied for s in recorded]),
            np.asarray([s.command_applied for s in steps]),
            t_s, scenario, joints,
        ),
        "rules": (
            "fields: per ServoStep field, ticks where the re-run is not bit-identical to the "
            "recording and the largest absolute difference; command / command_applied: "
            "counterfactual minus recorded, RMS and peak per joint over the run and per phase "
            "(phases as in summary.json) [joint_unit per tick]"
        ),
    }


# ---- many parameter sets over one log ---------------------------------------------------


class OfflineRun:
    """One parameter set's open-loop re-run (``reprocess_many``); ``error`` set when it failed.

    ``steps`` (the ServoStep records) are built on first use; ``command`` and
    ``command_applied`` (T, n) come without them."""

    def __init__(
        self, overrides: tuple[str, ...], scenario: Scenario | None, history: offline_batch.History,
        error: str | None, n_joints: int,
    ) -> None:
        self.overrides = overrides
        self.scenario = scenario
        self.error = error
        self._history = history
        self._n_joints = n_joints
        self._steps: tuple[ServoStep, ...] | None = None
        self._commands: tuple[np.ndarray, np.ndarray] | None = None

    def __repr__(self) -> str:
        return f"OfflineRun(overrides={self.overrides!r}, ticks={len(self._history)}, error={self.error!r})"

    @property
    def steps(self) -> tuple[ServoStep, ...]:
        if self._steps is None:
            self._steps = self._history.steps()
        return self._steps

    def _both(self) -> tuple[np.ndarray, np.ndarray]:
        if self._commands is None:
            self._commands = self._history.commands(self._n_joints)
        return self._commands

    @property
    def command(self) -> np.ndarray:
        """(T, n) u(k) from the control law [joint_unit per tick]."""
        return self._both()[0]

    @property
    def command_applied(self) -> np.ndarray:
        """(T, n) u(k) after the limit [joint_unit per tick]."""
        return self._both()[1]


def reprocess_many(
    log: Path,
    override_sets: Sequence[Sequence[str]],
    progress: Callable[[int, int], None] | None = None,
    stacked: bool = True,
) -> tuple[tuple[ServoStep, ...], np.ndarray, tuple[str, ...], list[OfflineRun]]:
    """Re-run one log under several parameter sets, decoding the log once and tracking once
    per distinct tracker configuration (tracking does not depend on gains), and running the
    sets that share their structure as stacked arrays (:mod:`~avs_cli.experiment.offline_batch`;
    ``stacked`` False: one servo_update per set and tick, the reference).

    Returns (recorded steps, t_s, controlled joints, one OfflineRun per set, in order). A set
    whose scenario is invalid raises (bad input); a set that fails numerically mid-run is kept
    with ``error`` and the steps it made.
    """
    log = Path(log)
    _check_not_a_reprocess_log(log)
    recorded_yaml, rec_scenario = recorded_scenario(log)
    parsed = load_resolved_yaml(recorded_yaml)  # once: recorded_scenario has validated it
    scenarios = [
        scenario_with_overrides(recorded_yaml, o, f"{log} (embedded scenario)", parsed) for o in override_sets
    ]
    for s in scenarios:
        check_offline_law(s, f"{log} (embedded scenario)")
    params = [build.servo_params(s) for s in scenarios]
    groups: dict[str, list[int]] = {}
    for i, s in enumerate(scenarios):
        groups.setdefault(json.dumps(s.tracker.model_dump(mode="json"), sort_keys=True), []).append(i)
    states: list[ServoState | None] = [None] * len(scenarios)
    group_trackers: dict[str, trk.TrackerState] = {}
    histories = [offline_batch.History() for _ in scenarios]
    errors: list[str | None] = [None] * len(scenarios)
    # per tracker group: its stacked sub-groups and the sets that run one by one
    stacks: dict[str, list[offline_batch.StackedGroup]] = {}
    singles: dict[str, list[int]] = {}
    recorded: list[ServoStep] = []
    stamps: list[int] = []
    joints: tuple[str, ...] = ()
    applied_prev: np.ndarray | None = None
    for k, tick in enumerate(read_servo_frames(log)):
        if k == 0:
            joints = tick.controlled_joints
            first_states: dict[str, ServoState] = {}  # one registration per structure (not per gain set)
            for i, p in enumerate(params):
                _check_dimensions(log, tick, p)
                key = offline_batch.structure_key(p)
                if not stacked or getattr(p, "J_a0_rule", "given") != "given":
                    states[i] = initial_state(np.asarray(tick.image), p)  # the reference: its own
                elif key not in first_states:
                    states[i] = first_states[key] = initial_state(np.asarray(tick.image), p)
                else:  # the same templates and desired points; only Ĵ(0) and W(0) are the set's
                    states[i] = dataclasses.replace(
                        first_states[key],
                        est_a=initial_estimator(p.J_a0, p.estimator_a),
                        est_x=initial_estimator(p.J_x0, p.estimator_x),
                    )
            for key, members in groups.items():
                group_trackers[key] = states[members[0]].tracker
                stacks[key], singles[key] = _stacked_groups(members, params, states, histories, stacked)
        if tick.servo.skip_reason == NO_FRAME:  # the camera skipped the tick: no image, no command
            if any(stacks.values()):
                raise LogError(f"{log}: tick {k} got no frame (drop_frames mode: skip), which a stacked "
                               "re-run cannot take yet; re-run it with avs reprocess")
            for i in range(len(scenarios)):
                if errors[i] is None:
                    states[i], step = servo_no_frame(states[i], params[i])
                    histories[i].single().append(step)
            recorded.append(tick.servo)
            stamps.append(tick.stamp_ns)
            if progress is not None:
                progress(k + 1, rec_scenario.n_ticks)
            continue  # applied_prev stays the last sent increment, as live
        for key, members in groups.items():
            frame = track_image(group_trackers[key], tick.image, params[members[0]])
            group_trackers[key] = frame.tracker
            alone_now = list(singles[key])
            for group in list(stacks[key]):
                try:
                    group.step(frame, applied_prev)
                except offline_batch.NUMERICAL_ERRORS:
                    # from this tick on, each set of the group alone (and failing alone)
                    stacks[key].remove(group)
                    for i, state in zip(group.members, group.single_states()):
                        states[i] = state
                    singles[key].extend(group.members)
                    alone_now.extend(group.members)
                    continue
                for i, state in group.left.items():  # stopped by the monitor: alone from k + 1
                    states[i] = state
                    singles[key].append(i)
                group.left.clear()
                if not group.members:
                    stacks[key].remove(group)
            singles[key].sort()
            for i in sorted(alone_now):
                if errors[i] is not None:
                    continue
                try:
                    states[i], step = servo_update(states[i], frame, params[i], applied_prev)
                except offline_batch.NUMERICAL_ERRORS as error:
                    errors[i] = f"stopped at step {k}: {error.__class__.__name__}: {error}"
                    continue
                histories[i].single().append(step)
        recorded.append(tick.servo)
        stamps.append(tick.stamp_ns)
        applied_prev = tick.servo.command_applied
        if progress is not None:
            progress(k + 1, rec_scenario.n_ticks)
    if not recorded:
        raise LogError(f"{log} holds no whole tick to re-run")
    t_s = (np.asarray(stamps) - stamps[0]) * 1e-9
    runs = [
        OfflineRun(tuple(o), s, h, e, len(joints))
        for o, s, h, e in zip(override_sets, scenarios, histories, errors)
    ]
    return tuple(recorded), t_s, joints, runs


def _stacked_groups(
    members: list[int], params: Sequence[ServoParams], states: Sequence[ServoState | None],
    histories: Sequence[offline_batch.History], stacked: bool,
) -> tuple[list[offline_batch.StackedGroup], list[int]]:
    """The tracker group's sets split into stacked groups (two or more sets of one structure)
    and the sets that run alone."""
    by_structure: dict[str, list[int]] = {}
    alone: list[int] = []
    for i in members:
        if stacked and offline_batch.stackable(params[i]):
            by_structure.setdefault(offline_batch.structure_key(params[i]), []).append(i)
        else:
            alone.append(i)
    groups = []
    for sets in by_structure.values():
        if len(sets) > 1:
            groups.append(offline_batch.StackedGroup(sets, params, states, histories))  # type: ignore[arg-type]
        else:
            alone.extend(sets)
    return groups, sorted(alone)

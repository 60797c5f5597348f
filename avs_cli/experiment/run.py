"""The live driver: scenario → simulation ⇄ servo step → log, summary and figures.

Per tick k: render I(k) → ``servo_step`` (the same function ``avs reprocess`` calls) →
truth (for the log only) → write the tick → send u_applied(k) to the motors → physics for
one period → target moves → I(k+1). A tick whose frame the fault layer skipped (a dropped
frame, ``mode: skip``) runs ``servo_no_frame`` instead (u = 0, no estimator update; the step
record says ``no_frame``) and logs the last delivered image, the one the servo still holds.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np

from avs_cli import __version__
from avs_cli.core.step import initial_state, servo_no_frame, servo_step, servo_update, track_image
from avs_cli.experiment import build, plant
from avs_cli.experiment.fault_metrics import fault_summary
from avs_cli.experiment.metrics import strict_json_values, summarize, summary_json
from avs_cli.experiment.plots import affine_figure, points_figure
from avs_cli.experiment.scenario import Scenario, resolved_yaml
from avs_cli.experiment.scene import link_transforms, log_scene, static_transforms
from avs_cli.experiment.study_metrics import StudyRecorder
from avs_cli.experiment.trace import Trace, TraceBuilder
from avs_cli.experiment.truth import truth_step
from avs_cli.experiment.verdicts import judged
from avs_cli.logio.records import FaultState, JointState, Tick
from avs_cli.logio.safe_io import atomic_path, create_run_folder, write_atomic
from avs_cli.logio.sinks import DiscardSink, open_sink
from avs_cli.logio.sinks import log_path as format_log_path
from avs_cli.sim.faults import NOISE_BANK_FRAMES, FaultInjector, Injected, Noise, NoiseBank, Window
from avs_cli.sim.world import World

#: a command this large (in joint units per tick) means the loop has diverged
DIVERGED_COMMAND = 1e6
STAGES = ("render", "physics", "servo", "tracker", "truth", "logging")


@dataclass
class StageTimer:
    """Wall-clock seconds spent per stage (benchmarking only; never enters the log)."""

    seconds: dict[str, list[float]] = field(default_factory=lambda: {s: [] for s in STAGES})

    def add(self, stage: str, dt: float) -> None:
        self.seconds[stage].append(dt)

    def median_ms(self) -> dict[str, float]:
        return {k: 1e3 * float(np.median(v)) for k, v in self.seconds.items() if v}

    def mean_ms(self) -> dict[str, float]:
        """Means matter where the cost comes in bursts (a log chunk compressed every few ticks)."""
        return {k: 1e3 * float(np.mean(v)) for k, v in self.seconds.items() if v}


@dataclass(frozen=True)
class RunResult:
    out_dir: Path
    log_path: Path
    summary: dict
    trace: Trace
    #: the signal (SIGINT, SIGTERM) that stopped the run early, None if none did
    stopped_by: int | None = None


#: Signals that stop a run between two ticks (the log is then finished and summarised).
STOP_SIGNALS: Final = (signal.SIGINT, signal.SIGTERM)


class _StopRequest:
    """Set by a stop signal; the loop looks at it between ticks, so a tick is never split."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, frame: object) -> None:
        if self.signum is None:
            self.signum = signum


@contextmanager
def _stop_on_signals(enabled: bool) -> Iterator[_StopRequest]:
    """While inside, SIGINT and SIGTERM ask the run to stop after the current tick instead of
    raising in the middle of one (only the main thread can take signals; elsewhere a no-op)."""
    request = _StopRequest()
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield request
        return
    # a signal the process ignores (an executor's worker ignores SIGINT) stays ignored
    previous = {
        signum: signal.signal(signum, request)
        for signum in STOP_SIGNALS
        if signal.getsignal(signum) is not signal.SIG_IGN
    }
    try:
        yield request
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


class CameraNoise:
    """``camera.noise_std``: the camera's own grey-level noise on every image, round(σ·z) with
    z ~ N(0, 1), saturated to [0, 255]. Drawn from a :class:`~avs_cli.sim.faults.NoiseBank`
    (made at the first image, from the scenario's seed), as a gaussian ``noise`` fault over the
    whole run is: each pixel's marginal is exact and pixels are independent within a frame (the
    bank's docstring says what is and is not preserved between frames). A fresh
    float64 normal per pixel cost 4-8x the run's time at 512 x 512; a bank view costs ~0.2 ms."""

    def __init__(self, std: float, seed: int) -> None:
        self._fault = Noise(Window(0.0, math.inf), std=std)
        self._rng = np.random.default_rng(seed)
        self._bank: NoiseBank | None = None

    def apply(self, image: np.ndarray) -> np.ndarray:
        if self._bank is None or self._bank.shape != image.shape:
            self._bank = NoiseBank(self._fault, self._rng, image.shape, NOISE_BANK_FRAMES)
        return self._bank.apply(image)


def _observe(world: World, noise: CameraNoise | None) -> np.ndarray:
    image = world.render()
    return image if noise is None else noise.apply(image)


def _observe_faulted(
    world: World, noise: CameraNoise | None, injector: FaultInjector | None, k: int
) -> tuple[np.ndarray, Injected | None]:
    """The image of tick k through the fault layer (none: the plain camera, nothing else drawn);
    the camera's noise is added after the scene-side faults (a blur does not smooth it)."""
    if injector is None:
        return _observe(world, noise), None
    return injector.observe(k, world, world.render, None if noise is None else noise.apply)


def _fault_state(injector: FaultInjector | None, injected: Injected | None, t_s: float) -> FaultState | None:
    """The log's /faults/active record of one tick (the actuator faults acting on its command too)."""
    if injector is None or injected is None:
        return None
    actuators = injector.actuator_active(t_s)
    return FaultState(
        step=injected.step,
        active=injected.active + tuple(actuators),
        level=injected.level + (1.0,) * len(actuators),
        image_age_ticks=injected.image_age_ticks,
        frame_repeated=injected.frame_repeated,
        occluded_markers=injected.occluded_markers,
        frame_skipped=injected.frame_skipped,
    )


def run_scenario(
    scenario: Scenario,
    out_dir: Path,
    progress: Callable[[int, int], None] | None = None,
    timer: StageTimer | None = None,
    figures: bool = True,
    force: bool = False,
    stop_on_signals: bool = True,
    log: bool = True,
) -> RunResult:
    """Run the scenario closed loop; write the log (log.mcap, log_rosbag2/ or log.bag, as
    ``log.format`` says), scenario.yaml, summary.json, figures.

    ``out_dir`` must be new or empty (or ``force``: its old contents are replaced when the run
    ends); it is locked while the run writes (:func:`~avs_cli.logio.safe_io.create_run_folder`).
    With ``stop_on_signals`` (in the main thread), SIGINT/SIGTERM end the run after the current
    tick: the log is finished, summary.json says "interrupted at t = ... s", and
    ``RunResult.stopped_by`` names the signal. ``log=False``: no log is written (the summary,
    made from the run's trace, is the same; ``RunResult.log_path`` names where it would be).
    """
    with create_run_folder(out_dir, force) as folder, _stop_on_signals(stop_on_signals) as stop:
        result = _run_in(scenario, folder.work, progress, timer, figures, stop, log)
    return RunResult(
        out_dir=folder.path,
        log_path=folder.path / result.log_path.name,
        summary=result.summary,
        trace=result.trace,
        stopped_by=result.stopped_by,
    )


def _run_in(
    scenario: Scenario,
    out_dir: Path,
    progress: Callable[[int, int], None] | None,
    timer: StageTimer | None,
    figures: bool,
    stop: _StopRequest,
    log: bool = True,
) -> RunResult:
    yaml_text = resolved_yaml(scenario)
    write_atomic(out_dir / "scenario.yaml", yaml_text)
    log_path = format_log_path(scenario.log.format, out_dir)
    params = build.servo_params(scenario)
    rad_per_unit = build.joint_unit_in_rad(scenario.units.joint)
    noise = CameraNoise(scenario.camera.noise_std, scenario.seed) if scenario.camera.noise_std > 0 else None
    period_ns = int(round(scenario.period_s * 1e9))
    n_ticks = scenario.n_ticks
    trace = TraceBuilder()
    outcome = "completed"
    clock = time.perf_counter
    metadata = {"scenario_yaml": yaml_text, "avs_version": __version__, "scenario_name": scenario.name}

    with World(plant.sim_config(scenario)) as world, (
        open_sink(scenario.log.format, log_path, metadata, scenario.log.storage, log_scene(world, scenario))
        if log else DiscardSink()
    ) as sink:
        controlled = world.controlled_joints
        injector = plant.fault_injector(scenario)
        image, injected = _observe_faulted(world, noise, injector, 0)
        state = initial_state(image, params)
        study = StudyRecorder(world, scenario, state.affine, params.features)
        try:
            for k in range(n_ticks):
                if stop.signum is not None:
                    outcome = f"interrupted at t = {k * scenario.period_s:.2f} s"
                    break
                t0 = clock()
                # study options: ground truth (oracle_ibvs) and the encoders (joint-limit k_r)
                # handed to the step by name; None for the paper's laws, which see neither
                truth, handed = study.handed_in(world, k, state, params, rad_per_unit)
                if injected is not None and injected.frame_skipped:  # no image reached the servo
                    state, step = servo_no_frame(state, params)
                elif timer is None:
                    state, step = servo_step(state, image, params, **handed)
                else:  # the same composition servo_step is made of, timed in its two halves
                    tracked = track_image(state.tracker, image, params)
                    timer.add("tracker", clock() - t0)
                    state, step = servo_update(state, tracked, params, **handed)
                t1 = clock()
                if truth is None:
                    truth = truth_step(world, k, state.affine, params.features, rad_per_unit)
                study.add(world, step, truth)
                names, position, velocity = world.joint_state()
                tick = Tick(
                    stamp_ns=scenario.log.start_epoch_ns + k * period_ns,
                    image=image,
                    joints=JointState(names=names, position_rad=position, velocity_rad_s=velocity),
                    w_T_c=world.w_T_c(),
                    w_T_t=world.w_T_t(),
                    servo=step,
                    truth=truth,
                    controlled_joints=controlled,
                    joint_unit=scenario.units.joint,
                    angle_unit=scenario.units.angle,
                    transforms=link_transforms(world),
                    faults=_fault_state(injector, injected, k * scenario.period_s),
                )
                t2 = clock()
                if injected is not None and injected.camera_bumped:  # the mount moved: say so
                    sink.write_static_transforms(static_transforms(world), tick.stamp_ns)
                sink.write(tick)
                t3 = clock()
                u = step.command_applied
                if not np.all(np.isfinite(u)) or np.max(np.abs(u)) > DIVERGED_COMMAND:
                    trace.add(tick)
                    outcome = f"diverged at t = {k * scenario.period_s:.2f} s (command {np.max(np.abs(u)):.3g})"
                    break
                # the simulation clips motor targets at the joint limits: counted with this tick
                u_rad = u * rad_per_unit
                if injector is not None:  # actuator faults act on what the motors get
                    u_rad, _ = injector.command(k * scenario.period_s, u_rad)
                sim_clipped = bool(np.any(world.command(u_rad)))
                trace.add(tick, clipped_by_sim=sim_clipped)
                world.advance()
                t4 = clock()
                image, injected = _observe_faulted(world, noise, injector, k + 1)
                t5 = clock()
                if timer is not None:
                    timer.add("servo", t1 - t0)
                    timer.add("truth", t2 - t1)
                    timer.add("logging", t3 - t2)
                    timer.add("physics", t4 - t3)
                    timer.add("render", t5 - t4)
                if progress is not None:
                    progress(k + 1, n_ticks)
        except KeyboardInterrupt:
            outcome = f"interrupted at t = {len(trace) * scenario.period_s:.2f} s"

    built = trace.build()
    summary = summarize(built, scenario, outcome) if len(trace) else {"outcome": outcome}
    if len(trace):
        summary.update(fault_summary(built, scenario, outcome))
        summary.update(study.summary(built, summary))
    summary = judged(summary, built if len(trace) else None, scenario)
    summary = strict_json_values(summary)  # strict JSON: NaN and infinity become null, listed in non_finite
    write_atomic(out_dir / "summary.json", summary_json(summary))
    if figures and len(trace):
        for name, figure in (("affine.png", affine_figure), ("points.png", points_figure)):
            with atomic_path(out_dir / name) as temp:
                figure(built, scenario, temp)
    return RunResult(
        out_dir=out_dir, log_path=log_path, summary=summary, trace=built, stopped_by=stop.signum
    )

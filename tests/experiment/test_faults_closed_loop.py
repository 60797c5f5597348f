"""Faults in the closed loop (short 160 px scenarios): injected, logged, detected, survived or
stopped safely, and what the scenario refuses."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from testkit import PAPER, SHORT

from avs_cli.core.recovery import TRACK_REACQUIRED
from avs_cli.core.step import NO_FRAME
from avs_cli.errors import ScenarioError
from avs_cli.experiment.reprocess import STEP_FIELDS, reprocess
from avs_cli.experiment.run import run_scenario
from avs_cli.experiment.scenario import load_scenario
from avs_cli.logio.reader import read_ticks

#: 4 s at 160 px: a 0.05 m move right over 0.5-2.5 s, the paper's numbers otherwise
BASE = [o for o in SHORT if not o.startswith(("duration_s", "target.motions"))] + [
    "duration_s=4.0",
    "target.motions=[{kind: translate, axis: right, amount: 0.05, start_s: 0.5, end_s: 2.5}]",
]
CASES = {
    "marker": "[{kind: occlusion, markers: [1], start_s: 1.0, end_s: 1.5}]",
    "blackout": "[{kind: occlusion, region_px: [0, 0, 160, 160], start_s: 1.0, end_s: 1.3}]",
    "long_blackout": "[{kind: occlusion, region_px: [0, 0, 160, 160], start_s: 1.0, end_s: 3.9}]",
    "noise": "[{kind: noise, model: gaussian, std: 4.0}]",
    "salt_pepper": "[{kind: noise, model: salt_pepper, rate: 0.01, start_s: 1.0, end_s: 2.0}]",
    "lighting": "[{kind: lighting, gain: 1.0, offset: 90.0, start_s: 1.0, end_s: 1.6, ramp_s: 0.1}]",
    "blur": "[{kind: blur, length_px: 5, angle_deg: 0.0, start_s: 1.0, end_s: 2.0}]",
    "drop": "[{kind: drop_frames, rate: 0.3}]",
    "skip": "[{kind: drop_frames, rate: 0.3, mode: skip}]",
    "latency": "[{kind: latency, frames: 2}]",
    "bump": "[{kind: camera_bump, translation_m: [0.003, 0.0, 0.0], rotation_deg: [0.0, 0.3, 0.0], at_s: 1.0}]",
    "stuck": "[{kind: actuator, joint: E2, stuck: true, start_s: 1.0, end_s: 2.0}]",
}
PERIOD_S = 0.033


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    cache = {}

    def run(name: str, *extra: str):
        key = (name, extra)
        if key not in cache:
            scenario = load_scenario(PAPER, [*BASE, f"faults={CASES[name]}", *extra])
            out = tmp_path_factory.mktemp(name)
            cache[key] = run_scenario(scenario, out / "run", figures=False, stop_on_signals=False)
        return cache[key]

    return run


def ticks(result):
    return list(read_ticks(result.log_path))


def test_a_hidden_marker_is_detected_at_once_held_by_three_points_and_re_acquired(runs):
    result = runs("marker")
    s = result.summary
    item = s["faults"]["items"][0]
    assert item["detection_ticks"] <= 1 and item["reacquire_ticks"] <= 3
    assert s["recovery"]["reacquisitions"] >= 1 and not s["safe_stop"]["stopped"]
    steps = [t.servo for t in ticks(result)]
    during = [st for st in steps if 1.05 <= st.step * PERIOD_S < 1.5]
    assert all(st.points_used == 3 and st.skip_reason == "lost" for st in during)
    assert all(np.any(st.command_applied != 0.0) for st in during)  # three points still steer
    assert any(st.tracker_status[1] == TRACK_REACQUIRED for st in steps)
    assert s["robustness"]["verdict"] in ("recovered", "tracked") or not s["robustness"]["back_at_end"]


def test_every_fault_tick_is_on_its_own_topic_with_what_was_injected(runs):
    result = runs("marker")
    with open(result.log_path, "rb") as f:
        reader = make_reader(f)
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
        schemas = reader.get_summary().schemas
    assert schemas[channels["/faults/active"].schema_id].name == "avs_msgs/msg/FaultState"
    logged = [t.faults for t in ticks(result)]
    assert all(f is None for f in logged)  # the reader rebuilds ticks from the tick topics only
    from avs_cli.logio.convert import deserialize

    with open(result.log_path, "rb") as f:
        active = [deserialize(m.data, "avs_msgs/msg/FaultState")
                  for _, c, m in make_reader(f).iter_messages(topics=["/faults/active"])]
    assert len(active) == 121
    on = [m.step for m in active if list(m.active) == ["occlusion[0]"]]
    assert on[0] == 31 and on[-1] == 45 and all(list(m.occluded_markers) == [1] for m in active if m.step in on)


def test_a_brief_blackout_holds_the_arm_and_the_loop_resumes(runs):
    result = runs("blackout")
    steps = [t.servo for t in ticks(result)]
    dark = [st for st in steps if 1.05 <= st.step * PERIOD_S < 1.3]
    assert dark and all(np.all(st.command_applied == 0.0) for st in dark)
    assert not result.summary["safe_stop"]["stopped"]
    assert all(not st.tracker_lost.any() for st in steps[-10:])


def test_a_long_blackout_stops_the_arm_safely_with_its_reason(runs):
    result = runs("long_blackout")
    stop = result.summary["safe_stop"]
    assert stop["stopped"] and stop["reason"] == "no_points"
    assert stop["t_s"] == pytest.approx(1.0 + 60 * PERIOD_S, abs=2 * PERIOD_S)
    steps = [t.servo for t in ticks(result)]
    after = [st for st in steps if st.step * PERIOD_S >= stop["t_s"]]
    assert all(np.all(st.command_applied == 0.0) and st.safe_stop_reason == "no_points" for st in after)
    assert result.summary["robustness"]["verdict"] == "stopped"


def test_without_the_monitor_the_same_blackout_is_not_stopped(runs):
    result = runs("long_blackout", "recovery.monitor.enabled=false")
    assert not result.summary["safe_stop"]["stopped"]


@pytest.mark.parametrize("name", ["noise", "salt_pepper", "blur", "drop", "skip", "latency", "bump", "stuck"])
def test_the_loop_survives_the_fault_with_finite_commands_and_no_stop(runs, name):
    s = runs(name).summary
    assert s["outcome"] == "completed" and s["recovery"]["nonfinite_commands"] == 0
    assert not s["safe_stop"]["stopped"] and s["faults"]["count"] == 1


def test_a_lighting_change_is_detected_by_score_and_the_templates_come_back(runs):
    s = runs("lighting").summary
    assert s["recovery"]["lost_score_ticks"] > 0 and s["faults"]["items"][0]["detection_ticks"] <= 4
    assert s["faults"]["items"][0]["reacquire_ticks"] is not None
    assert s["recovery"]["nonfinite_commands"] == 0


def test_dropped_frames_and_latency_say_how_old_the_image_was(runs):
    from avs_cli.logio.convert import deserialize

    def ages(result):
        with open(result.log_path, "rb") as f:
            return [deserialize(m.data, "avs_msgs/msg/FaultState")
                    for _, _, m in make_reader(f).iter_messages(topics=["/faults/active"])]

    drop = ages(runs("drop"))
    repeated = [m for m in drop if m.frame_repeated]
    assert 0.15 < len(repeated) / len(drop) < 0.45 and all(m.image_age_ticks >= 1 for m in repeated)
    assert {m.image_age_ticks for m in ages(runs("latency"))[2:]} == {2}


def test_a_skipped_frame_sends_no_command_and_leaves_the_estimate_alone(runs):
    result = runs("skip")
    steps = [t.servo for t in ticks(result)]
    skipped = [k for k, st in enumerate(steps) if st.skip_reason == NO_FRAME]
    assert 0.15 < len(skipped) / len(steps) < 0.45 and 0 not in skipped
    assert result.summary["recovery"]["no_frame_ticks"] == len(skipped)
    for k in skipped:
        st, before = steps[k], steps[k - 1]
        assert st.estimator_skipped and not np.any(st.command) and not np.any(st.command_applied)
        assert st.J_a_hat.tobytes() == before.J_a_hat.tobytes() and st.J_x_hat.tobytes() == before.J_x_hat.tobytes()
        assert np.array_equal(st.points, before.points)  # the last image's points, not new ones
    moving = [st for st in steps if st.skip_reason == "" and st.step > 0]
    assert moving and any(np.any(st.command_applied) for st in moving)
    # the tick after a skip updates the estimate again (over both periods)
    after = [steps[k + 1] for k in skipped if k + 1 < len(steps) and steps[k + 1].skip_reason == ""]
    assert after and any(st.J_a_hat.tobytes() != steps[st.step - 1].J_a_hat.tobytes() for st in after)


def test_a_skipped_frame_is_on_the_fault_topic_with_the_held_images_age(runs):
    from avs_cli.logio.convert import deserialize

    result = runs("skip")
    with open(result.log_path, "rb") as f:
        active = [deserialize(m.data, "avs_msgs/msg/FaultState")
                  for _, _, m in make_reader(f).iter_messages(topics=["/faults/active"])]
    steps = {t.servo.step: t.servo for t in ticks(result)}
    skipped = [m for m in active if m.frame_skipped]
    assert skipped and [m.step for m in skipped] == [k for k, st in steps.items() if st.skip_reason == NO_FRAME]
    assert all(not m.frame_repeated and m.image_age_ticks >= 1 for m in skipped)
    assert all(m.image_age_ticks == 0 for m in active if not m.frame_skipped)


def test_a_stuck_joint_does_not_move_while_stuck(runs):
    result = runs("stuck")
    e2 = [t.joints.position_rad[4] for t in ticks(result) if 1.1 <= t.servo.step * PERIOD_S < 2.0]
    assert np.ptp(e2) < 1e-4


@pytest.mark.parametrize("name", ["marker", "drop", "skip"])
def test_a_fault_run_re_runs_offline_bit_for_bit(runs, tmp_path, name):
    result = runs(name)
    rerun = reprocess(result.log_path, out_dir=tmp_path / "rp", figure=False)
    recorded = [t.servo for t in ticks(result)]
    for rec, new in zip(recorded, rerun.steps, strict=True):
        for name in STEP_FIELDS:
            a, b = getattr(rec, name), getattr(new, name)
            if isinstance(a, np.ndarray):
                assert np.asarray(b, a.dtype).tobytes() == a.tobytes(), (rec.step, name)
            else:
                assert a == b, (rec.step, name)


def test_an_offline_comparison_re_runs_skipped_frames_one_set_at_a_time_and_refuses_a_stack(runs):
    from avs_cli.errors import LogError
    from avs_cli.experiment.reprocess import reprocess_many

    result = runs("skip")
    recorded, _, _, (run,) = reprocess_many(result.log_path, [[]], stacked=False)
    assert [s.command_applied.tobytes() for s in run.steps] == [s.command_applied.tobytes() for s in recorded]
    assert [s.J_a_hat.tobytes() for s in run.steps] == [s.J_a_hat.tobytes() for s in recorded]
    with pytest.raises(LogError, match="got no frame"):
        reprocess_many(result.log_path, [["controller.K_x=0.002"], ["controller.K_x=0.003"]])


def test_a_scenario_without_faults_has_no_fault_topic_and_draws_nothing_new(tmp_path):
    scenario = load_scenario(PAPER, BASE)
    result = run_scenario(scenario, tmp_path / "r", figures=False, stop_on_signals=False)
    with open(result.log_path, "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert "/faults/active" not in topics and "safe_stop" in result.summary


@pytest.mark.parametrize(
    "fault, message",
    [
        ("[{kind: smoke}]", "faults[0]"),
        ("[{kind: occlusion, markers: [1], start_s: 2.0, end_s: 1.0}]", "end_s (1.0) must be after start_s"),
        ("[{kind: occlusion, markers: [7]}]", "marker 7 does not exist"),
        ("[{kind: occlusion}]", "exactly one of markers"),
        ("[{kind: noise, model: gaussian}]", "std > 0"),
        ("[{kind: noise, std: .nan}]", "must be a finite number"),
        ("[{kind: actuator, joint: S3, stuck: true}]", "S3 is the locked joint"),
        ("[{kind: actuator, joint: E2}]", "needs stuck: true"),
        ("[{kind: latency, frames: 2, start_s: 1.0, end_s: 9.0}]", "not inside the run"),
        ("[{kind: camera_bump, translation_m: [1.0, 0, 0], at_s: 1.0}]", "translation_m"),
        ("[{kind: lighting, gain: 2.0, start_s: 1.0, end_s: 1.5, ramp_s: 0.5}]", "ramp_s"),
        ("[{kind: drop_frames, rate: 0.1, mode: vanish}]", "mode"),
    ],
)
def test_a_bad_fault_is_one_line_in_the_scenarios_words(fault, message):
    with pytest.raises(ScenarioError, match="faults") as info:
        load_scenario(PAPER, [*BASE, f"faults={fault}"])
    assert message in str(info.value) and "\n" not in str(info.value)


def test_on_a_run_where_nothing_goes_wrong_the_recovery_defaults_leave_every_step_as_the_papers(tmp_path):
    off = ["recovery.consistency_px=0", "recovery.reacquire_search_px=0", "recovery.masked_features=false",
           "recovery.monitor.enabled=false"]
    a = run_scenario(load_scenario(PAPER, BASE), tmp_path / "on", figures=False, stop_on_signals=False)
    b = run_scenario(load_scenario(PAPER, [*BASE, *off]), tmp_path / "off", figures=False, stop_on_signals=False)
    steps_a, steps_b = [t.servo for t in ticks(a)], [t.servo for t in ticks(b)]
    assert len(steps_a) == len(steps_b) == 121 and not any(s.tracker_lost.any() for s in steps_a)
    for x, y in zip(steps_a, steps_b, strict=True):
        for name in ("points", "affine", "J_a_hat", "J_x_hat", "command", "command_applied", "tracker_scores"):
            assert np.asarray(getattr(x, name)).tobytes() == np.asarray(getattr(y, name)).tobytes(), (x.step, name)


def _tf_static_messages(log_path, fmt):
    """(stamp_ns, {child frame: (parent frame, parent_T_child)}) of every /tf_static message,
    read with the standard readers: mcap_ros2 for MCAP, rosbags' AnyReader for the bags."""
    from avs_cli.geometry import rotation_from_quaternion

    def as_dict(msg):
        out = {}
        for tf in msg.transforms:
            T = np.eye(4)
            r, p = tf.transform.rotation, tf.transform.translation
            T[:3, :3] = rotation_from_quaternion(np.array([r.x, r.y, r.z, r.w]))
            T[:3, 3] = (p.x, p.y, p.z)
            out[tf.child_frame_id] = (tf.header.frame_id, T)
        return out

    if fmt == "mcap":
        from mcap_ros2.decoder import DecoderFactory

        with open(log_path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            return [(m.log_time, as_dict(msg)) for _, _, m, msg in reader.iter_decoded_messages(topics=["/tf_static"])]
    from rosbags.highlevel import AnyReader

    from avs_cli.logio.convert import typestore

    with AnyReader([log_path], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == "/tf_static"]
        return [(t, as_dict(reader.deserialize(raw, c.msgtype))) for c, t, raw in reader.messages(connections=conns)]


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2", "rosbag1"])
def test_after_a_camera_bump_the_logs_tf_static_shows_the_moved_mount(runs, fmt):
    from avs_cli.logio.convert import CAMERA_FRAME, CAMERA_LINK_FRAME, LINK_R_OPTICAL
    from avs_cli.sim.faults import bump_transform

    result = runs("bump", f"log.format={fmt}")
    (t0, built), (t1, bumped) = _tf_static_messages(result.log_path, fmt)
    stamps = [t.stamp_ns for t in ticks(result)]
    bump_tick = int(np.ceil(1.0 / PERIOD_S - 1e-9))  # at_s: 1.0, the first tick at or after it
    assert t0 == stamps[0] and t1 == stamps[bump_tick]
    link_T_optical = np.eye(4)
    link_T_optical[:3, :3] = LINK_R_OPTICAL
    B = bump_transform((0.003, 0.0, 0.0), (0.0, 0.3, 0.0))  # c_T_c' of the scenario's bump
    parent, f_T_link = built[CAMERA_LINK_FRAME]
    assert bumped[CAMERA_LINK_FRAME][0] == parent
    expected = f_T_link @ link_T_optical @ B @ link_T_optical.T  # f_T_c' = f_T_c B
    np.testing.assert_allclose(bumped[CAMERA_LINK_FRAME][1], expected, atol=1e-9)
    assert not np.allclose(bumped[CAMERA_LINK_FRAME][1], f_T_link, atol=1e-6)
    assert bumped.keys() == built.keys()  # the whole static tree again, the rest unchanged
    for child in built.keys() - {CAMERA_LINK_FRAME}:
        np.testing.assert_allclose(bumped[child][1], built[child][1], atol=1e-12)
    assert CAMERA_FRAME in bumped


def test_a_run_without_a_bump_logs_tf_static_once(runs):
    assert len(_tf_static_messages(runs("marker").log_path, "mcap")) == 1

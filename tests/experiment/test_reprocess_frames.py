"""The offline re-run's lean path: frames (image + recorded step only), diff.json without a
figure, and the all-ticks-at-once field comparison."""

import dataclasses
import json

import numpy as np

from avs_cli.experiment.reprocess import STEP_FIELDS, reprocess, step_differences
from avs_cli.logio import frames as frames_module
from avs_cli.logio.frames import read_servo_frames
from avs_cli.logio.reader import read_ticks


def test_frames_are_the_ticks_images_and_steps_without_decoding_joints_or_truth(tiny_logs, monkeypatch):
    log = tiny_logs("eq14")
    decoded: list[str] = []
    real = frames_module.deserialize

    def counting(data, msgtype):
        decoded.append(msgtype)
        return real(data, msgtype)

    monkeypatch.setattr(frames_module, "deserialize", counting)
    frames = list(read_servo_frames(log))
    ticks = list(read_ticks(log))
    assert len(frames) == len(ticks) == 61
    for f, t in zip(frames, ticks):
        assert f.stamp_ns == t.stamp_ns and f.controlled_joints == t.controlled_joints
        assert f.image.tobytes() == np.asarray(t.image).tobytes() and f.image.shape == t.image.shape
        for name in STEP_FIELDS:
            assert np.asarray(getattr(f.servo, name)).tobytes() == np.asarray(getattr(t.servo, name)).tobytes()
    assert set(decoded) == {"sensor_msgs/msg/Image", "avs_msgs/msg/ServoStep"}
    assert len(decoded) == 2 * 61


def test_frames_of_a_cut_log_end_where_its_ticks_end(tiny_logs, tmp_path):
    data = tiny_logs("eq14").read_bytes()
    for fraction in (0.3, 0.55, 0.8):
        cut = tmp_path / f"cut{fraction}.mcap"
        cut.write_bytes(data[: int(len(data) * fraction)])
        assert [f.stamp_ns for f in read_servo_frames(cut)] == [t.stamp_ns for t in read_ticks(cut)]


def test_without_a_log_the_rerun_draws_no_figure_unless_asked(tiny_logs, tmp_path):
    log = tiny_logs("eq14")
    quick = reprocess(log, out_dir=tmp_path / "quick", write_log=False)
    assert quick.identical and not (tmp_path / "quick" / "diff.png").exists()
    assert json.loads((tmp_path / "quick" / "diff.json").read_text())["identical"]
    drawn = reprocess(log, out_dir=tmp_path / "drawn", write_log=False, figure=True)
    assert (tmp_path / "drawn" / "diff.png").stat().st_size > 0 and drawn.identical


def test_the_field_comparison_counts_each_differing_tick_once_with_its_largest_difference(tiny_logs, tmp_path):
    log = tiny_logs("eq14")
    recorded = [t.servo for t in read_ticks(log)]
    changed = list(recorded)
    u = np.array(changed[7].command, float)
    u[2] += 0.25
    changed[7] = dataclasses.replace(changed[7], command=u)
    lost = np.array(changed[9].tracker_lost, bool)
    lost[0] = not lost[0]
    changed[9] = dataclasses.replace(changed[9], tracker_lost=lost, estimator_skipped=not changed[9].estimator_skipped)
    fields = step_differences(recorded, changed)
    assert fields["command"] == {"ticks_differing": 1, "first_differing_step": 7, "max_abs_difference": 0.25}
    assert fields["tracker_lost"]["ticks_differing"] == 1 and fields["tracker_lost"]["first_differing_step"] == 9
    assert fields["estimator_skipped"]["ticks_differing"] == 1
    assert all(fields[n]["ticks_differing"] == 0 for n in STEP_FIELDS if n not in
               ("command", "tracker_lost", "estimator_skipped"))
    # -0.0 and 0.0 are different bits: counted, with |Δ| = 0
    zero = np.array(changed[3].affine_desired, float)
    signed = zero.copy()
    signed[0] = -0.0 if zero[0] == 0.0 else zero[0]
    changed[3] = dataclasses.replace(changed[3], affine_desired=signed)
    again = step_differences(recorded, changed)["affine_desired"]
    assert again["ticks_differing"] == (1 if zero[0] == 0.0 and not np.signbit(zero[0]) else 0)


def test_a_differing_text_field_is_counted_not_measured(tiny_logs):
    recorded = [t.servo for t in read_ticks(tiny_logs("eq14"))]
    text_fields = [f.name for f in dataclasses.fields(recorded[0]) if isinstance(getattr(recorded[0], f.name), str)]
    if not text_fields:
        return  # a step record without text fields has nothing to count here
    name = text_fields[0]
    changed = list(recorded)
    changed[5] = dataclasses.replace(changed[5], **{name: getattr(changed[5], name) + "x"})
    entry = step_differences(recorded, changed)[name]
    assert entry["ticks_differing"] == 1 and entry["first_differing_step"] == 5
    assert entry["max_abs_difference"] == 0.0


def test_a_differing_number_field_is_counted_and_measured(tiny_logs):
    recorded = [t.servo for t in read_ticks(tiny_logs("eq14"))]
    changed = list(recorded)
    changed[4] = dataclasses.replace(changed[4], null_share=changed[4].null_share + 0.5)
    changed[6] = dataclasses.replace(changed[6], points_used=changed[6].points_used - 1)
    fields = step_differences(recorded, changed)
    assert fields["null_share"]["ticks_differing"] == 1 and fields["null_share"]["first_differing_step"] == 4
    assert abs(fields["null_share"]["max_abs_difference"] - 0.5) < 1e-12
    assert fields["points_used"]["ticks_differing"] == 1 and fields["points_used"]["first_differing_step"] == 6
    assert step_differences(recorded, list(recorded))["null_share"]["ticks_differing"] == 0

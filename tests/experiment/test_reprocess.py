"""avs reprocess: recorded images through the same step function, open loop."""

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from avs_cli.errors import AvsError, LogError, ScenarioError
from avs_cli.experiment.reprocess import (
    REPROCESS_LOG_NAMES,
    REPROCESS_STEP_TOPIC,
    STEP_FIELDS,
    reprocess,
    reprocess_many,
)
from avs_cli.logio.reader import (
    log_format,
    read_metadata,
    read_recorded_ticks,
    read_scene_messages,
    read_steps,
    read_ticks,
    summarize,
)
from avs_cli.logio.records import FrameTransform, Scene
from avs_cli.logio.sinks import open_sink

FAST_K_A = "controller.K_a=[0.3, 0.3, 0.8, 1.5]"


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("law", ["eq5", "eq13", "eq14"])
def test_an_unchanged_rerun_reproduces_every_recorded_step_field_bit_for_bit(law, tiny_logs, tmp_path):
    log = tiny_logs(law)
    result = reprocess(log, out_dir=tmp_path / "rp", figure=False)
    recorded = [t.servo for t in read_ticks(log)]
    assert len(result.steps) == len(recorded) == 61
    for rec, new in zip(recorded, result.steps):
        for name in STEP_FIELDS:
            a, b = getattr(rec, name), getattr(new, name)
            if isinstance(a, np.ndarray):
                assert same_bits(a, np.asarray(b, dtype=a.dtype)), (law, rec.step, name)
            else:
                assert a == b, (law, rec.step, name)
    assert result.identical and json.loads((tmp_path / "rp" / "diff.json").read_text())["identical"]


@pytest.fixture(scope="module")
def tiny_eq14_in(tiny_logs, tmp_path_factory):
    """format → the tiny eq14 run's log in that format (ticks read back and written again)."""
    return _in_formats(tiny_logs("eq14"), tmp_path_factory, "tiny")


def _in_formats(mcap: Path, tmp_path_factory, tag: str, **sink_options):
    """format → ``mcap``'s ticks written again in that format (made once each), the sink
    opened with ``sink_options``; "mcap" is ``mcap`` itself."""
    made = {"mcap": mcap}

    def make(fmt: str) -> Path:
        if fmt not in made:
            path = tmp_path_factory.mktemp(f"{tag}-{fmt}") / {"rosbag2": "log_rosbag2", "rosbag1": "log.bag"}[fmt]
            with open_sink(fmt, path, read_metadata(mcap), **sink_options) as sink:
                for tick in read_ticks(mcap):
                    sink.write(tick)
            made[fmt] = path
        return made[fmt]

    return make


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2", "rosbag1"])
def test_the_rerun_log_keeps_the_recorded_ticks_and_adds_the_rerun_steps_on_reprocess_step(
    fmt, tiny_eq14_in, tmp_path
):
    log = tiny_eq14_in(fmt)
    result = reprocess(log, [FAST_K_A], out_dir=tmp_path / "rp", figure=False)
    assert result.log_path == tmp_path / "rp" / REPROCESS_LOG_NAMES[fmt]
    assert log_format(result.log_path) == fmt
    written, recorded = list(read_ticks(result.log_path)), list(read_ticks(log))
    assert len(written) == len(recorded) == 61
    for w, r in zip(written, recorded):
        assert same_bits(w.image, r.image) and w.stamp_ns == r.stamp_ns
        assert all(same_bits(getattr(w.servo, n), getattr(r.servo, n)) for n in STEP_FIELDS)
    rerun = list(read_steps(result.log_path, REPROCESS_STEP_TOPIC))
    assert [stamp for stamp, _ in rerun] == [t.stamp_ns for t in recorded]
    for (_, back), step in zip(rerun, result.steps, strict=True):
        for name in STEP_FIELDS:
            assert same_bits(
                getattr(back, name), np.asarray(getattr(step, name), dtype=np.asarray(getattr(back, name)).dtype)
            ), name
    assert not all(same_bits(b.command, r.servo.command) for (_, b), r in zip(rerun, recorded))


def test_the_rerun_log_copies_the_recorded_messages_byte_for_byte(tiny_logs, tmp_path):
    log = tiny_logs("eq14")
    result = reprocess(log, [FAST_K_A], out_dir=tmp_path / "rp")

    def raw(path):
        return [(m.topic, m.stamp_ns, bytes(m.data)) for t in read_recorded_ticks(path) for m in t.messages]

    assert raw(result.log_path) == raw(log)
    assert {p.name for p in (tmp_path / "rp").iterdir()} >= {"reprocess.mcap", "diff.json", "diff.png", "scenario.yaml"}


def test_an_unchanged_rerun_log_holds_the_recorded_steps_twice_bit_for_bit(tiny_logs, tmp_path):
    result = reprocess(tiny_logs("eq14"), out_dir=tmp_path / "rp", figure=False)
    recorded = [t.servo for t in read_ticks(result.log_path)]
    rerun = [step for _, step in read_steps(result.log_path, REPROCESS_STEP_TOPIC)]
    assert len(rerun) == len(recorded) == 61
    for a, b in zip(recorded, rerun):
        assert all(same_bits(getattr(a, n), getattr(b, n)) for n in STEP_FIELDS), a.step


def test_changed_gains_change_only_the_counterfactual_commands(tiny_logs, tmp_path):
    diff = reprocess(tiny_logs("eq14"), [FAST_K_A], out_dir=tmp_path / "rp", write_log=False, figure=False).diff
    fields = diff["fields"]
    for image_or_recorded in ("points", "affine", "tracker_scores", "J_a_hat", "J_x_hat"):
        assert fields[image_or_recorded]["ticks_differing"] == 0, image_or_recorded
    assert fields["command"]["ticks_differing"] > 0
    assert "command" in diff["depends_on"]["counterfactual (never sent to the robot)"]
    assert diff["mode"].startswith("open loop")
    whole = diff["command"]["whole_run"]
    assert set(whole["rms"]) == set(diff["joints"]) and max(whole["peak"].values()) > 0
    assert diff["command"]["phases"][0]["name"] == "rest"


def test_a_changed_tracker_changes_the_image_dependent_results(tiny_logs, tmp_path):
    diff = reprocess(tiny_logs("eq14"), ["tracker.subpixel=false"], out_dir=tmp_path / "rp",
                     write_log=False, figure=False).diff
    assert diff["fields"]["points"]["ticks_differing"] > 0


def test_many_gain_sets_over_one_log_equal_single_reruns_bit_for_bit(tiny_logs, tmp_path):
    log = tiny_logs("eq14")
    # the first, second and fourth share their structure: they run stacked (offline_batch)
    sets = [[], [FAST_K_A], ["tracker.subpixel=false"], ["controller.K_a=[0.1, 0.1, 0.5, 1.0]"]]
    recorded, t_s, joints, runs = reprocess_many(log, sets)
    assert len(recorded) == len(t_s) == 61 and len(joints) == 6
    for i, (overrides, run) in enumerate(zip(sets, runs)):
        single = reprocess(log, overrides, out_dir=tmp_path / f"one{i}", write_log=False, figure=False)
        assert run.error is None and len(run.steps) == len(single.steps)
        for a, b in zip(run.steps, single.steps):
            for name in STEP_FIELDS:
                assert same_bits(getattr(a, name), getattr(b, name)), (overrides, a.step, name)


def test_a_truncated_log_is_rerun_up_to_its_last_readable_tick_and_says_so(tiny_logs, tmp_path):
    data = tiny_logs("eq14").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    readable = sum(1 for _ in read_ticks(cut))
    assert 0 < readable < 61
    diff = reprocess(cut, out_dir=tmp_path / "rp", write_log=False, figure=False).diff
    assert diff["ticks"] == readable and diff["identical"]
    assert "truncated" in diff["stopped"] and f"{readable} readable ticks of 61" in diff["stopped"]


def test_a_file_that_is_not_a_log_is_a_log_error(tmp_path):
    bogus = tmp_path / "notes.mcap"
    bogus.write_text("hello")
    with pytest.raises(LogError, match="not a log|not an MCAP file"):
        reprocess(bogus, out_dir=tmp_path / "rp")


def test_a_log_without_images_is_a_log_error(tiny_logs, tmp_path):
    stripped = tmp_path / "no-images.mcap"
    with open(tiny_logs("eq14"), "rb") as src, open(stripped, "wb") as dst:
        source = make_reader(src)
        writer = Writer(dst)
        writer.start(profile="ros2")
        for name, metadata in ((m.name, m.metadata) for m in source.iter_metadata()):
            writer.add_metadata(name, metadata)
        channels = {}
        for schema, channel, message in source.iter_messages():
            if channel.topic == "/camera/image":
                continue
            if channel.id not in channels:
                sid = writer.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, sid)
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        writer.finish()
    with pytest.raises(LogError, match="/camera/image"):
        reprocess(stripped, out_dir=tmp_path / "rp")


def test_parameters_that_do_not_fit_the_recorded_points_are_rejected(tiny_logs, tmp_path):
    J_x0 = [[1, 0, 0, 1, 0, 1]] * 10
    with pytest.raises(AvsError, match="points|markers|J_x0"):
        reprocess(tiny_logs("eq14"), ["tracker.n_markers=5", f"controller.J_x0={J_x0}", "estimator.rho_x=1.0"],
                  out_dir=tmp_path / "rp")


def test_an_override_the_recording_fixes_is_rejected(tiny_logs, tmp_path):
    with pytest.raises(ScenarioError, match="camera is fixed by the recording"):
        reprocess(tiny_logs("eq14"), ["camera.width_px=320"], out_dir=tmp_path / "rp")


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2", "rosbag1"])
def test_a_rerun_log_cannot_be_rerun_as_if_it_were_recorded(fmt, tiny_eq14_in, tmp_path):
    result = reprocess(tiny_eq14_in(fmt), [FAST_K_A], out_dir=tmp_path / "rp", figure=False)
    with pytest.raises(LogError, match="open-loop re-run"):
        reprocess(result.log_path, out_dir=tmp_path / "again")


def scene_bytes(path):
    """topic → (log time, bytes) of the log's /tf_static and /robot_description messages."""
    return {m.topic: (m.stamp_ns, bytes(m.data)) for m in read_scene_messages(path)}


@pytest.fixture(scope="module")
def tiny_eq14_with_scene_in(tiny_logs, tmp_path_factory):
    """format → the tiny eq14 run's log in that format with a scene (the live MCAP log as it is)."""
    scene = Scene(
        static_transforms=(FrameTransform("world", "base_link", np.diag([1.0, -1.0, -1.0, 1.0])),),
        robot_description='<robot name="pa10"><link name="base_link"/></robot>',
    )
    return _in_formats(tiny_logs("eq14"), tmp_path_factory, "tiny-scene", scene=scene)


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2", "rosbag1"])
def test_the_rerun_log_carries_the_recordings_tf_static_and_robot_description_byte_for_byte(
    fmt, tiny_eq14_with_scene_in, tmp_path
):
    log = tiny_eq14_with_scene_in(fmt)
    recorded = scene_bytes(log)
    assert set(recorded) == {"/tf_static", "/robot_description"}
    result = reprocess(log, [FAST_K_A], out_dir=tmp_path / "rp", figure=False)
    assert scene_bytes(result.log_path) == recorded
    summary = summarize(result.log_path)
    assert summary.count("/tf_static") == summary.count("/robot_description") == 1
    assert summary.count("/avs/scenario") == 1


def test_the_live_logs_urdf_reaches_the_rerun_log(tiny_logs, tmp_path):
    result = reprocess(tiny_logs("eq14"), out_dir=tmp_path / "rp", figure=False)
    with open(result.log_path, "rb") as f:
        reader = make_reader(f)
        urdf = [m for _, channel, m in reader.iter_messages() if channel.topic == "/robot_description"]
    assert len(urdf) == 1 and b"<robot" in urdf[0].data and b"PA10" in urdf[0].data.upper()


def test_a_recording_without_a_scene_gives_a_rerun_log_without_one(tiny_eq14_in, tmp_path):
    log = tiny_eq14_in("rosbag1")  # written without a scene
    assert read_scene_messages(log) == ()
    result = reprocess(log, out_dir=tmp_path / "rp", figure=False)
    assert result.identical
    summary = summarize(result.log_path)
    assert summary.count("/tf_static") == summary.count("/robot_description") == 0

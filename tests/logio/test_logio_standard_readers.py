"""Standard tools open our logs: the plain mcap reader, mcap_ros2's decoder, rosbags."""

from __future__ import annotations

import numpy as np
import pytest
from logio_factories import METADATA, SCENARIO_YAML
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from avs_cli.geometry import rotation_from_quaternion
from avs_cli.logio import msgs
from avs_cli.logio.convert import CAMERA_FRAME, ONCE_TOPICS, TICK_TOPICS, TOPICS
from avs_cli.logio.reader import read_metadata, read_scenario_yaml


@pytest.fixture
def log(write_log):
    return write_log(10)


def decoded_messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return list(reader.iter_decoded_messages())


def test_the_plain_mcap_reader_opens_the_log_with_ros2_profile_and_encodings(log) -> None:
    path, _ = log
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary is not None
    assert {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()} == TOPICS
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}


def test_mcap_ros2_decodes_every_message(log) -> None:
    path, ticks = log
    decoded = decoded_messages(path)
    assert len(decoded) == len(ONCE_TOPICS) + len(TICK_TOPICS) * len(ticks)
    images = [d.decoded_message for d in decoded if d.channel.topic == "/camera/image"]
    assert bytes(images[3].data) == ticks[3].image.tobytes()
    steps = [d.decoded_message for d in decoded if d.channel.topic == "/avs/step"]
    np.testing.assert_array_equal(steps[2].j_x_hat, ticks[2].servo.J_x_hat.reshape(-1))


def test_our_cdr_bytes_equal_mcap_ros2_serializer_bytes(log) -> None:
    path, _ = log
    encoders = {t: serialize_dynamic(t, text)[t] for t, text in msgs.SCHEMAS.items()}
    for schema, _, message, decoded in decoded_messages(path):
        assert bytes(encoders[schema.name](decoded)) == message.data, schema.name


def test_rosbags_deserializes_every_message_from_the_embedded_schema(log) -> None:
    path, ticks = log
    store = get_typestore(Stores.EMPTY)
    with open(path, "rb") as f:
        messages = list(make_reader(f).iter_messages())
    for schema, _, _ in messages:
        store.register(get_types_from_msg(schema.data.decode(), schema.name))
    decoded = [store.deserialize_cdr(m.data, s.name) for s, _, m in messages]
    truths = [d for d in decoded if d.__msgtype__ == msgs.TRUTH_STEP_TYPE]
    np.testing.assert_array_equal(truths[4].w_t_c, ticks[4].w_T_c.reshape(-1))


def test_standard_schemas_match_the_ros2_humble_definitions() -> None:
    humble = get_typestore(Stores.ROS2_HUMBLE)
    for typename in (
        msgs.IMAGE_TYPE,
        msgs.JOINT_STATE_TYPE,
        msgs.TF_MESSAGE_TYPE,
        msgs.STRING_TYPE,
        msgs.CAMERA_INFO_TYPE,
        msgs.IMAGE_MARKER_TYPE,
    ):
        for name, (_, fielddefs) in get_types_from_msg(msgs.SCHEMAS[typename], typename).items():
            assert fielddefs == humble.fielddefs[name][1], name


def test_log_time_publish_time_and_header_stamp_are_the_tick_stamp(log) -> None:
    path, ticks = log
    stamps = {t.stamp_ns for t in ticks}
    for _, channel, message, decoded in decoded_messages(path):
        assert message.log_time == message.publish_time
        if channel.topic in ONCE_TOPICS:
            assert message.log_time == ticks[0].stamp_ns
        assert message.log_time in stamps
        if channel.topic in ("/tf", "/tf_static"):
            stamps_in = [t.header.stamp for t in decoded.transforms]
        elif channel.topic == "/camera/image/annotations":
            stamps_in = [a.timestamp for a in (*decoded.circles, *decoded.points)]
        elif hasattr(decoded, "header"):
            stamps_in = [decoded.header.stamp]
        else:  # std_msgs/String
            stamps_in = []
        for stamp in stamps_in:
            assert stamp.sec * 1_000_000_000 + stamp.nanosec == message.log_time


def test_the_scenario_is_the_first_message_and_the_metadata_record_is_avs(log) -> None:
    path, _ = log
    first = decoded_messages(path)[0]
    assert first.channel.topic == "/avs/scenario"
    assert first.decoded_message.data == SCENARIO_YAML
    with open(path, "rb") as f:
        records = list(make_reader(f).iter_metadata())
    assert [(r.name, r.metadata) for r in records] == [("avs", METADATA)]
    assert read_metadata(path) == METADATA
    assert read_scenario_yaml(path) == SCENARIO_YAML


def test_every_chunk_is_zstd_compressed(log) -> None:
    path, _ = log
    chunks = [r for r in StreamReader(str(path), emit_chunks=True).records if isinstance(r, Chunk)]
    assert chunks
    assert {c.compression for c in chunks} == {"zstd"}


def test_images_are_mono8_in_the_camera_frame(log) -> None:
    path, ticks = log
    image = next(
        d.decoded_message for d in decoded_messages(path) if d.channel.topic == "/camera/image"
    )
    height, width = ticks[0].image.shape
    assert (image.encoding, image.header.frame_id) == ("mono8", "camera_optical_frame")
    assert (image.height, image.width, image.step, image.is_bigendian) == (height, width, width, 0)


def test_tf_without_arm_links_holds_the_world_to_camera_and_world_to_target_poses(log) -> None:
    path, ticks = log
    tfs = [d.decoded_message for d in decoded_messages(path) if d.channel.topic == "/tf"]
    for tick, tf in zip(ticks, tfs, strict=True):
        poses = {t.child_frame_id: t for t in tf.transforms}
        assert {t.header.frame_id for t in tf.transforms} == {"world"}
        for child, w_T_x in ((CAMERA_FRAME, tick.w_T_c), ("target", tick.w_T_t)):
            transform = poses[child].transform
            q = [
                transform.rotation.x,
                transform.rotation.y,
                transform.rotation.z,
                transform.rotation.w,
            ]
            t = [transform.translation.x, transform.translation.y, transform.translation.z]
            np.testing.assert_allclose(
                rotation_from_quaternion(np.array(q)), w_T_x[:3, :3], atol=1e-12
            )
            np.testing.assert_array_equal(t, w_T_x[:3, 3])


def test_joint_states_hold_all_joints_without_effort(log) -> None:
    path, ticks = log
    joints = next(
        d.decoded_message for d in decoded_messages(path) if d.channel.topic == "/joint_states"
    )
    assert tuple(joints.name) == ticks[0].joints.names
    np.testing.assert_array_equal(joints.position, ticks[0].joints.position_rad)
    np.testing.assert_array_equal(joints.velocity, ticks[0].joints.velocity_rad_s)
    assert len(joints.effort) == 0

"""avs reprocess over bags avs did not write: ROS 1 / ROS 2 bags written here by rosbags itself,
with topic names that are not ours, a synthetic view (four dark discs drifting right) and
joint states from a made-up 3-joint arm plus a gripper the setup does not control."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore
from typer.testing import CliRunner

from avs_cli.cli import app
from avs_cli.errors import LogError, ScenarioError
from avs_cli.experiment.foreign import grey_image, load_setup, reprocess_foreign
from avs_cli.logio import reader

IMAGE_TOPIC = "/my/cam/image_raw"
JOINT_TOPIC = "/my/joints"
WIDTH, HEIGHT = 160, 120
FRAMES = 12
#: disc centres (column, row) [px] in frame 0; they drift DRIFT_PX right per frame
CENTRES0 = np.array([[50.0, 40.0], [110.0, 40.0], [110.0, 80.0], [50.0, 80.0]])
DRIFT_PX = 0.5
DISC_RADIUS_PX = 6.0
JOINTS = ["arm_a", "arm_b", "arm_c"]
#: joint increment per frame [rad] of arm_a, arm_b, arm_c
DQ_RAD = np.array([0.002, -0.001, 0.0005])
FRAME_NS = 33_000_000
START_NS = 1_600_000_000_000_000_000

runner = CliRunner()


def disc_image(k: int) -> np.ndarray:
    """Frame k: light background, four dark anti-aliased discs at CENTRES0 + k·DRIFT_PX in x."""
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    image = np.full((HEIGHT, WIDTH), 220.0)
    for cx, cy in CENTRES0 + [k * DRIFT_PX, 0.0]:
        coverage = np.clip(DISC_RADIUS_PX + 0.5 - np.hypot(cols - cx, rows - cy), 0.0, 1.0)
        image -= 190.0 * coverage
    return np.rint(image).astype(np.uint8)


def _header(store, stamp_ns: int, seq: int, frame_id: str):
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    fields = {"stamp": Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), "frame_id": frame_id}
    if "seq" in Header.__dataclass_fields__:  # ROS 1 headers have a sequence number
        fields["seq"] = seq
    return Header(**fields)


def _image_msg(store, k: int, encoding: str):
    grey = disc_image(k)
    if encoding == "mono8":
        data, step = grey.reshape(-1), WIDTH
    elif encoding in ("rgb8", "bgr8"):
        data, step = np.repeat(grey[:, :, None], 3, axis=2).reshape(-1), 3 * WIDTH
    else:  # an encoding the reader must refuse
        data, step = np.repeat(grey, 2).reshape(-1), 2 * WIDTH
    Image = store.types["sensor_msgs/msg/Image"]
    stamp = START_NS + k * FRAME_NS
    return stamp, Image(header=_header(store, stamp, k, "cam"), height=HEIGHT, width=WIDTH, encoding=encoding,
                        is_bigendian=0, step=step, data=np.ascontiguousarray(data, dtype=np.uint8))


def _joint_msgs(store):
    """Joint states at twice the frame rate, half a frame period before each image's stamp
    and between images: nearest-previous pairs image k with the state at k·FRAME_NS - 1 ms."""
    JointState = store.types["sensor_msgs/msg/JointState"]
    out = []
    for half in range(2 * FRAMES):
        k = half / 2
        stamp = START_NS + int(round(k * FRAME_NS)) - 1_000_000
        q = np.concatenate([[0.3], 0.1 + DQ_RAD * k])  # gripper first: order is not ours
        out.append((stamp, JointState(header=_header(store, stamp, half, ""), name=["gripper", *JOINTS], position=q,
                                      velocity=np.zeros(4), effort=np.zeros(0))))
    return out


def write_bag(path: Path, kind: str, encoding: str = "mono8") -> Path:
    """A bag of FRAMES images on IMAGE_TOPIC and joint states on JOINT_TOPIC (ros1 / ros2)."""
    if kind == "ros1":
        store = get_typestore(Stores.ROS1_NOETIC)
        writer, serialize = Writer1(path), store.serialize_ros1
    else:
        store = get_typestore(Stores.ROS2_HUMBLE)
        writer, serialize = Writer2(path, version=8), store.serialize_cdr
    with writer:
        cam = writer.add_connection(IMAGE_TOPIC, "sensor_msgs/msg/Image", typestore=store)
        joints = writer.add_connection(JOINT_TOPIC, "sensor_msgs/msg/JointState", typestore=store)
        messages = [(stamp, joints, msg, "sensor_msgs/msg/JointState") for stamp, msg in _joint_msgs(store)]
        for k in range(FRAMES):
            stamp, msg = _image_msg(store, k, encoding)
            messages.append((stamp, cam, msg, "sensor_msgs/msg/Image"))
        for stamp, connection, message, msgtype in sorted(messages, key=lambda m: m[0]):
            writer.write(connection, stamp, serialize(message, msgtype))
    return path


def write_setup(path: Path, **changes) -> Path:
    setup = {
        "joints": JOINTS,
        "units": {"joint": "deg", "angle": "deg"},
        "initial_points": CENTRES0.tolist(),
        "tracker": {"template_px": 15, "search_px": 5, "min_marker_area_px": 4},
        "controller": {
            "law": "eq14",
            "J_a0": [[5, 0, 1], [0, -5, 1], [0.1, 0.1, 0.2], [1, 1, -1]],
            "J_x0": [[1, 0, 1], [0, -1, 1], [2, 0, 1], [0, -2, 1], [3, 0, 1], [0, -3, 1], [4, 0, 1], [0, -4, 1]],
            "K_a": [0.1, 0.1, 0.5, 0.5],
            "K_x": 0.01,
            "null_damping": 5.0,
            "rate_limit": 0.25,
        },
    }
    for key, value in changes.items():
        section, _, name = key.partition("__")
        if name:
            setup[section][name] = value
        else:
            setup[section] = value
    path.write_text(yaml.safe_dump(setup))
    return path


@pytest.fixture(params=["ros1", "ros2"])
def bag(request, tmp_path):
    """A ROS 1 bag (bgr8 images) or a ROS 2 bag (mono8 images)."""
    if request.param == "ros1":
        return write_bag(tmp_path / "robot.bag", "ros1", "bgr8")
    return write_bag(tmp_path / "robot_ros2", "ros2", "mono8")


@pytest.fixture
def setup_yaml(tmp_path):
    return write_setup(tmp_path / "setup.yaml")


def one_line_error(result):
    lines = [line for line in result.output.strip().splitlines() if line.strip()]
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


# ---- the re-run ----------------------------------------------------------------------------


def test_a_foreign_bag_is_rerun_one_step_per_image(bag, setup_yaml, tmp_path):
    result = reprocess_foreign(bag, IMAGE_TOPIC, JOINT_TOPIC, setup_yaml, out_dir=tmp_path / "out")
    assert len(result.steps) == FRAMES
    assert result.diff["ticks"] == FRAMES and result.diff["ticks_compared"] == FRAMES - 1
    assert result.diff["ticks_tracker_lost"] == 0


def test_the_tracked_points_follow_the_drifting_discs(bag, setup_yaml, tmp_path):
    result = reprocess_foreign(bag, IMAGE_TOPIC, JOINT_TOPIC, setup_yaml, out_dir=tmp_path / "out")
    tracked = np.asarray([s.points for s in result.steps])
    truth = np.asarray([CENTRES0 + [k * DRIFT_PX, 0.0] for k in range(FRAMES)])
    assert np.max(np.abs(tracked - truth)) < 0.2


def test_joint_positions_are_paired_by_nearest_previous_stamp_and_converted_to_degrees(bag, setup_yaml, tmp_path):
    result = reprocess_foreign(bag, IMAGE_TOPIC, JOINT_TOPIC, setup_yaml, out_dir=tmp_path / "out")
    expected = np.degrees(0.1 + np.outer(np.arange(FRAMES), DQ_RAD))
    np.testing.assert_allclose(result.q, expected, atol=1e-9)
    peak = result.diff["recorded_motion"]["peak"]
    np.testing.assert_allclose([peak[j] for j in JOINTS], np.degrees(np.abs(DQ_RAD)), atol=1e-9)


def test_the_output_is_an_avs_log_with_the_counterfactual_steps(bag, setup_yaml, tmp_path):
    result = reprocess_foreign(bag, IMAGE_TOPIC, JOINT_TOPIC, setup_yaml, out_dir=tmp_path / "out")
    ticks = list(reader.read_ticks(result.log_path))
    assert len(ticks) == FRAMES
    assert ticks[0].controlled_joints == tuple(JOINTS)
    for tick, step in zip(ticks, result.steps):
        np.testing.assert_array_equal(tick.servo.command_applied, step.command_applied)
        np.testing.assert_array_equal(tick.image, disc_image(step.step))
    assert reader.read_metadata(result.log_path)["reprocess_of"] == bag.name
    assert (tmp_path / "out" / "diff.png").stat().st_size > 0


def test_a_changed_gain_changes_the_commands_but_not_the_tracked_points(bag, setup_yaml, tmp_path):
    base = reprocess_foreign(bag, IMAGE_TOPIC, JOINT_TOPIC, setup_yaml, out_dir=tmp_path / "a", write_log=False)
    other = reprocess_foreign(bag, IMAGE_TOPIC, JOINT_TOPIC, setup_yaml, ["controller.K_a=[0.3,0.3,0.5,0.5]"],
                              out_dir=tmp_path / "b", write_log=False)
    assert all(np.array_equal(a.points, b.points) for a, b in zip(base.steps, other.steps))
    assert any(not np.array_equal(a.command, b.command) for a, b in zip(base.steps, other.steps))


def test_rgb8_and_bgr8_images_become_the_same_grey_image():
    store = get_typestore(Stores.ROS2_HUMBLE)
    grey = [grey_image(_image_msg(store, 3, enc)[1], "test") for enc in ("mono8", "rgb8", "bgr8")]
    assert all(np.array_equal(grey[0], g) for g in grey[1:])


# ---- bad input -----------------------------------------------------------------------------


def test_a_missing_image_topic_names_the_topics_the_bag_has(bag, setup_yaml, tmp_path):
    with pytest.raises(LogError, match=r"no topic '/cam'.*the bag has: /my/cam/image_raw, /my/joints"):
        reprocess_foreign(bag, "/cam", JOINT_TOPIC, setup_yaml, out_dir=tmp_path / "out")


def test_a_setup_with_the_wrong_number_of_joint_columns_is_refused(tmp_path):
    path = write_setup(tmp_path / "s.yaml", controller__J_a0=[[1, 0], [0, 1], [0, 0], [1, 1]])
    with pytest.raises(ScenarioError, match=r"controller.J_a0: must be 4x3, got 4x2"):
        load_setup(path)


def test_a_setup_with_an_unknown_key_is_refused(tmp_path):
    path = write_setup(tmp_path / "s.yaml", gains=[1, 2])
    with pytest.raises(ScenarioError, match=r"gains: unknown key"):
        load_setup(path)


def test_a_joint_the_bag_does_not_have_is_refused(bag, tmp_path):
    path = write_setup(tmp_path / "s.yaml", joints=["arm_a", "arm_b", "elbow"])
    with pytest.raises(LogError, match=r"has no joint 'elbow'"):
        reprocess_foreign(bag, IMAGE_TOPIC, JOINT_TOPIC, path, out_dir=tmp_path / "out")


def test_cli_reruns_a_ros2_bag_and_says_open_loop(tmp_path, setup_yaml):
    bag = write_bag(tmp_path / "robot_ros2", "ros2")
    result = runner.invoke(app, ["reprocess", str(bag), "--image-topic", IMAGE_TOPIC, "--joint-topic",
                                 JOINT_TOPIC, "--setup", str(setup_yaml), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert f"open loop re-run of robot_ros2 ({IMAGE_TOPIC}, {JOINT_TOPIC}): {FRAMES} images" in result.output
    assert json.loads((tmp_path / "out" / "diff.json").read_text())["mode"].startswith("open loop")


def test_cli_missing_topic_is_one_line_and_exit_2(tmp_path, setup_yaml):
    bag = write_bag(tmp_path / "robot.bag", "ros1")
    result = runner.invoke(app, ["reprocess", str(bag), "--image-topic", IMAGE_TOPIC, "--joint-topic",
                                 "/joint_states", "--setup", str(setup_yaml), "--out", str(tmp_path / "out")])
    assert "no topic '/joint_states'" in one_line_error(result)


def test_cli_wrong_encoding_is_one_line_and_exit_2(tmp_path, setup_yaml):
    bag = write_bag(tmp_path / "robot_ros2", "ros2", "mono16")
    result = runner.invoke(app, ["reprocess", str(bag), "--image-topic", IMAGE_TOPIC, "--joint-topic",
                                 JOINT_TOPIC, "--setup", str(setup_yaml), "--out", str(tmp_path / "out")])
    assert "image encoding 'mono16' is not supported" in one_line_error(result)


def test_cli_setup_with_wrong_dimensions_is_one_line_and_exit_2(tmp_path):
    bag = write_bag(tmp_path / "robot_ros2", "ros2")
    setup = write_setup(tmp_path / "s.yaml", controller__J_x0=[[1, 0, 1]] * 6)
    result = runner.invoke(app, ["reprocess", str(bag), "--image-topic", IMAGE_TOPIC, "--joint-topic",
                                 JOINT_TOPIC, "--setup", str(setup), "--out", str(tmp_path / "out")])
    assert "controller.J_x0: must be 8x3, got 6x3" in one_line_error(result)


def test_cli_image_topic_without_setup_is_one_line_and_exit_2(tmp_path):
    bag = write_bag(tmp_path / "robot_ros2", "ros2")
    result = runner.invoke(app, ["reprocess", str(bag), "--image-topic", IMAGE_TOPIC, "--joint-topic", JOINT_TOPIC])
    assert "needs all three of --image-topic, --joint-topic and --setup" in one_line_error(result)


def test_the_documented_example_setup_loads_and_gives_servo_parameters():
    root = Path(__file__).resolve().parents[2]
    example = root / "docs" / "examples" / "foreign-setup.yaml"
    setup = load_setup(example)
    assert setup.joints == ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]
    assert setup.n_points == 4 and setup.points_desired is None
    assert setup.servo_params() is not None
    assert "docs/examples/foreign-setup.yaml" in (root / "docs" / "foreign-bags.md").read_text()

"""The shipped Foxglove layout: the shape Foxglove imports, every topic it names in a real
avs log, and its panels' data rendered from that log with a standard reader (mcap +
mcap_ros2's decoder): the image with the annotations on the tracked points, the plot series,
and a TF tree that connects base_link to camera_optical_frame at the camera's true pose."""

from __future__ import annotations

import json
import re
from collections import defaultdict

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from testkit import PAPER, ROOT, TINY

from avs_cli.experiment.run import run_scenario
from avs_cli.experiment.scenario import load_scenario
from avs_cli.geometry import rotation_from_quaternion, transform
from avs_cli.logio.convert import TOPICS

LAYOUT = ROOT / "foxglove" / "avs-layout.json"
#: What Foxglove's layout import reads (what it writes on export).
LAYOUT_KEYS = {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
PANEL_TYPES = {"Image", "3D", "Plot"}
SCRIPT_PREFIX = "/studio_script/"


@pytest.fixture(scope="module")
def layout() -> dict:
    return json.loads(LAYOUT.read_text())


@pytest.fixture(scope="module")
def decoded(tmp_path_factory) -> dict[str, list]:
    """topic -> [(log_time, message)] of a short real run's MCAP, decoded by mcap_ros2."""
    out = tmp_path_factory.mktemp("foxglove") / "run"
    result = run_scenario(load_scenario(PAPER, TINY), out, figures=False)
    by_topic: dict[str, list] = defaultdict(list)
    with open(result.log_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, ros in reader.iter_decoded_messages(log_time_order=True):
            by_topic[channel.topic].append((message.log_time, ros))
    return by_topic


def panel_ids(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return panel_ids(node["first"]) + panel_ids(node["second"])


def named_topics(layout: dict) -> set[str]:
    """Every topic the layout reads (script outputs excluded: the layout makes those)."""
    topics: set[str] = set()
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!")[0]
        if kind in ("Image", "3D"):
            image = config.get("imageMode", {})
            topics |= {image[k] for k in ("imageTopic", "calibrationTopic") if k in image}
            topics |= set(image.get("annotations", {}))
            topics |= set(config.get("topics", {}))
            topics |= {layer["topic"] for layer in config.get("layers", {}).values() if "topic" in layer}
        if kind == "Plot":
            topics |= {path["value"].split(".")[0] for path in config["paths"]}
    for node in layout["userNodes"].values():
        (inputs,) = re.findall(r"export const inputs = \[(.*?)\];", node["sourceCode"])
        topics |= set(re.findall(r'"([^"]+)"', inputs))
    return {t for t in topics if not t.startswith(SCRIPT_PREFIX)}


def message_path(message, path: str) -> float:
    """The value of a Foxglove message path such as ``.affine[0]`` on a decoded message."""
    value = message
    for name, index in re.findall(r"\.(\w+)(?:\[(\d+)\])?", path):
        value = getattr(value, name)
        if index:
            value = value[int(index)]
    return float(value)


def test_the_layout_has_the_shape_foxglove_imports(layout) -> None:
    assert LAYOUT_KEYS <= set(layout)
    assert set(panel_ids(layout["layout"])) == set(layout["configById"])
    assert {p.split("!")[0] for p in layout["configById"]} == PANEL_TYPES
    assert all(re.fullmatch(r"[\w]+![\w-]+", p) for p in layout["configById"])
    for node in layout["userNodes"].values():
        assert set(node) == {"name", "sourceCode"}
        assert re.search(r'export const output = "/studio_script/', node["sourceCode"])
    assert layout["playbackConfig"]["speed"] > 0


def test_every_topic_the_layout_names_is_in_a_log_avs_writes(layout, decoded) -> None:
    named = named_topics(layout)
    assert {"/camera/image", "/camera/camera_info", "/camera/image/annotations",
            "/robot_description", "/avs/step"} <= named
    assert named <= set(decoded)
    assert named <= set(TOPICS)  # every format writes these
    assert all(decoded[t] for t in named)


def test_the_image_panel_draws_the_annotations_on_the_tracked_and_desired_points(layout, decoded) -> None:
    image_mode = layout["configById"]["Image!avs-image"]["imageMode"]
    images = dict(decoded[image_mode["imageTopic"]])
    infos = dict(decoded[image_mode["calibrationTopic"]])
    (annotation_topic,) = image_mode["annotations"]
    annotations = dict(decoded[annotation_topic])
    steps = dict(decoded["/avs/step"])
    assert images.keys() == infos.keys() == annotations.keys() == steps.keys()
    for stamp in list(steps)[::10]:
        image, info, ann, step = images[stamp], infos[stamp], annotations[stamp], steps[stamp]
        assert (info.width, info.height, info.header.frame_id) == (image.width, image.height, image.header.frame_id)
        assert image.encoding == "mono8" and info.k[8] == 1.0
        # Foxglove draws from the top-left corner of the top-left pixel; ours are pixel centres
        tracked, boxes = ann.points
        drawn = np.array([(p.x, p.y) for p in tracked.points])
        np.testing.assert_allclose(drawn, np.reshape(step.points, (-1, 2)) + 0.5)
        desired = np.array([(c.position.x, c.position.y) for c in ann.circles])
        np.testing.assert_allclose(desired, np.reshape(step.points_desired, (-1, 2)) + 0.5)
        assert len(boxes.points) == 8 * len(drawn)  # four edges per template box
        assert ((0 <= drawn) & (drawn <= (image.width, image.height))).all()


def test_the_plot_panels_series_resolve_to_one_finite_value_per_tick(layout, decoded) -> None:
    steps = [m for _, m in decoded["/avs/step"]]
    for panel_id, config in layout["configById"].items():
        if not panel_id.startswith("Plot!"):
            continue
        for path in config["paths"]:
            topic, _, field = path["value"].partition(".")
            if topic.startswith(SCRIPT_PREFIX):
                continue
            values = [message_path(m, "." + field) for _, m in decoded[topic]]
            assert len(values) == len(steps) and np.all(np.isfinite(values)), path["value"]
    # the four affine features: lambda starts at 1 (x_ad = [0, 0, 1, 0]), d_x moves with the target
    lam = [message_path(m, ".affine[2]") for m in steps]
    d_x = [message_path(m, ".affine[0]") for m in steps]
    assert abs(lam[0] - 1.0) < 0.01 and max(map(abs, d_x)) > 0.1


def test_the_point_error_script_reads_fields_the_step_message_has(layout, decoded) -> None:
    (node,) = layout["userNodes"].values()
    used = set(re.findall(r"m\.(\w+)", node["sourceCode"]))
    step = decoded["/avs/step"][0][1]
    assert used <= set(dir(step)) and {"points", "points_desired"} <= used


def compose(*transforms: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for t in transforms:
        T = T @ t
    return T


def as_matrix(t) -> np.ndarray:
    q = t.transform.rotation
    p = t.transform.translation
    return transform(rotation_from_quaternion(np.array([q.x, q.y, q.z, q.w])), np.array([p.x, p.y, p.z]))


def test_the_tf_tree_connects_base_link_to_the_camera_at_its_true_pose(layout, decoded) -> None:
    (static,) = [m for _, m in decoded["/tf_static"]]
    urdf = decoded["/robot_description"][0][1].data
    truths = dict(decoded["/truth/step"])
    for stamp, tf in decoded["/tf"][::15]:
        parent_of = {t.child_frame_id: (t.header.frame_id, as_matrix(t)) for t in (*static.transforms, *tf.transforms)}
        chain, frame = [], "camera_optical_frame"
        while frame in parent_of:
            frame, T = parent_of[frame][0], parent_of[frame][1]
            chain.insert(0, T)
            if frame == "base_link":
                base_T_camera = compose(*chain)
        assert frame == "world"
        w_T_c = compose(*chain)
        np.testing.assert_allclose(w_T_c, np.reshape(truths[stamp].w_t_c, (4, 4)), atol=1e-9)
        np.testing.assert_allclose(base_T_camera, w_T_c, atol=1e-9)  # the base is at the world origin
        arm_links = {t.child_frame_id for t in tf.transforms} - {"target"}
        assert all(f'<link name="{link}"' in urdf for link in arm_links | {"base_link"})

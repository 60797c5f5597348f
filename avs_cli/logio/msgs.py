"""Message definitions (ros2msg text) for every topic of an avs log.

Each ``*_SCHEMA`` constant is the full text a ROS 2 MCAP file embeds as the schema of a channel:
the type's own definition, then one block per dependency, each introduced by a line of 80
``=`` and a ``MSG: pkg/Type`` line, as rosbag2 and ``mcap_ros2`` write and read them. The
``*_MSG`` constants are the types' own definitions (what a ``.msg`` file holds).

Field names are lower case (``j_a_hat`` for the paper's Ĵ_a) because rosidl, and the parser
``mcap_ros2`` vendors from it, reject upper-case field names. Our two types state every field's
unit in a comment: the definitions travel inside the log, so a reader of the file alone has them.
"""

from __future__ import annotations

from typing import Final

#: The separator line between a definition and each of its dependencies.
DEPENDENCY_SEPARATOR: Final = "=" * 80

TIME_TYPE: Final = "builtin_interfaces/msg/Time"
TIME_MSG: Final = """\
# Time since the log's epoch (avs logs: simulated time, never the wall clock).
int32 sec       # [s]
uint32 nanosec  # [ns], 0 <= nanosec < 1e9
"""

HEADER_TYPE: Final = "std_msgs/msg/Header"
HEADER_MSG: Final = """\
# Standard metadata for higher-level stamped data types.
builtin_interfaces/Time stamp  # simulated time of the control tick
string frame_id                # frame this data is associated with
"""

STRING_TYPE: Final = "std_msgs/msg/String"
STRING_MSG: Final = """\
string data
"""

IMAGE_TYPE: Final = "sensor_msgs/msg/Image"
IMAGE_MSG: Final = """\
# An uncompressed image. (0, 0) is at the top-left corner of the image.
std_msgs/Header header  # stamp: acquisition time; frame_id: the camera (optical) frame
uint32 height           # image height, that is, number of rows [px]
uint32 width            # image width, that is, number of columns [px]
string encoding         # pixel encoding (avs: mono8)
uint8 is_bigendian      # is this data bigendian?
uint32 step             # full row length [bytes]
uint8[] data            # actual matrix data, size is (step * rows)
"""

JOINT_STATE_TYPE: Final = "sensor_msgs/msg/JointState"
JOINT_STATE_MSG: Final = """\
# The state of a set of torque controlled joints; all arrays have the length of name, or 0.
std_msgs/Header header
string[] name       # joint names
float64[] position  # [rad] (revolute) or [m] (prismatic)
float64[] velocity  # [rad/s] or [m/s]
float64[] effort    # [Nm] or [N]
"""

VECTOR3_TYPE: Final = "geometry_msgs/msg/Vector3"
VECTOR3_MSG: Final = """\
# A vector in free space.
float64 x
float64 y
float64 z
"""

QUATERNION_TYPE: Final = "geometry_msgs/msg/Quaternion"
QUATERNION_MSG: Final = """\
# An orientation in free space in quaternion form.
float64 x 0
float64 y 0
float64 z 0
float64 w 1
"""

TRANSFORM_TYPE: Final = "geometry_msgs/msg/Transform"
TRANSFORM_MSG: Final = """\
# The transform between two coordinate frames in free space.
Vector3 translation  # [m]
Quaternion rotation  # unit quaternion
"""

TRANSFORM_STAMPED_TYPE: Final = "geometry_msgs/msg/TransformStamped"
TRANSFORM_STAMPED_MSG: Final = """\
# The pose of child_frame_id in header.frame_id.
std_msgs/Header header
string child_frame_id
Transform transform
"""

TF_MESSAGE_TYPE: Final = "tf2_msgs/msg/TFMessage"
TF_MESSAGE_MSG: Final = """\
geometry_msgs/TransformStamped[] transforms
"""

POINT_TYPE: Final = "geometry_msgs/msg/Point"
POINT_MSG: Final = """\
# This contains the position of a point in free space
float64 x
float64 y
float64 z
"""

COLOR_RGBA_TYPE: Final = "std_msgs/msg/ColorRGBA"
COLOR_RGBA_MSG: Final = """\
float32 r
float32 g
float32 b
float32 a
"""

DURATION_TYPE: Final = "builtin_interfaces/msg/Duration"
DURATION_MSG: Final = """\
# Duration defines a period between two time points.
int32 sec
uint32 nanosec
"""

REGION_OF_INTEREST_TYPE: Final = "sensor_msgs/msg/RegionOfInterest"
REGION_OF_INTEREST_MSG: Final = """\
# This message is used to specify a region of interest within an image.
uint32 x_offset  # Leftmost pixel of the ROI
uint32 y_offset  # Topmost pixel of the ROI
uint32 height    # Height of ROI
uint32 width     # Width of ROI
bool do_rectify
"""

CAMERA_INFO_TYPE: Final = "sensor_msgs/msg/CameraInfo"
CAMERA_INFO_MSG: Final = """\
# This message defines meta information for a camera. In avs logs: the simulation's true
# pinhole model, for viewers only; the servo never reads it (it is uncalibrated).
std_msgs/Header header  # frame_id: the camera's optical frame (z forward, x right, y down)
uint32 height
uint32 width
string distortion_model
float64[] d
float64[9] k  # 3x3 row-major intrinsic matrix [px]
float64[9] r
float64[12] p
uint32 binning_x
uint32 binning_y
sensor_msgs/RegionOfInterest roi
"""

IMAGE_MARKER_TYPE: Final = "visualization_msgs/msg/ImageMarker"
# Two adjacent literals (one line of the definition is split in two): the text is unchanged.
IMAGE_MARKER_MSG: Final = ("""\
int32 CIRCLE=0
int32 LINE_STRIP=1
int32 LINE_LIST=2
int32 POLYGON=3
int32 POINTS=4

int32 ADD=0
int32 REMOVE=1

std_msgs/Header header
string ns  # namespace, used with id to form a unique id
int32 id   # unique id within the namespace
int32 type  # CIRCLE/LINE_STRIP/etc.
int32 action  # ADD/REMOVE
geometry_msgs/Point position  # 2D, in pixel-coords
float32 scale  # the diameter for a circle, etc.
std_msgs/ColorRGBA outline_color
uint8 filled  # whether to fill in the shape with color
std_msgs/ColorRGBA fill_color  # color [0.0-1.0]
builtin_interfaces/Duration lifetime  # How long the object should last before being """
"""automatically deleted.  0 means forever

geometry_msgs/Point[] points  # used for LINE_STRIP/LINE_LIST/POINTS/etc., 2D in pixel coords
std_msgs/ColorRGBA[] outline_colors  # a color for each line, point, etc.
""")

FOXGLOVE_POINT2_TYPE: Final = "foxglove_msgs/msg/Point2"
FOXGLOVE_POINT2_MSG: Final = """\
# foxglove_msgs/msg/Point2
# A point representing a position in 2D space

# Generated by https://github.com/foxglove/schemas

# x coordinate position
float64 x

# y coordinate position
float64 y
"""

FOXGLOVE_COLOR_TYPE: Final = "foxglove_msgs/msg/Color"
FOXGLOVE_COLOR_MSG: Final = """\
# foxglove_msgs/msg/Color
# A color in RGBA format

# Generated by https://github.com/foxglove/schemas

# Red value between 0 and 1
float64 r

# Green value between 0 and 1
float64 g

# Blue value between 0 and 1
float64 b

# Alpha value between 0 and 1
float64 a
"""

FOXGLOVE_CIRCLE_ANNOTATION_TYPE: Final = "foxglove_msgs/msg/CircleAnnotation"
FOXGLOVE_CIRCLE_ANNOTATION_MSG: Final = """\
# foxglove_msgs/msg/CircleAnnotation
# A circle annotation on a 2D image

# Generated by https://github.com/foxglove/schemas

# Timestamp of circle
builtin_interfaces/Time timestamp

# Center of the circle in 2D image coordinates (pixels).
# The coordinate uses the top-left corner of the top-left pixel of the image as the origin.
foxglove_msgs/Point2 position

# Circle diameter in pixels
float64 diameter

# Line thickness in pixels
float64 thickness

# Fill color
foxglove_msgs/Color fill_color

# Outline color
foxglove_msgs/Color outline_color
"""

FOXGLOVE_POINTS_ANNOTATION_TYPE: Final = "foxglove_msgs/msg/PointsAnnotation"
# Two adjacent literals (one line of the definition is split in two): the text is unchanged.
FOXGLOVE_POINTS_ANNOTATION_MSG: Final = ("""\
# foxglove_msgs/msg/PointsAnnotation
# An array of points on a 2D image

# Generated by https://github.com/foxglove/schemas

# Timestamp of annotation
builtin_interfaces/Time timestamp

# Unknown points annotation type
uint8 UNKNOWN=0

# Individual points: 0, 1, 2, ...
uint8 POINTS=1

# Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0
uint8 LINE_LOOP=2

# Connected line segments: 0-1, 1-2, ..., (n-1)-n
uint8 LINE_STRIP=3

# Individual line segments: 0-1, 2-3, 4-5, ...
uint8 LINE_LIST=4

# Type of points annotation to draw
uint8 type

# Points in 2D image coordinates (pixels).
# These coordinates use the top-left corner of the top-left pixel of the image as the origin.
foxglove_msgs/Point2[] points

# Outline color
foxglove_msgs/Color outline_color

# Per-point colors, if `type` is `POINTS`, or per-segment stroke colors, if `type` is `LINE_LIST`, """
"""`LINE_STRIP` or `LINE_LOOP`.
foxglove_msgs/Color[] outline_colors

# Fill color
foxglove_msgs/Color fill_color

# Stroke thickness in pixels
float64 thickness
""")

FOXGLOVE_TEXT_ANNOTATION_TYPE: Final = "foxglove_msgs/msg/TextAnnotation"
FOXGLOVE_TEXT_ANNOTATION_MSG: Final = """\
# foxglove_msgs/msg/TextAnnotation
# A text label on a 2D image

# Generated by https://github.com/foxglove/schemas

# Timestamp of annotation
builtin_interfaces/Time timestamp

# Bottom-left origin of the text label in 2D image coordinates (pixels).
# The coordinate uses the top-left corner of the top-left pixel of the image as the origin.
foxglove_msgs/Point2 position

# Text to display
string text

# Font size in pixels
float64 font_size

# Text color
foxglove_msgs/Color text_color

# Background fill color
foxglove_msgs/Color background_color
"""

FOXGLOVE_IMAGE_ANNOTATIONS_TYPE: Final = "foxglove_msgs/msg/ImageAnnotations"
FOXGLOVE_IMAGE_ANNOTATIONS_MSG: Final = """\
# foxglove_msgs/msg/ImageAnnotations
# Array of annotations for a 2D image

# Generated by https://github.com/foxglove/schemas

# Circle annotations
foxglove_msgs/CircleAnnotation[] circles

# Points annotations
foxglove_msgs/PointsAnnotation[] points

# Text annotations
foxglove_msgs/TextAnnotation[] texts
"""

SERVO_STEP_TYPE: Final = "avs_msgs/msg/ServoStep"
SERVO_STEP_MSG: Final = """\
# One control tick k of the adaptive visual servo (Hosoda, Ishida & Asada).
# P tracked points, m = 2P image coordinates, n controlled joints. Matrices are row-major.
# Image coordinates: (column, row) [px], origin at the centre of the top-left pixel.
std_msgs/Header header      # stamp: simulated time of tick k; frame_id: camera
uint32 step                 # tick index k [1]
string[] joint_names        # the n controlled joints, in the column order of J and u
string joint_unit           # unit of joint increments: deg or rad
string angle_unit           # unit of the affine rotation phi: deg or rad
float64[] points            # x(k), P x 2 [px]
float64[] points_desired    # x_d, P x 2 [px]
float64[4] affine           # x_a(k) = [d_x px, d_y px, lambda 1, phi angle_unit], eqs. (9)-(12)
float64[4] affine_desired   # x_ad, same units as affine (normally [0, 0, 1, 0])
bool affine_valid           # false when the affine fit was degenerate (det A <= 0, collinear)
uint32 rows_j_a             # rows of j_a_hat (4) [1]
float64[] j_a_hat           # J_a hat(k) after eq. (4), 4 x n [px, px, 1, angle_unit per joint_unit]
uint32 rows_j_x             # rows of j_x_hat (m) [1]
float64[] j_x_hat           # J_x hat(k) after eq. (4), m x n [px per joint_unit]
float64[] command           # u(k) from the control law, n [joint_unit per tick]
float64[] command_applied   # u(k) after limits, sent to the robot, n [joint_unit per tick]
float64[] tracker_scores    # per template: mean abs. difference at the best match, P [grey levels]
bool[] tracker_lost         # per template: the tracker lost it at k, P
bool estimator_skipped      # the estimator skipped the update at k
uint8[] tracker_status      # per template: 0 held, 1 lost by score, 2 lost by a jump, 3 re-acquired at k, P
uint32 points_used          # points the affine fit used at k [1]
string skip_reason          # why the estimator skipped: "", lost, reacquired, degenerate, stopped, no_frame
string safe_stop_reason     # "" while running; the monitor's stop reason from the stop on
float64 shear               # the part of A that x_a leaves out: s/lambda, A = [[p,q],[-q,p]] + [[r,s],[s,-r]] [1]
float64 aspect              # likewise r/lambda (x stretched against y) [1]
float64 null_share          # |u_null| / |u|: the point (eq. 14) or redundancy (eqs. 5, 13) term's share [1]
"""

FAULT_STATE_TYPE: Final = "avs_msgs/msg/FaultState"
FAULT_STATE_MSG: Final = """\
# The faults injected into the camera and the plant at tick k (the servo never sees this).
std_msgs/Header header      # stamp: simulated time of tick k; frame_id: camera
uint32 step                 # tick index k [1]
string[] active             # the faults active at k, as kind[i] (i: index in the scenario's faults)
float64[] level             # per active fault: its strength at k, 0..1 (a lighting ramp; else 1)
uint32 image_age_ticks      # how old the image the servo saw at k is (latency, repeated frames) [ticks]
bool frame_repeated         # the camera repeated its previous frame at k (a dropped frame)
uint32[] occluded_markers   # markers drawn over at k (0-based, top-left clockwise)
bool frame_skipped          # no image reached the servo at k (a dropped frame, mode skip)
"""

TRUTH_STEP_TYPE: Final = "avs_msgs/msg/TruthStep"
TRUTH_STEP_MSG: Final = """\
# Ground truth at tick k, for evaluation only: the servo never sees it.
# Shapes and units as in avs_msgs/ServoStep of the same tick (same stamp and step).
std_msgs/Header header   # stamp: simulated time of tick k; frame_id: camera
uint32 step              # tick index k [1]
float64[] points_true    # projected marker centres, P x 2 [px]
float64[] j_a_true       # finite-difference true J_a, 4 x n [px, px, 1, angle_unit per joint_unit]
float64[] j_x_true       # finite-difference true J_x, m x n [px per joint_unit]
float64[16] w_t_c        # w_T_c: camera pose in the world, 4 x 4 row-major [m] (exact; /tf rounds)
float64[16] w_t_t        # w_T_t: target pose in the world, 4 x 4 row-major [m]
"""


def _schema(own: str, *dependencies: tuple[str, str]) -> str:
    """Concatenate a definition with its dependencies the way ROS 2 MCAP files embed them."""
    blocks = [own]
    for typename, text in dependencies:
        package, _, name = typename.split("/")
        blocks.append(f"{DEPENDENCY_SEPARATOR}\nMSG: {package}/{name}\n{text}")
    return "".join(blocks)


_HEADER_DEPS: Final = ((HEADER_TYPE, HEADER_MSG), (TIME_TYPE, TIME_MSG))

STRING_SCHEMA: Final = _schema(STRING_MSG)
IMAGE_SCHEMA: Final = _schema(IMAGE_MSG, *_HEADER_DEPS)
JOINT_STATE_SCHEMA: Final = _schema(JOINT_STATE_MSG, *_HEADER_DEPS)
TF_MESSAGE_SCHEMA: Final = _schema(
    TF_MESSAGE_MSG,
    (TRANSFORM_STAMPED_TYPE, TRANSFORM_STAMPED_MSG),
    *_HEADER_DEPS,
    (TRANSFORM_TYPE, TRANSFORM_MSG),
    (VECTOR3_TYPE, VECTOR3_MSG),
    (QUATERNION_TYPE, QUATERNION_MSG),
)
CAMERA_INFO_SCHEMA: Final = _schema(
    CAMERA_INFO_MSG, *_HEADER_DEPS, (REGION_OF_INTEREST_TYPE, REGION_OF_INTEREST_MSG)
)
IMAGE_MARKER_SCHEMA: Final = _schema(
    IMAGE_MARKER_MSG,
    *_HEADER_DEPS,
    (POINT_TYPE, POINT_MSG),
    (COLOR_RGBA_TYPE, COLOR_RGBA_MSG),
    (DURATION_TYPE, DURATION_MSG),
)
FOXGLOVE_IMAGE_ANNOTATIONS_SCHEMA: Final = _schema(
    FOXGLOVE_IMAGE_ANNOTATIONS_MSG,
    (FOXGLOVE_CIRCLE_ANNOTATION_TYPE, FOXGLOVE_CIRCLE_ANNOTATION_MSG),
    (TIME_TYPE, TIME_MSG),
    (FOXGLOVE_POINT2_TYPE, FOXGLOVE_POINT2_MSG),
    (FOXGLOVE_COLOR_TYPE, FOXGLOVE_COLOR_MSG),
    (FOXGLOVE_POINTS_ANNOTATION_TYPE, FOXGLOVE_POINTS_ANNOTATION_MSG),
    (FOXGLOVE_TEXT_ANNOTATION_TYPE, FOXGLOVE_TEXT_ANNOTATION_MSG),
)
SERVO_STEP_SCHEMA: Final = _schema(SERVO_STEP_MSG, *_HEADER_DEPS)
TRUTH_STEP_SCHEMA: Final = _schema(TRUTH_STEP_MSG, *_HEADER_DEPS)
FAULT_STATE_SCHEMA: Final = _schema(FAULT_STATE_MSG, *_HEADER_DEPS)

#: Full embedded schema text per message type, for every type an avs log uses.
SCHEMAS: Final[dict[str, str]] = {
    STRING_TYPE: STRING_SCHEMA,
    IMAGE_TYPE: IMAGE_SCHEMA,
    JOINT_STATE_TYPE: JOINT_STATE_SCHEMA,
    TF_MESSAGE_TYPE: TF_MESSAGE_SCHEMA,
    CAMERA_INFO_TYPE: CAMERA_INFO_SCHEMA,
    IMAGE_MARKER_TYPE: IMAGE_MARKER_SCHEMA,
    FOXGLOVE_IMAGE_ANNOTATIONS_TYPE: FOXGLOVE_IMAGE_ANNOTATIONS_SCHEMA,
    SERVO_STEP_TYPE: SERVO_STEP_SCHEMA,
    TRUTH_STEP_TYPE: TRUTH_STEP_SCHEMA,
    FAULT_STATE_TYPE: FAULT_STATE_SCHEMA,
}

#: foxglove_msgs (Foxglove's published ROS 2 definitions), in dependency order: not in the ROS
#: distributions' type stores, so registered like our own types.
FOXGLOVE_MSGS: Final[dict[str, str]] = {
    FOXGLOVE_POINT2_TYPE: FOXGLOVE_POINT2_MSG,
    FOXGLOVE_COLOR_TYPE: FOXGLOVE_COLOR_MSG,
    FOXGLOVE_CIRCLE_ANNOTATION_TYPE: FOXGLOVE_CIRCLE_ANNOTATION_MSG,
    FOXGLOVE_POINTS_ANNOTATION_TYPE: FOXGLOVE_POINTS_ANNOTATION_MSG,
    FOXGLOVE_TEXT_ANNOTATION_TYPE: FOXGLOVE_TEXT_ANNOTATION_MSG,
    FOXGLOVE_IMAGE_ANNOTATIONS_TYPE: FOXGLOVE_IMAGE_ANNOTATIONS_MSG,
}

#: Our own types' definitions (the standard ones are in every ROS 2 type store).
OWN_MSGS: Final[dict[str, str]] = {
    SERVO_STEP_TYPE: SERVO_STEP_MSG,
    TRUTH_STEP_TYPE: TRUTH_STEP_MSG,
    FAULT_STATE_TYPE: FAULT_STATE_MSG,
}

#: The standard (ROS 2 Humble) types an avs log uses, with their definitions as above.
STANDARD_MSGS: Final[dict[str, str]] = {
    TIME_TYPE: TIME_MSG,
    DURATION_TYPE: DURATION_MSG,
    HEADER_TYPE: HEADER_MSG,
    STRING_TYPE: STRING_MSG,
    COLOR_RGBA_TYPE: COLOR_RGBA_MSG,
    IMAGE_TYPE: IMAGE_MSG,
    CAMERA_INFO_TYPE: CAMERA_INFO_MSG,
    REGION_OF_INTEREST_TYPE: REGION_OF_INTEREST_MSG,
    JOINT_STATE_TYPE: JOINT_STATE_MSG,
    POINT_TYPE: POINT_MSG,
    VECTOR3_TYPE: VECTOR3_MSG,
    QUATERNION_TYPE: QUATERNION_MSG,
    TRANSFORM_TYPE: TRANSFORM_MSG,
    TRANSFORM_STAMPED_TYPE: TRANSFORM_STAMPED_MSG,
    TF_MESSAGE_TYPE: TF_MESSAGE_MSG,
    IMAGE_MARKER_TYPE: IMAGE_MARKER_MSG,
}

#: Every type an avs log uses (a ROS 2 log; the ROS 1 spelling is made from these).
LOG_MSGS: Final[dict[str, str]] = {**STANDARD_MSGS, **FOXGLOVE_MSGS, **OWN_MSGS}

"""The simulated plant: a PA-10-like arm with an eye-in-hand camera and a moving planar target.

``World`` is a context manager around one pybullet DIRECT client (never GUI). The arm is
driven by pybullet's position motors (rate- and torque-limited, never teleported during a
run); the target is kinematic and follows the scripted motions of ``TargetConfig``.

Frames (names follow ``a_T_b`` = pose of frame b in frame a):

- ``w``: world; the arm base sits at its origin, z up.
- ``f``: the tool flange (URDF link ``flange``); tool z is the last link's axis.
- ``c``: the camera, OpenCV convention: x right in the image, y down, z the optical axis
  (= tool z), optical centre ``CameraConfig.offset_m`` along tool z from the flange.
- ``t``: the target: origin at the plate centre, axes those of the initial camera frame.

Ground truth (``intrinsics``, ``project_markers``, poses) is for the log only: the servo
pipeline never sees it.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import resources
from types import TracebackType

import cv2
import numpy as np
import numpy.typing as npt

from avs_cli.errors import SimError
from avs_cli.geometry import axis_rotation, quaternion_from_rotation, rpy_matrix
from avs_cli.sim._pybullet import pb
from avs_cli.sim.config import PA10_JOINTS, SimConfig
from avs_cli.sim.motion import Transform, target_offset, validate_motion
from avs_cli.sim.warp_camera import WarpCamera

FloatArray = npt.NDArray[np.float64]

#: The arm model shipped with this package.
URDF_RESOURCE = "pa10.urdf"
#: The URDF link whose frame is the tool flange.
FLANGE_LINK = "flange"
#: Standard gravity [m/s^2].
STANDARD_GRAVITY_M_S2 = 9.80665
#: Relative tolerance for "period_s is an integer multiple of physics_dt_s".
SUBSTEP_RELATIVE_TOLERANCE = 1e-9

#: Rotation of the camera frame in the flange frame: optical axis = tool z, image y = tool x
#: (at the start pose tool x points down), image x = -tool y (right, seen along the axis).
F_R_C: FloatArray = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
#: OpenCV camera frame -> OpenGL camera frame (y up, z backward), for pybullet's view matrix.
GL_T_CV: FloatArray = np.diag([1.0, -1.0, -1.0, 1.0])
#: Flat shading, so each surface renders at one uniform grey level, whatever its angle.
LIGHT_AMBIENT = 1.0
LIGHT_DIFFUSE = 0.0
LIGHT_SPECULAR = 0.0


# One rotation implementation for the whole project (avs_cli.geometry); these names are kept
# for the module's own use.
_rpy_matrix = rpy_matrix
_axis_rotation = axis_rotation


def _quaternion_xyzw(R: FloatArray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), pybullet's order, of the rotation matrix ``R``."""
    x, y, z, w = quaternion_from_rotation(R)
    return (float(x), float(y), float(z), float(w))


def _translation(x: float, y: float, z: float) -> FloatArray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


@dataclass(frozen=True)
class _ChainJoint:
    """One joint of the base-to-flange chain, as written in the URDF."""

    name: str
    revolute: bool
    parent_T_joint: FloatArray  # (4, 4) fixed origin of the joint in its parent link
    axis: FloatArray  # (3,) unit axis in the joint frame
    parent_link: str = ""
    child_link: str = ""


class ArmKinematics:
    """Forward kinematics of the base-to-flange chain, read from the URDF (numpy, no pybullet).

    Used for truth projections at hypothetical joint configurations without touching the
    physics state; it is checked against pybullet's own link poses in the tests.
    """

    def __init__(self, urdf_text: str, tip_link: str = FLANGE_LINK) -> None:
        root = ET.fromstring(urdf_text)
        by_child: dict[str, ET.Element] = {}
        for joint in root.iter("joint"):
            child = joint.find("child")
            if child is not None:
                by_child[child.attrib["link"]] = joint
        chain: list[_ChainJoint] = []
        link = tip_link
        while link in by_child:
            joint = by_child[link]
            origin = joint.find("origin")
            xyz = [0.0, 0.0, 0.0]
            rpy = [0.0, 0.0, 0.0]
            if origin is not None:
                xyz = [float(v) for v in origin.attrib.get("xyz", "0 0 0").split()]
                rpy = [float(v) for v in origin.attrib.get("rpy", "0 0 0").split()]
            parent_T_joint = _translation(*xyz)
            parent_T_joint[:3, :3] = _rpy_matrix(*rpy)
            axis_el = joint.find("axis")
            axis_text = axis_el.attrib["xyz"] if axis_el is not None else "1 0 0"  # URDF default
            axis = np.array([float(v) for v in axis_text.split()])
            kind = joint.attrib["type"]
            if kind not in ("revolute", "fixed"):
                name = joint.attrib["name"]
                raise SimError(f"arm URDF joint {name!r} has unsupported type {kind!r}")
            unit_axis = axis / np.linalg.norm(axis)
            parent = joint.find("parent")
            assert parent is not None
            chain.append(
                _ChainJoint(
                    joint.attrib["name"], kind == "revolute", parent_T_joint, unit_axis,
                    parent_link=parent.attrib["link"], child_link=link,
                )
            )
            link = parent.attrib["link"]
        self._chain = tuple(reversed(chain))
        self.joint_names: tuple[str, ...] = tuple(j.name for j in self._chain if j.revolute)

    def link_transforms(self, q_rad: FloatArray) -> list[tuple[str, str, Transform]]:
        """(parent link, child link, parent_T_child (4, 4)) of every joint of the chain, base
        first, for joint angles ``q_rad`` (n,) [rad] ordered as ``joint_names``: the transforms
        a ``robot_state_publisher`` would put on /tf (fixed joints included)."""
        transforms = []
        i = 0
        for joint in self._chain:
            T = joint.parent_T_joint.copy()
            if joint.revolute:
                T[:3, :3] = T[:3, :3] @ _axis_rotation(joint.axis, float(q_rad[i]))
                i += 1
            transforms.append((joint.parent_link, joint.child_link, T))
        return transforms

    def w_T_tip(self, q_rad: FloatArray) -> Transform:
        """Pose (4, 4) of the tip link in the base frame for joint angles ``q_rad`` (n,) [rad],
        ordered as ``joint_names``."""
        T = np.eye(4)
        i = 0
        for joint in self._chain:
            T = T @ joint.parent_T_joint
            if joint.revolute:
                R = _axis_rotation(joint.axis, float(q_rad[i]))
                T[:3, :3] = T[:3, :3] @ R
                i += 1
        return T


def _disc_mesh(radius_m: float, segments: int, z_m: float) -> tuple[list[list[float]], list[int]]:
    """A flat polygon (triangle fan) of ``segments`` sides in the plane z = ``z_m``."""
    vertices = [[0.0, 0.0, z_m]]
    for k in range(segments):
        a = 2.0 * math.pi * k / segments
        vertices.append([radius_m * math.cos(a), radius_m * math.sin(a), z_m])
    indices: list[int] = []
    for k in range(segments):
        # wound so that the face normal is -z: toward the camera
        indices += [0, 1 + (k + 1) % segments, 1 + k]
    return vertices, indices


class World:
    """The pybullet plant. Use as a context manager; the constructor only validates and stores.

    >>> with World(SimConfig()) as world:          # doctest: +SKIP
    ...     image = world.render()                   # (H, W) uint8
    ...     world.command(np.zeros(6))               # joint increments [rad]
    ...     world.advance()                          # one control period
    """

    def __init__(self, config: SimConfig) -> None:
        arm = config.arm
        if arm.locked_joint not in PA10_JOINTS and arm.locked_joint != "none":  # none: all seven
            raise SimError(
                f"locked_joint {arm.locked_joint!r} is not one of {', '.join(PA10_JOINTS)}"
            )
        unknown = sorted(set(arm.start_deg) - set(PA10_JOINTS))
        if unknown:
            raise SimError(
                f"start_deg names unknown joints {unknown}; joints are {', '.join(PA10_JOINTS)}"
            )
        if arm.physics_dt_s <= 0.0 or config.period_s <= 0.0:
            raise SimError("period_s and physics_dt_s must be positive")
        substeps = round(config.period_s / arm.physics_dt_s)
        if substeps < 1 or abs(substeps * arm.physics_dt_s - config.period_s) > (
            SUBSTEP_RELATIVE_TOLERANCE * config.period_s
        ):
            raise SimError(
                f"period_s {config.period_s} is not an integer multiple of "
                f"physics_dt_s {arm.physics_dt_s}"
            )
        if not 0.0 < arm.velocity_scale:
            raise SimError("velocity_scale must be positive")
        cam = config.camera
        if cam.width_px < 1 or cam.height_px < 1 or not 0.0 < cam.fov_deg < 180.0:
            raise SimError("camera needs a positive image size and 0 < fov_deg < 180")
        if cam.renderer not in ("pybullet", "warp"):
            raise SimError(f"camera renderer must be 'pybullet' or 'warp', got {cam.renderer!r}")
        for motion in config.target.motions:
            validate_motion(motion)
        self._config = config
        self._substeps = substeps
        self._client: int | None = None

    # ------------------------------------------------------------------ lifecycle

    def __enter__(self) -> World:
        if self._client is not None:
            raise SimError("World is already open")
        self._client = pb.connect(pb.DIRECT)
        if self._client < 0:
            self._client = None
            raise SimError("cannot start a pybullet DIRECT client")
        try:
            self._build()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._client is not None:
            pb.disconnect(physicsClientId=self._client)
            self._client = None

    def _cid(self) -> int:
        if self._client is None:
            raise SimError("World is not open: use it as a context manager (with World(cfg) as w)")
        return self._client

    def _build(self) -> None:
        cid = self._cid()
        cfg = self._config
        arm = cfg.arm
        pb.resetSimulation(physicsClientId=cid)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=arm.physics_dt_s, deterministicOverlappingPairs=1, physicsClientId=cid
        )
        pb.setGravity(0.0, 0.0, -STANDARD_GRAVITY_M_S2 if arm.gravity else 0.0, physicsClientId=cid)

        urdf = resources.files("avs_cli.sim").joinpath(URDF_RESOURCE)
        with resources.as_file(urdf) as urdf_path:
            self._arm = pb.loadURDF(
                str(urdf_path),
                useFixedBase=True,
                flags=pb.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=cid,
            )
            #: the arm's URDF text (what a log's /robot_description carries)
            self.urdf_text = urdf_path.read_text()
            #: numpy forward kinematics of the same URDF, for truth at hypothetical joints
            self.kinematics = ArmKinematics(self.urdf_text)

        index: dict[str, int] = {}
        flange_index = -1
        lower, upper, effort, velocity = [], [], [], []
        for j in range(pb.getNumJoints(self._arm, physicsClientId=cid)):
            info = pb.getJointInfo(self._arm, j, physicsClientId=cid)
            if info[12].decode() == FLANGE_LINK:
                flange_index = j
            if info[2] == pb.JOINT_REVOLUTE:
                index[info[1].decode()] = j
        if (
            tuple(index) != PA10_JOINTS
            or self.kinematics.joint_names != PA10_JOINTS
            or flange_index < 0
        ):
            raise SimError(
                f"arm URDF must have revolute joints {PA10_JOINTS} and a {FLANGE_LINK!r} link"
            )
        for name in PA10_JOINTS:
            info = pb.getJointInfo(self._arm, index[name], physicsClientId=cid)
            lower.append(info[8])
            upper.append(info[9])
            effort.append(info[10])
            velocity.append(info[11])
        self._joint_index = tuple(index[n] for n in PA10_JOINTS)
        self._flange_index = flange_index
        self._lower_rad = np.array(lower)
        self._upper_rad = np.array(upper)
        self._effort_nm = np.array(effort)
        self._max_velocity_rad_s = np.array(velocity) * arm.velocity_scale
        self._controlled_mask = np.array([n != arm.locked_joint for n in PA10_JOINTS])
        self._controlled_names = tuple(n for n in PA10_JOINTS if n != arm.locked_joint)

        start_rad = np.array([math.radians(arm.start_deg.get(n, 0.0)) for n in PA10_JOINTS])
        outside = [
            n for n, q, lo, hi in zip(PA10_JOINTS, start_rad, lower, upper) if not lo <= q <= hi
        ]
        if outside:
            raise SimError(f"start_deg is outside the joint limits for {', '.join(outside)}")
        for j, q in zip(self._joint_index, start_rad):
            pb.resetJointState(self._arm, j, float(q), 0.0, physicsClientId=cid)
        self._targets_rad = start_rad.copy()
        self._clipped = np.zeros(len(self._controlled_names), dtype=bool)
        self._send_motor_targets()

        cam = cfg.camera
        self._f_T_c = _translation(0.0, 0.0, cam.offset_m)
        self._f_T_c[:3, :3] = F_R_C
        self._w_T_c0 = self.kinematics.w_T_tip(start_rad) @ self._f_T_c
        self._w_T_t0 = self._w_T_c0 @ _translation(0.0, 0.0, cfg.target.distance_m)
        self._projection = pb.computeProjectionMatrixFOV(
            cam.fov_deg, cam.width_px / cam.height_px, cam.near_m, cam.far_m, physicsClientId=cid
        )
        fy = 0.5 * cam.height_px / math.tan(math.radians(cam.fov_deg) / 2.0)
        # Pixel (0, 0)'s centre is at (0, 0). pybullet's tiny renderer samples pixel (col, row)
        # at the viewport point (col, H - 1 - row) of a viewport spanning [0, W] x [0, H] (y
        # up), i.e. at pixel corners, not centres: so the principal point is (W/2, H/2 - 1),
        # not ((W-1)/2, (H-1)/2). Measured against rendered disc centroids in the tests.
        self._K = np.array(
            [[fy, 0.0, 0.5 * cam.width_px], [0.0, fy, 0.5 * cam.height_px - 1.0], [0.0, 0.0, 1.0]]
        )

        self._build_target()
        self._warp: WarpCamera | None = None  # built on first use
        self._drawn: tuple[int, int, int, int] | None = None  # drawn_box of the last render
        self._w_T_f_tick = -1  # the tick w_T_f() was last computed at (none yet)
        self._w_T_f = np.eye(4)
        self._tick = 0
        self._w_T_t = self._w_T_t0.copy()
        self._place_target()

    def _build_target(self) -> None:
        cid = self._cid()
        tgt = self._config.target
        half_t = 0.5 * tgt.plate_thickness_m
        plate = pb.createVisualShape(
            pb.GEOM_BOX,
            halfExtents=[0.5 * tgt.size_m, 0.5 * tgt.size_m, half_t],
            rgbaColor=[tgt.plate_grey, tgt.plate_grey, tgt.plate_grey, 1.0],
            physicsClientId=cid,
        )
        # markers face the camera: target -z is toward it
        z_m = -(half_t + tgt.marker_standoff_m)
        vertices, indices = _disc_mesh(tgt.marker_radius_m, tgt.marker_segments, 0.0)
        disc = pb.createVisualShape(
            pb.GEOM_MESH,
            vertices=vertices,
            indices=indices,
            rgbaColor=[tgt.marker_grey, tgt.marker_grey, tgt.marker_grey, 1.0],
            physicsClientId=cid,
        )
        h = 0.5 * tgt.marker_spacing_m
        # top-left, top-right, bottom-right, bottom-left in the initial image (x right, y down)
        self._t_markers = np.array([[-h, -h, z_m], [h, -h, z_m], [h, h, z_m], [-h, h, z_m]])
        n = len(self._t_markers)
        self._target = pb.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=plate,
            linkMasses=[0.0] * n,
            linkCollisionShapeIndices=[-1] * n,
            linkVisualShapeIndices=[disc] * n,
            linkPositions=self._t_markers.tolist(),
            linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * n,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[pb.JOINT_FIXED] * n,
            linkJointAxis=[[0.0, 0.0, 1.0]] * n,
            physicsClientId=cid,
        )

    def _place_target(self) -> None:
        self._w_T_t = self._w_T_t0 @ target_offset(self._config.target.motions, self.t_s)
        pb.resetBasePositionAndOrientation(
            self._target,
            self._w_T_t[:3, 3].tolist(),
            _quaternion_xyzw(self._w_T_t[:3, :3]),
            physicsClientId=self._cid(),
        )

    def _send_motor_targets(self) -> None:
        cid = self._cid()
        gain = self._config.arm.position_gain
        for k, j in enumerate(self._joint_index):
            pb.setJointMotorControl2(
                self._arm,
                j,
                pb.POSITION_CONTROL,
                targetPosition=float(self._targets_rad[k]),
                maxVelocity=float(self._max_velocity_rad_s[k]),
                force=float(self._effort_nm[k]),
                positionGain=gain,
                physicsClientId=cid,
            )

    # ------------------------------------------------------------------ stepping

    @property
    def config(self) -> SimConfig:
        return self._config

    @property
    def tick(self) -> int:
        """Number of control periods advanced since the start."""
        self._cid()
        return self._tick

    @property
    def t_s(self) -> float:
        """Simulated time since the start [s], exactly ``tick * period_s``."""
        return self._tick * self._config.period_s

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return self._substeps

    @property
    def controlled_joints(self) -> tuple[str, ...]:
        """The controlled joint names, base to tip (all but ``locked_joint``; all seven for "none")."""
        return tuple(n for n in PA10_JOINTS if n != self._config.arm.locked_joint)

    @property
    def joint_limits_rad(self) -> tuple[FloatArray, FloatArray]:
        """(lower (7,), upper (7,)) position limits [rad] of all joints, base to tip."""
        self._cid()
        return self._lower_rad.copy(), self._upper_rad.copy()

    @property
    def max_velocity_rad_s(self) -> FloatArray:
        """(7,) motor speed limits [rad/s] (URDF limit × ``velocity_scale``)."""
        self._cid()
        return self._max_velocity_rad_s.copy()

    @property
    def last_clipped(self) -> npt.NDArray[np.bool_]:
        """(6,) which controlled joints' targets the last ``command`` clipped to a limit."""
        self._cid()
        return self._clipped.copy()

    def motor_targets_rad(self) -> FloatArray:
        """(7,) current motor target angles [rad] of all joints."""
        self._cid()
        return self._targets_rad.copy()

    def command(self, increment_rad: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Add ``increment_rad`` (6,) [rad] to the controlled joints' motor targets.

        Targets are clipped to the joint limits; returns (6,) bool, True where clipped.
        The motors then move toward the targets within their speed and torque limits.
        """
        self._cid()
        u = np.asarray(increment_rad, dtype=np.float64)
        if u.shape != (len(self._controlled_names),):
            raise SimError(
                f"command needs {len(self._controlled_names)} joint increments, got shape {u.shape}"
            )
        if not np.all(np.isfinite(u)):
            raise SimError("command contains a non-finite joint increment")
        wanted = self._targets_rad[self._controlled_mask] + u
        lo = self._lower_rad[self._controlled_mask]
        hi = self._upper_rad[self._controlled_mask]
        clipped_targets = np.clip(wanted, lo, hi)
        self._clipped = clipped_targets != wanted
        self._targets_rad[self._controlled_mask] = clipped_targets
        self._send_motor_targets()
        return self._clipped.copy()

    def advance(self) -> None:
        """Step physics for one control period, then move the target to its pose at the new time."""
        cid = self._cid()
        for _ in range(self._substeps):
            pb.stepSimulation(physicsClientId=cid)
        self._tick += 1
        self._place_target()

    # ------------------------------------------------------------------ state

    def joint_state(self) -> tuple[tuple[str, ...], FloatArray, FloatArray]:
        """(names of all 7 joints, positions (7,) [rad], velocities (7,) [rad/s]), base to tip."""
        states = pb.getJointStates(self._arm, self._joint_index, physicsClientId=self._cid())
        position = np.array([s[0] for s in states])
        velocity = np.array([s[1] for s in states])
        return PA10_JOINTS, position, velocity

    def _positions_rad(self) -> FloatArray:
        return self.joint_state()[1]

    def controlled_positions_rad(self) -> FloatArray:
        """(6,) measured angles [rad] of the controlled joints, base to tip."""
        return self._positions_rad()[self._controlled_mask]

    def w_T_f(self) -> Transform:
        """Pose (4, 4) of the tool flange in the world, at the current joint angles."""
        # the joints move only in advance(): one forward kinematics per tick serves every caller
        if self._w_T_f_tick != self._tick:
            self._w_T_f = self.kinematics.w_T_tip(self._positions_rad())
            self._w_T_f_tick = self._tick
        return self._w_T_f.copy()

    def w_T_c(self) -> Transform:
        """Pose (4, 4) of the camera in the world (x right, y down, z optical axis)."""
        return self.w_T_f() @ self._f_T_c

    def f_T_c(self) -> Transform:
        """Pose (4, 4) of the camera (optical convention) in the flange frame; fixed."""
        self._cid()
        return self._f_T_c.copy()

    def link_transforms(self) -> list[tuple[str, str, Transform]]:
        """(parent link, child link, parent_T_child) of every URDF joint, base to flange, at
        the measured joint angles (see :meth:`ArmKinematics.link_transforms`)."""
        return self.kinematics.link_transforms(self._positions_rad())

    def w_T_t(self) -> Transform:
        """Pose (4, 4) of the target in the world (origin at the plate centre)."""
        self._cid()
        return self._w_T_t.copy()

    # ------------------------------------------------------------------ camera

    def render(self) -> npt.NDArray[np.uint8]:
        """The camera image (H, W) uint8 grey at the current true camera and target poses,
        from the configured ``camera.renderer``."""
        if self._config.camera.renderer == "warp":
            image = self.render_warp()
            if image is not None:
                self._drawn = self._warp.drawn if self._warp is not None else None
                return image
        self._drawn = None
        return self.render_pybullet()

    def drawn_box(self) -> tuple[int, int, int, int] | None:
        """Where the last :meth:`render` drew (x, y, w, h) [px], every pixel outside it one grey
        level, if the renderer knows (the warp camera does; None for pybullet's): the fault
        layer's blur then filters near it without reading the image to find it."""
        return self._drawn

    def render_warp(self) -> npt.NDArray[np.uint8] | None:
        """The warp camera's image (``avs_cli.sim.warp_camera``) at the current poses, whatever
        ``camera.renderer`` says; None when the target plane is not wholly in front of the
        camera (``render`` then falls back to pybullet's renderer)."""
        self._cid()
        if self._warp is None:
            cfg = self._config
            self._warp = WarpCamera(cfg.camera, cfg.target, self._K, float(self._t_markers[0, 2]))
        return self._warp.render(np.linalg.inv(self.w_T_c()) @ self._w_T_t)

    def render_pybullet(self) -> npt.NDArray[np.uint8]:
        """pybullet's tiny-renderer image (H, W) uint8 at the current poses, whatever
        ``camera.renderer`` says."""
        cid = self._cid()
        cam = self._config.camera
        view = (GL_T_CV @ np.linalg.inv(self.w_T_c())).T.reshape(-1).tolist()
        _, _, rgba, _, _ = pb.getCameraImage(
            cam.width_px,
            cam.height_px,
            viewMatrix=view,
            projectionMatrix=self._projection,
            renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            shadow=0,
            lightAmbientCoeff=LIGHT_AMBIENT,
            lightDiffuseCoeff=LIGHT_DIFFUSE,
            lightSpecularCoeff=LIGHT_SPECULAR,
            physicsClientId=cid,
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(cam.height_px, cam.width_px, 4)
        return cv2.cvtColor(rgba, cv2.COLOR_RGBA2GRAY)

    def intrinsics(self) -> FloatArray:
        """Ground-truth camera matrix K (3, 3) [px] of ``render``; pixel (0, 0)'s centre is
        at (0, 0)."""
        self._cid()
        return self._K.copy()

    def camera_jacobian(self) -> tuple[FloatArray, FloatArray]:
        """(J_v (3, 6), J_ω (3, 6)): the camera's optical-centre velocity [m/rad] and angular
        velocity [rad/rad] in the world frame per controlled joint [rad], at the measured joints
        (pybullet's ``calculateJacobian`` of the flange link at the camera's position)."""
        cid = self._cid()
        q = self._positions_rad()
        # the point is given in the flange link's URDF frame (measured: not its inertial frame)
        local = self._f_T_c[:3, 3]
        zeros = [0.0] * len(q)
        linear, angular = pb.calculateJacobian(
            self._arm, self._flange_index, local.tolist(), q.tolist(), zeros, zeros, physicsClientId=cid
        )
        return (
            np.array(linear)[:, self._controlled_mask],
            np.array(angular)[:, self._controlled_mask],
        )

    def marker_points_world(self) -> FloatArray:
        """(4, 3) marker disc centres in the world [m]: top-left, top-right, bottom-right,
        bottom-left as seen in the initial image."""
        self._cid()
        return self._t_markers @ self._w_T_t[:3, :3].T + self._w_T_t[:3, 3]

    def project_markers(self, q_controlled_rad: npt.ArrayLike | None = None) -> FloatArray:
        """(4, 2) true pinhole projection [px] of the marker centres for the current target pose.

        With ``q_controlled_rad`` (6,) [rad] the camera is placed by forward kinematics at that
        controlled-joint configuration (the locked joint at its measured angle); the physics
        state is untouched. ``None`` uses the current measured joints.
        """
        q = self._positions_rad()
        if q_controlled_rad is not None:
            qc = np.asarray(q_controlled_rad, dtype=np.float64)
            if qc.shape != (len(self._controlled_names),):
                raise SimError(
                    f"project_markers needs {len(self._controlled_names)} joint angles, "
                    f"got shape {qc.shape}"
                )
            q[self._controlled_mask] = qc
        w_T_c = self.kinematics.w_T_tip(q) @ self._f_T_c
        R, p = w_T_c[:3, :3], w_T_c[:3, 3]
        c_points = (self.marker_points_world() - p) @ R  # R^T (x - p), row-wise
        uvw = c_points @ self._K.T
        return uvw[:, :2] / uvw[:, 2:3]

    # ------------------------------------------------------------------ faults

    def marker_radius_px(self) -> FloatArray:
        """(4,) projected radius [px] of each marker disc at the current poses (f·r / depth)."""
        w_T_c = self.w_T_c()
        depth = (self.marker_points_world() - w_T_c[:3, 3]) @ w_T_c[:3, 2]
        return self._K[1, 1] * self._config.target.marker_radius_m / np.maximum(depth, 1e-9)

    def bump_camera(self, c_T_bumped: npt.ArrayLike) -> None:
        """Move the camera on its mount by ``c_T_bumped`` (4, 4), given in the camera frame, for
        the rest of the run (a fault: avs_cli.sim.faults). Rendering and truth follow it."""
        self._cid()
        T = np.asarray(c_T_bumped, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise SimError(f"bump_camera needs a finite 4x4 transform, got shape {T.shape}")
        self._f_T_c = self._f_T_c @ T

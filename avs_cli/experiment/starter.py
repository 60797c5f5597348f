"""Starting points: ``avs new NAME`` (a commented scenario to edit) and ``avs run --duration``
(any scenario, shorter).

``--set duration_s=15`` on the paper's scenario is refused because its later motions end
after 15 s; :func:`shortened` drops those motions instead and says which.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Final

from avs_cli.errors import ScenarioError
from avs_cli.experiment.scenario import Scenario, apply_override, load_raw, scenario_from_mapping

#: Scenario names: what ``name`` accepts (letters, digits, ``_.-``, not starting with a dot).
_NAME: Final = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")

#: ``avs new``'s scenario: the paper's numbers on a small, quick setup, every field commented.
TEMPLATE: Final = """\
# {name}: a scenario to start from (written by `avs new {name}`).
# Run it: avs run {file}        Every field: README, "Scenario reference".
# Units are in the names; joint increments and phi in degrees (units: below).
name: {name}
description: A short first try - one move right on small images; edit me.
seed: 0                     # seeds the only randomness: camera noise
duration_s: 6.0             # simulated time [s]; every motion must end by then
period_s: 0.033             # control (and camera) period [s]
units: {{joint: deg, angle: deg}}
arm:
  # start angles [deg] of the PA-10's S1 S2 S3 E1 E2 W1 W2: the camera looks horizontally
  start_deg: {{S1: 0.0, S2: 20.0, S3: 0.0, E1: 40.0, E2: 0.0, W1: 30.0, W2: 0.0}}
  locked_joint: S3          # held still; the other six are controlled (J has 6 columns)
camera: {{width_px: 160, height_px: 160, fov_deg: 40.0}}   # small images run fast
tracker: {{template_px: 11, search_px: 6, min_marker_area_px: 4}}  # sized for 160 px
target:
  distance_m: 2.0           # the planar target with four dark markers, in front of the camera
  motions:                  # there and back; axes in the initial camera frame
    - {{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 4.0}}   # [m], [s]
features: {{origin: desired_centroid}}  # measure X and X_d from the desired points' centroid
estimator: {{kind: fixed, rho_a: 1.0, rho_x: 1.0, W0: 1.0}}  # eq. (4) with fixed W_i
controller:
  law: eq14                 # affine features first, the points in their null space
  J_a0:                     # J_a hat(0): 4 x 6, the paper's initial guess
    - [ 5,  0,  0, 5,  0, 1]
    - [ 0, -5, -1, 1, -5, 1]
    - [ 1,  1,  1, 1,  0, 2]
    - [-5,  1,  1, 1,  1, 1]
  J_x0:                     # J_x hat(0): 8 x 6 (four points, x and y)
    - [1,  0,  0, 1,  0, 1]
    - [0, -1, -1, 1, -1, 1]
    - [2,  0,  0, 1,  0, 2]
    - [0, -2, -1, 1, -1, 2]
    - [3,  0,  0, 1,  0, 1]
    - [0, -3, -1, 3, -1, 1]
    - [4,  0,  0, 4,  0, 1]
    - [0, -4, -1, 1, -4, 1]
  K_a: [0.03, 0.03, 0.8, 1.5]   # gains on d_x, d_y, lambda, phi
  K_x: 0.001                # gain on the points (eq. 14's null-space term)
  null_damping: 5.0         # mu of the damped {{J_x N_a}}+ (0: the paper's plain inverse)
  rate_limit: 0.25          # largest |u_j| per tick [deg]; 0 = none
log: {{format: mcap}}         # mcap, rosbag2 (storage mcap or sqlite3) or rosbag1
"""


def new_scenario(name: str, path: Path | None = None) -> Path:
    """Write :data:`TEMPLATE` for ``name`` to ``path`` (default ``NAME.yaml``); never over an
    existing file (ScenarioError)."""
    if not _NAME.fullmatch(name):
        raise ScenarioError(f"scenario name {name!r}: use letters, digits and _.- (not a leading dot)")
    path = Path(path) if path is not None else Path(f"{name}.yaml")
    text = TEMPLATE.format(name=name, file=path)
    try:
        with open(path, "x") as f:  # "x": fails if anything is there, a dangling symlink included
            f.write(text)
    except FileExistsError:
        raise ScenarioError(f"{path} exists; not overwriting it (give another NAME or --out)") from None
    except OSError as error:
        raise ScenarioError(f"cannot write {path}: {error.strerror}") from None
    return path


def _motion_label(motion: Any) -> str:
    if not isinstance(motion, dict):
        return repr(motion)
    window = f"{motion.get('start_s', '?')}-{motion.get('end_s', '?')} s"
    return f"{motion.get('kind', '?')} {motion.get('axis', '?')} ({window})"


def shortened(
    path: Path, overrides: list[str] | tuple[str, ...], duration_s: float
) -> tuple[Scenario, list[str]]:
    """The scenario at ``path`` (with ``overrides``) run for ``duration_s`` [s]: the target
    motions that end later are dropped (their labels returned), the rest are unchanged. When a
    motion is dropped the scenario's ``expect:`` block goes too (returned as a last label): its
    lines speak of the whole path, and may name phases that are no longer there."""
    if not duration_s > 0.0:
        raise ScenarioError(f"--duration must be positive, got {duration_s} s")
    raw = load_raw(path)
    for assignment in overrides:
        apply_override(raw, assignment)
    raw["duration_s"] = float(duration_s)
    target = raw.get("target")
    dropped: list[str] = []
    if isinstance(target, dict) and isinstance(target.get("motions"), list):
        kept = []
        for motion in target["motions"]:
            end = motion.get("end_s") if isinstance(motion, dict) else None
            if isinstance(end, int | float) and end > duration_s:
                dropped.append(_motion_label(motion))
            else:
                kept.append(motion)
        target["motions"] = kept
    if dropped and raw.get("expect"):
        dropped.append(f"and the expect: block ({len(raw['expect'])} lines about the whole path)")
        raw["expect"] = []
    return scenario_from_mapping(raw, str(path), [*overrides, f"duration_s={duration_s}"]), dropped

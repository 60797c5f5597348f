"""The import graph is the architecture: cli → experiment → {core, sim, logio}.

The servo pipeline (core) is uncalibrated: it must not import the simulation, pybullet, the
log layer or anything above it. sim and logio don't import each other.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "avs_cli"

FORBIDDEN = {
    "core": ("avs_cli.sim", "avs_cli.logio", "avs_cli.experiment", "avs_cli.cli",
             "pybullet", "matplotlib", "mcap", "rosbags"),
    "sim": ("avs_cli.logio", "avs_cli.experiment", "avs_cli.cli", "avs_cli.core"),
    "logio": ("avs_cli.sim", "avs_cli.experiment", "avs_cli.cli", "pybullet"),
    "experiment": ("avs_cli.cli",),
}


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_no_layer_imports_what_is_above_or_beside_it(layer):
    offenders = []
    for path in sorted((PACKAGE / layer).rglob("*.py")):
        for name in imported_modules(path):
            if any(name == bad or name.startswith(bad + ".") for bad in FORBIDDEN[layer]):
                offenders.append(f"{path.relative_to(PACKAGE)} imports {name}")
    assert not offenders, "\n".join(offenders)


@pytest.mark.parametrize("modules", [
    "avs_cli.core.step, avs_cli.core.tracker",
    # the offline re-run (avs reprocess, avs compare --offline): recorded images and commands
    # through the servo, with its parameters from experiment.build; the plant is experiment.plant
    "avs_cli.experiment.reprocess, avs_cli.experiment.offline_batch, avs_cli.experiment.build",
])
def test_importing_the_servo_step_loads_neither_pybullet_nor_the_simulation(modules):
    code = (
        f"import sys, {modules};"
        "bad = [m for m in sys.modules if m == 'pybullet' or m.startswith('avs_cli.sim')];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_servo_step_signature_takes_only_an_image_and_its_own_state():
    # The pipeline's inputs are the image, its own state and parameters, and (offline) the
    # recorded applied command: nothing that could carry intrinsics, poses or kinematics.
    import inspect

    from avs_cli.core.step import servo_step

    parameters = inspect.signature(servo_step).parameters
    assert list(parameters)[:4] == ["state", "image", "params", "applied_prev"]
    # The study's two named inputs from outside (issue 12), keyword-only and None by default:
    # the oracle baseline's TRUE J_x (ground truth, used by controller.law oracle_ibvs only)
    # and a redundancy vector from the arm's encoders. Nothing else may be added.
    extra = {name: p for name, p in parameters.items() if name not in list(parameters)[:4]}
    assert set(extra) == {"J_x_true", "k_r"}
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY and p.default is None for p in extra.values())

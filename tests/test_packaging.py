"""Packaging: every package avs_cli imports is declared, the version has one source, the
declared licence ships as a LICENSE file."""

from __future__ import annotations

import ast
import importlib.metadata
import re
import sys
import tomllib
from pathlib import Path

import avs_cli

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
#: import name -> distribution name, where they differ
DISTRIBUTIONS = {"cv2": "opencv-python-headless", "yaml": "pyyaml", "rerun": "rerun-sdk"}
#: imported only as a fallback for older versions of a declared package (name -> that package)
FALLBACKS = {"click": "typer"}
#: imported only behind an optional extra (name -> extra)
OPTIONAL = {"dask": "dask", "distributed": "dask"}


def requirement_names(requirements: list[str]) -> set[str]:
    return {re.split(r"[<>=!~\[; ]", r, maxsplit=1)[0].lower() for r in requirements}


def third_party_imports() -> set[str]:
    names: set[str] = set()
    for path in (ROOT / "avs_cli").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n not in ("avs_cli", "__future__")}


def test_every_imported_package_is_a_declared_dependency() -> None:
    declared = requirement_names(PYPROJECT["project"]["dependencies"])
    extras = {k: requirement_names(v) for k, v in PYPROJECT["project"]["optional-dependencies"].items()}
    missing = []
    for name in sorted(third_party_imports()):
        dist = DISTRIBUTIONS.get(name, name).lower()
        if name in FALLBACKS:
            ok = FALLBACKS[name] in declared
        elif name in OPTIONAL:
            ok = DISTRIBUTIONS.get(name, OPTIONAL[name]) in extras[OPTIONAL[name]]
        else:
            ok = dist in declared
        if not ok:
            missing.append(f"{name} ({dist})")
    assert not missing, "imported but not declared: " + ", ".join(missing)


def test_test_only_packages_are_in_the_test_extra_not_the_runtime() -> None:
    declared = requirement_names(PYPROJECT["project"]["dependencies"])
    assert "mcap-ros2-support" not in declared and "mcap_ros2" not in third_party_imports()
    assert "mcap-ros2-support" in requirement_names(PYPROJECT["project"]["optional-dependencies"]["test"])


def test_the_version_has_one_source() -> None:
    assert "version" not in PYPROJECT["project"] and "version" in PYPROJECT["project"]["dynamic"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "avs_cli.__version__"}
    assert importlib.metadata.version("avs-cli") == avs_cli.__version__


def test_the_declared_licence_ships_as_a_license_file() -> None:
    assert PYPROJECT["project"]["license"] == {"text": "MIT"}
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "the avs authors" in text

"""Fingerprints of published results: what code and which inputs made a page.

A published page (``results/<study>/README.md``) ends with a line::

    <!-- avs-fingerprint {"sha256": "...", "command": "avs claims", "inputs": [...], "avs_version": "0.1.0"} -->

``sha256`` hashes the package version, the servo, simulation and experiment code
(``avs_cli/core``, ``avs_cli/sim``, ``avs_cli/experiment``: every ``.py``, ``.c`` and ``.urdf``) and the
input files the page names (scenario and sweep files). Code is hashed without its docstrings,
comment lines and blank lines, so a reworded comment does not make a page stale, while any
change to what runs does. :func:`stale_pages` compares each committed page's recorded
fingerprint with the current one (a test does, so CI fails on a stale page, naming the command
that regenerates it).

The line also records the ``environment`` the page was made in (:func:`environment`: Python
and the libraries whose versions move its numbers or figures). It is not in the hash: a new
release of numpy must not fail every CI run. Instead ``constraints.txt`` pins the versions the
pages were made with (CI installs with it), and a test checks each page's environment against
those pins. The same code in another environment can give other numbers: the paper's run
with eq. (5) at K_x = 0.9, which oscillates, clipped 1868 commands in the environment of
15 Dec 2026 and 1492 in that of 24 Dec, from the same commit.
"""

from __future__ import annotations

import ast
import hashlib
import json
import platform
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from avs_cli import __version__

PACKAGE = Path(__file__).resolve().parents[1]
#: the parts of the package whose code makes results
CODE_DIRS = ("core", "sim", "experiment")
CODE_SUFFIXES = (".py", ".c", ".urdf")
_MARK_RE = re.compile(r"<!-- avs-fingerprint (\{.*\}) -->")
#: the installed distributions whose versions can move a page's numbers or figures: arrays and
#: linear algebra, the physics, image operations, the drawing and its PNG encoding
NUMERIC_DISTRIBUTIONS = ("numpy", "pybullet", "opencv-python-headless", "matplotlib", "pillow")


_SCOPES = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)


def _docstring_lines(tree: ast.AST) -> set[int]:
    """Lines of every module, class and function docstring. Only statements are visited (a
    ``def`` or ``class`` is a statement, never part of an expression): the same lines as a walk
    over every node, in a tenth of its time."""
    lines: set[int] = set()
    todo: list[ast.AST] = [tree]
    while todo:
        node = todo.pop()
        body = getattr(node, "body", None)
        if isinstance(node, _SCOPES) and body:
            first = body[0]
            value = first.value if isinstance(first, ast.Expr) else None
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                lines.update(range(first.lineno, (first.end_lineno or first.lineno) + 1))
        for name in ("body", "orelse", "finalbody", "handlers", "cases"):
            block = getattr(node, name, None)
            if isinstance(block, list):
                todo.extend(n for n in block if isinstance(n, (ast.stmt, ast.excepthandler, ast.match_case)))
    return lines


def normalised_source(text: str) -> str:
    """Python source without docstrings, comment-only lines, blank lines and trailing blanks
    (line-based, so the result is the same on every Python version)."""
    try:
        skip = _docstring_lines(ast.parse(text))
    except SyntaxError:
        skip = set()
    kept = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if number in skip or not stripped or stripped.startswith("#"):
            continue
        kept.append(line.rstrip())
    return "\n".join(kept)


def code_files(package: Path = PACKAGE) -> list[Path]:
    return sorted(p for d in CODE_DIRS for p in (package / d).rglob("*")
                  if p.suffix in CODE_SUFFIXES and p.is_file() and "__pycache__" not in p.parts)


@cache
def code_hash(package: Path = PACKAGE) -> str:
    """sha256 of the package's code (see the module docstring), taken once per process: the
    code a process runs is the code it imported, even if the files change under it."""
    digest = hashlib.sha256()
    for path in code_files(package):
        text = path.read_text()
        body = normalised_source(text) if path.suffix == ".py" else text
        digest.update(f"{path.relative_to(package).as_posix()}\n".encode())
        digest.update(hashlib.sha256(body.encode()).digest())
    return digest.hexdigest()


def fingerprint(inputs: Sequence[Path], root: Path, code: str | None = None) -> str:
    """sha256 of the version, the code (``code``: the :func:`code_hash` the runs were made
    with, as their batch recorded it; default: today's) and the input files (named relative
    to ``root``)."""
    digest = hashlib.sha256()
    digest.update(f"avs {__version__}\n".encode())
    digest.update((code or code_hash()).encode())
    for path in sorted(set(inputs), key=lambda p: Path(p).as_posix()):
        digest.update(f"\n{Path(path).as_posix()}\n".encode())
        digest.update(hashlib.sha256((root / path).read_bytes()).digest())
    return digest.hexdigest()


def environment() -> dict[str, str]:
    """Python's version and the installed versions of :data:`NUMERIC_DISTRIBUTIONS`."""
    return dict(_environment())


@cache
def _environment() -> tuple[tuple[str, str], ...]:
    from importlib.metadata import PackageNotFoundError, version

    found = [("python", platform.python_version())]
    for name in NUMERIC_DISTRIBUTIONS:
        try:
            found.append((name, version(name)))
        except PackageNotFoundError:
            found.append((name, "not installed"))
    return tuple(found)


def made_with() -> dict:
    """What a run's numbers depend on besides its scenario: this process's :func:`code_hash`
    and :func:`environment`. A batch records it in every row, and ``--resume`` runs a row
    again when it differs, so that a batch never mixes runs of two codes or environments (its
    ``batch.json`` code hash, which a page made from it is stamped with, holds for every row)."""
    return {"code_sha256": code_hash(), "environment": environment()}


@dataclass(frozen=True)
class Stamp:
    sha256: str
    command: str
    inputs: tuple[str, ...]
    avs_version: str
    environment: tuple[tuple[str, str], ...] = ()  # (name, version): where the page was made

    def line(self) -> str:
        data = {"sha256": self.sha256, "command": self.command, "inputs": list(self.inputs),
                "avs_version": self.avs_version, "environment": dict(self.environment)}
        return f"<!-- avs-fingerprint {json.dumps(data)} -->"


def stamp(inputs: Sequence[Path], root: Path, command: str, batches: Sequence[Path] = ()) -> Stamp:
    """The page's stamp. ``batches``: the batch folders its numbers come from; their recorded
    code hash is what the page is stamped with, so a page rebuilt from old runs (``--reuse``)
    carries the old code's fingerprint and shows as stale until the runs are made again."""
    names = tuple(sorted(Path(p).as_posix() for p in inputs))
    return Stamp(fingerprint([Path(n) for n in names], root, batch_code(batches)), command, names, __version__,
                 _environment())


def batch_code(batches: Sequence[Path]) -> str | None:
    """The code hash the batches were run with (None: no batch given; "unknown" when one did
    not record it, "mixed" when they disagree: either way not today's, so the page is stale)."""
    if not batches:
        return None
    codes = set()
    for folder in batches:
        try:
            codes.add(json.loads((Path(folder) / "batch.json").read_text()).get("code_sha256") or "unknown")
        except (OSError, ValueError):
            codes.add("unknown")
    return codes.pop() if len(codes) == 1 else "mixed"


def footer(s: Stamp) -> str:
    """The lines a page ends with: for a reader, and for the staleness check."""
    versions = ", ".join(f"{'Python' if name == 'python' else name} {v}" for name, v in s.environment)
    return (f"\n---\n\nGenerated by `{s.command}` (avs {s.avs_version}). Fingerprint `{s.sha256[:16]}`: "
            f"the servo, simulation and experiment code and the inputs ({', '.join(f'`{i}`' for i in s.inputs)}). "
            f"A test fails when the code or the inputs change and this page was not regenerated."
            + (f" Made with {versions} (`constraints.txt` pins the versions the committed pages were made "
               f"with, which a test checks: `pip install -e . -c constraints.txt`)." if versions else "")
            + f"\n\n{s.line()}\n")


def read_stamp(page_text: str) -> Stamp | None:
    m = _MARK_RE.search(page_text)
    if not m:
        return None
    data = json.loads(m.group(1))
    return Stamp(data["sha256"], data["command"], tuple(data["inputs"]), data.get("avs_version", ""),
                 tuple(data.get("environment", {}).items()))


def stale_pages(results: Path, root: Path) -> list[str]:
    """One message per published page under ``results`` whose fingerprint is not today's (or
    that has none)."""
    problems = []
    for page in sorted(results.glob("*/README.md")):
        recorded = read_stamp(page.read_text())
        rel = page.relative_to(root) if page.is_relative_to(root) else page
        if recorded is None:
            problems.append(f"{rel} has no avs-fingerprint line: regenerate it with the command that makes it")
            continue
        missing = [i for i in recorded.inputs if not (root / i).is_file()]
        if missing:
            problems.append(f"{rel}: its inputs {missing} no longer exist; regenerate it with `{recorded.command}`")
            continue
        now = fingerprint([Path(i) for i in recorded.inputs], root)
        if now != recorded.sha256:
            problems.append(f"{rel} is stale (made by other code or inputs than today's): regenerate it with "
                            f"`{recorded.command}` and commit the page with its figures")
    return problems

"""A seeded corpus of hostile inputs for every command, and the rule each case must obey.

The rule (the CLI's promise for bad input): the expected exit code (2, or 0 for corruption a
command can salvage), exactly one ``avs: error:`` line when it fails (and for a bad scenario
or ``--set`` nothing else on stderr), never a traceback, never a hang, and every input file
byte-for-byte unchanged afterwards.

:func:`generate` makes the cases (a few hundred per seed, across :data:`CATEGORIES`);
:func:`run_case` runs one in-process (typer's CliRunner under an alarm) or as a real
subprocess and returns what broke the rule (empty: passed). The tests and
``benchmarks/reliability_sweep.py`` share both.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import os
import random
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # testkit, also when run as a script
from testkit import PAPER, SHORT  # noqa: E402 - after the path it needs

#: a short, low-resolution run (so a case that wrongly validates costs seconds, not minutes):
#: testkit's short run, cut to 1 s with a motion that fits in it
BASE_OVERRIDES = [o for o in SHORT if not o.startswith(("duration_s", "target.motions"))] + [
    "duration_s=1.0",
    "target.motions=[{kind: translate, axis: right, amount: 0.03, start_s: 0.2, end_s: 0.8}]",
]
#: the log formats a corrupted-log case can start from: (log.format, log.storage, file in the run folder)
LOG_FORMATS = {
    "mcap": ("mcap", "mcap", "log.mcap"),
    "rosbag2-mcap": ("rosbag2", "mcap", "log_rosbag2"),
    "rosbag2-sqlite3": ("rosbag2", "sqlite3", "log_rosbag2"),
    "rosbag1": ("rosbag1", "mcap", "log.bag"),
}
CATEGORIES = (
    "scenario: non-finite number",
    "scenario: out of bounds",
    "scenario: wrong type",
    "scenario: ragged matrix",
    "scenario: unknown key",
    "scenario: duplicate key",
    "scenario: deep nesting",
    "scenario: long name",
    "--set: bad value",
    "path: bad scenario path",
    "path: bad log path",
    "log: corrupted",
)
TIMEOUT_S = 60.0


@dataclass(frozen=True)
class Case:
    """One hostile invocation. ``argv``: the ``avs`` arguments, ``{d}`` standing for the case's
    folder; ``make(d, logs)`` creates its input files there; ``inputs``: the paths (relative to
    the folder) that must be unchanged; ``expect_exit``: the exit codes that obey the rule;
    ``expect_in_line``: text the error line must contain; ``only_line``: stderr must be that
    one line; ``subprocess``: run as a real process."""

    category: str
    name: str
    argv: tuple[str, ...]
    make: Callable[[Path, dict[str, Path]], None]
    inputs: tuple[str, ...] = ()
    expect_exit: tuple[int, ...] = (2,)
    expect_in_line: str | None = None
    only_line: bool = True
    subprocess: bool = False
    needs_logs: bool = False
    xfail: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def id(self) -> str:
        return f"{self.category}: {self.name}"


# ---- the base scenario and its fields ----------------------------------------------------


def base_mapping() -> dict[str, Any]:
    """The resolved short scenario (every field present) as a plain YAML mapping."""
    return copy.deepcopy(_base_mapping())


@functools.cache
def _base_mapping() -> dict[str, Any]:
    from avs_cli.experiment.scenario import load_scenario, resolved_yaml

    return yaml.safe_load(resolved_yaml(load_scenario(PAPER, BASE_OVERRIDES)))


def numeric_leaves(node: Any, path: tuple = ()) -> Iterator[tuple]:
    """Paths of every number (not bool) in the mapping."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from numeric_leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from numeric_leaves(v, (*path, i))
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path


def dotted(path: tuple) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def set_at(mapping: dict, path: tuple, value: Any) -> dict:
    out = copy.deepcopy(mapping)
    node = out
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    return out


def _dump(mapping: Any) -> str:
    return yaml.dump(mapping, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False)


def _write(rel: str, text: str | bytes) -> Callable[[Path, dict[str, Path]], None]:
    def make(d: Path, logs: dict[str, Path]) -> None:
        target = d / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(text if isinstance(text, bytes) else text.encode())

    return make


def _scenario_case(category: str, name: str, mapping: Any = None, text: str | None = None,
                   expect: str | None = None, sub: bool = False) -> Case:
    body = text if text is not None else _dump(mapping)
    return Case(category, name, ("run", "{d}/s.yaml", "--quiet", "--no-figures", "--out", "{d}/out"),
                _write("s.yaml", body), inputs=("s.yaml",), expect_in_line=expect, subprocess=sub)


#: (path, values) far outside each documented bound
OUT_OF_BOUNDS: list[tuple[tuple, list[Any]]] = [
    (("duration_s",), [1e5, 3601.0, 1e12, -1.0, 0.0]),
    (("period_s",), [1e-5, 1e-9, 2.0, 0.0]),
    (("camera", "width_px"), [10**6, 4097, 16]),
    (("camera", "height_px"), [10**6, 0]),
    (("camera", "noise_std"), [1e6, -1.0]),
    (("camera", "offset_m"), [1e3]),
    (("tracker", "search_px"), [10**4, 10**9, 101]),
    (("tracker", "template_px"), [10**3 + 1, 103]),
    (("tracker", "n_markers"), [10**6]),
    (("target", "distance_m"), [1e3, 1e12, 0.0]),
    (("target", "size_m"), [1e6]),
    (("target", "motions", 0, "amount"), [1e12, 6.0, -1e3]),
    (("controller", "J_a0", 0, 0), [1e12, -1e300]),
    (("controller", "J_x0", 3, 2), [1e15]),
    (("controller", "K_a", 0), [1e12]),
    (("controller", "null_damping"), [1e300]),
    (("estimator", "W0"), [1e30]),
    (("seed",), [-1, 2**32, 2**70]),
    (("log", "start_epoch_ns"), [2**64, -5]),
    (("arm", "start_deg", "S2"), [1e9]),
]
_NONFINITE = [float("nan"), float("inf"), float("-inf")]
_WRONG_TYPES: list[Any] = ["abc", {"a": 1}, "1.0.0", [[[]]]]
_RAGGED = [("controller", "J_a0"), ("controller", "J_x0")]
_SET_BAD = [".nan", ".inf", "-.inf", "1e400", "abc", "[1, 2", "{a: ", "[" * 20 + "1" + "]" * 20,
            "!!python/object:os.system 1"]


def _typo(key: str, rng: random.Random, known: set[str]) -> str:
    for _ in range(20):
        i = rng.randrange(len(key))
        how = rng.choice(("drop", "swap", "double"))
        if how == "drop" and len(key) > 2:
            cand = key[:i] + key[i + 1:]
        elif how == "swap" and i + 1 < len(key):
            cand = key[:i] + key[i + 1] + key[i] + key[i + 2:]
        else:
            cand = key[:i] + key[i] + key[i:]
        if cand not in known and cand != key:
            return cand
    return key + "x"


def scenario_cases(rng: random.Random, n: int) -> list[Case]:
    base = base_mapping()
    leaves = list(numeric_leaves(base))
    cases: list[Case] = []
    for _ in range(n):
        path = rng.choice(leaves)
        value = rng.choice(_NONFINITE)
        cases.append(_scenario_case(CATEGORIES[0], f"{dotted(path)}={value}", set_at(base, path, value),
                                    expect=dotted(path)))
    for path, values in OUT_OF_BOUNDS:
        for value in values:
            cases.append(_scenario_case(CATEGORIES[1], f"{dotted(path)}={value!r}"[:80], set_at(base, path, value),
                                        expect=dotted(path[:2] if path[0] in ("target", "controller") else path)))
    scalar_leaves = [p for p in leaves if not any(isinstance(x, int) for x in p[1:])
                     and p[-1] not in ("K_a", "K_x", "rho_a", "rho_x")]
    for _ in range(n // 2):
        path = rng.choice(scalar_leaves)
        value = rng.choice(_WRONG_TYPES)
        cases.append(_scenario_case(CATEGORIES[2], f"{dotted(path)}={value!r}", set_at(base, path, value),
                                    expect=dotted(path)))
    for name, value in (("K_a=abc", "abc"), ("K_a={a: 1}", {"a": 1}), ("axis=diagonal", "diagonal")):
        path = ("target", "motions", 0, "axis") if name.startswith("axis") else ("controller", "K_a")
        cases.append(_scenario_case(CATEGORIES[2], name, set_at(base, path, value), expect=dotted(path)))
    for path in _RAGGED:
        for row in range(3):
            m = copy.deepcopy(base)
            m[path[0]][path[1]][row] = m[path[0]][path[1]][row][:-1]
            cases.append(_scenario_case(CATEGORIES[3], f"{dotted(path)} row {row} short", m, expect=dotted(path)))
    for k in (2, 3):
        m = copy.deepcopy(base)
        m["controller"]["K_a"] = [[1.0] * 4, [1.0] * k, [1.0] * 4, [1.0] * 4]
        cases.append(_scenario_case(CATEGORIES[3], f"K_a ragged row of {k}", m, expect="controller.K_a"))
    sections = [("",)] + [(k,) for k, v in base.items() if isinstance(v, dict) and v]
    for _ in range(n // 3):
        where = rng.choice(sections)
        node = base if where == ("",) else base[where[0]]
        key = rng.choice(sorted(str(k) for k in node))
        typo = _typo(key, rng, {str(k) for k in node})
        m = copy.deepcopy(base)
        target = m if where == ("",) else m[where[0]]
        target[typo] = target.pop(key)
        label = typo if where == ("",) else f"{where[0]}.{typo}"
        cases.append(_scenario_case(CATEGORIES[4], f"{label} (for {key})", m, expect=f"{label}: unknown key"))
    text = _dump(base)
    for key in ("duration_s", "seed", "name", "camera", "controller"):
        dup = f"{key}: {yaml.safe_dump(base[key], default_flow_style=True).strip()}\n"
        cases.append(_scenario_case(CATEGORIES[5], f"top-level {key} twice", text=text + dup,
                                    expect=f"duplicate key '{key}'"))
    nested = text.replace("  width_px: 160\n", "  width_px: 160\n  width_px: 161\n", 1)
    cases.append(_scenario_case(CATEGORIES[5], "camera.width_px twice", text=nested, expect="duplicate key 'width_px'"))
    for depth in (17, 400, 20000):
        deep = "[" * depth + "]" * depth
        cases.append(_scenario_case(CATEGORIES[6], f"a list nested {depth} deep",
                                    text=text + f"extra: {deep}\n", expect="nested deeper"))
    for depth in (17, 1000):
        cases.append(_scenario_case(CATEGORIES[6], f"a mapping nested {depth} deep",
                                    text=text + "extra: " + "{a: " * depth + "1" + "}" * depth + "\n",
                                    expect="nested deeper"))
    block = "".join("  " * i + "a:\n" for i in range(30)) + "  " * 30 + "b: 1\n"
    cases.append(_scenario_case(CATEGORIES[6], "a block mapping nested 30 deep", text=text + block,
                                expect="nested deeper"))
    bomb = "a: &a [1,1,1,1,1,1,1,1,1,1]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefg", "bcdefgh", strict=True))
    cases.append(_scenario_case(CATEGORIES[6], "anchor bomb (10^8 values)", text=text + bomb, expect="values"))
    for length in (101, 300, 10_000):
        cases.append(_scenario_case(CATEGORIES[7], f"name of {length} characters",
                                    set_at(base, ("name",), "n" * length), expect="100 characters"))
    cases.append(_scenario_case(CATEGORIES[7], "description of 20000 characters",
                                set_at(base, ("description",), "d" * 20_000), expect="description"))
    return cases


def set_cases(rng: random.Random, n: int) -> list[Case]:
    base = base_mapping()
    leaves = list(numeric_leaves(base))
    scenario = _dump(base)
    cases = []
    for _ in range(n):
        path = rng.choice(leaves)
        value = rng.choice(_SET_BAD)
        key = dotted(path)
        cases.append(Case(CATEGORIES[8], f"--set {key}={value}"[:90],
                          ("run", "{d}/s.yaml", "--quiet", "--no-figures", "--out", "{d}/out",
                           "--set", f"{key}={value}"),
                          _write("s.yaml", scenario), inputs=("s.yaml",), expect_in_line=f"--set {key}"))
    for bad in ("duration_s", "=3", "a..b=1", "camera.width_px[0]=3", "target.motions[9].amount=1",
                "controller.J_a0[0][99]=1"):
        cases.append(Case(CATEGORIES[8], f"--set {bad}",
                          ("run", "{d}/s.yaml", "--quiet", "--out", "{d}/out", "--set", bad),
                          _write("s.yaml", scenario), inputs=("s.yaml",), expect_in_line="--set"))
    return cases


# ---- bad paths ---------------------------------------------------------------------------


def _fifo(rel: str) -> Callable[[Path, dict[str, Path]], None]:
    def make(d: Path, logs: dict[str, Path]) -> None:
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        os.mkfifo(d / rel)

    return make


def _dir(rel: str) -> Callable[[Path, dict[str, Path]], None]:
    return lambda d, logs: (d / rel).mkdir(parents=True)


def _unreadable(rel: str, body: bytes) -> Callable[[Path, dict[str, Path]], None]:
    def make(d: Path, logs: dict[str, Path]) -> None:
        (d / rel).write_bytes(body)
        os.chmod(d / rel, 0)

    return make


def _nothing(d: Path, logs: dict[str, Path]) -> None:
    pass


def path_cases(rng: random.Random) -> list[Case]:
    scen = _dump(base_mapping()).encode()
    kinds: list[tuple[str, Callable[[str], Callable[[Path, dict[str, Path]], None]], str]] = [
        ("missing", lambda rel: _nothing, "no such"),
        ("directory", _dir, ""),
        ("FIFO", _fifo, "FIFO"),
        ("binary", lambda rel: _write(rel, bytes(rng.randrange(256) for _ in range(4096))), ""),
        ("empty", lambda rel: _write(rel, b""), ""),
        ("not a mapping", lambda rel: _write(rel, b"- 1\n- 2\n"), ""),
        ("not YAML", lambda rel: _write(rel, b"a: [1, 2\nb: {\n"), ""),
    ]
    if os.geteuid() != 0:  # root reads any file
        kinds.append(("unreadable", lambda rel: _unreadable(rel, scen), "permission denied"))
    cases = []
    commands = {
        "run": ("run", "{d}/x.yaml", "--quiet", "--out", "{d}/out"),
        "bench": ("bench", "{d}/x.yaml", "--duration", "0.5"),
        "compare --gains": ("compare", str(PAPER), "--gains", "{d}/x.yaml", "--out", "{d}/out", "--quiet"),
    }
    for cmd, argv in commands.items():
        for kind, make, text in kinds:
            if cmd != "run" and kind in ("not a mapping", "not YAML", "empty"):
                continue
            expect = (text or None) if not (cmd == "compare --gains" and kind == "missing") else "no such gain file"
            cases.append(Case(CATEGORIES[9], f"{cmd} with a {kind} file", argv, make("x.yaml"),
                              inputs=("x.yaml",) if kind not in ("missing", "directory", "FIFO") else (),
                              expect_in_line=expect))
    log_commands = {
        "inspect": ("inspect", "{d}/x.{ext}"),
        "replay": ("replay", "{d}/x.{ext}", "--plots", "{d}/plots"),
        "recover": ("recover", "{d}/x.{ext}", "--out", "{d}/rec.{ext}"),
        "reprocess": ("reprocess", "{d}/x.{ext}", "--no-log", "--quiet", "--out", "{d}/rp"),
        "compare --offline": ("compare", "--offline", "{d}/x.{ext}", "--gains", str(PAPER), "--out", "{d}/out",
                              "--quiet"),
    }
    for ext in ("mcap", "bag"):
        for cmd, argv in log_commands.items():
            for kind, make, text in kinds:
                if kind in ("not a mapping", "not YAML"):
                    continue
                rel = f"x.{ext}"
                cases.append(Case(CATEGORIES[10], f"{cmd} with a {kind} .{ext}",
                                  tuple(a.replace("{ext}", ext) for a in argv), make(rel),
                                  inputs=(rel,) if kind in ("binary", "empty", "unreadable") else (),
                                  expect_in_line=text or None, only_line=False))
    # a bag directory whose storage file is a FIFO
    def fifo_bag(d: Path, logs: dict[str, Path]) -> None:
        (d / "bag").mkdir()
        (d / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
        os.mkfifo(d / "bag" / "bag_0.mcap")

    for cmd in ("inspect", "reprocess"):
        cases.append(Case(CATEGORIES[10], f"{cmd} of a ROS 2 bag whose storage is a FIFO", (cmd, "{d}/bag"),
                          fifo_bag, expect_in_line="FIFO", only_line=False))
    return cases


# ---- corrupted logs ----------------------------------------------------------------------


def _storage_file(log: Path) -> Path:
    """The file of a log that holds its messages (a ROS 2 bag's .mcap or .db3)."""
    if log.is_dir():
        return next(p for p in sorted(log.iterdir()) if p.suffix in (".mcap", ".db3"))
    return log


def _corrupt(fmt: str, kind: str, where: float, length: int, seed: int) -> Callable[[Path, dict[str, Path]], None]:
    def make(d: Path, logs: dict[str, Path]) -> None:
        import shutil

        src = logs[fmt]
        dst = d / src.name
        if src.is_dir():
            shutil.copytree(src, dst)
        else:
            shutil.copy2(src, dst)
        target = _storage_file(dst)
        data = bytearray(target.read_bytes())
        at = int(where * len(data))
        r = random.Random(seed)
        if kind == "flip":
            for i in range(at, min(len(data), at + length)):
                data[i] ^= 1 << r.randrange(8)
        elif kind == "zero":
            data[at:at + length] = bytes(len(data[at:at + length]))
        elif kind == "truncate":
            del data[at:]
        target.write_bytes(bytes(data))

    return make


def log_cases(rng: random.Random, n: int) -> list[Case]:
    cases = []
    commands = {
        "inspect": ("inspect", "{log}"),
        "replay": ("replay", "{log}", "--plots", "{d}/plots"),
        "recover": ("recover", "{log}", "--out", "{d}/rec{ext}"),
        "reprocess": ("reprocess", "{log}", "--no-log", "--quiet", "--out", "{d}/rp"),
    }
    for i in range(n):
        fmt = rng.choice(sorted(LOG_FORMATS))
        kind = rng.choice(("flip", "flip", "zero", "truncate"))
        where = rng.uniform(0.02, 0.98)
        length = rng.choice((1, 1, 4, 64, 4096))
        cmd = rng.choice(sorted(commands))
        name = LOG_FORMATS[fmt][2]
        ext = ".bag" if fmt == "rosbag1" else ".mcap"
        argv = tuple(a.replace("{log}", "{d}/" + name).replace("{ext}", ext) for a in commands[cmd])
        cases.append(Case(CATEGORIES[11], f"{cmd} {fmt} {kind} {length} B at {where:.2f} (#{i})", argv,
                          _corrupt(fmt, kind, where, length, rng.randrange(2**31)), inputs=(name,),
                          expect_exit=(0, 2), only_line=False, needs_logs=True,
                          extra={"fmt": fmt, "kind": kind, "cmd": cmd}))
    return cases


def generate(seed: int = 0, scale: int = 1) -> list[Case]:
    """The corpus for ``seed``: ``scale`` 1 is the default suite's few hundred cases."""
    rng = random.Random(seed)
    cases = (scenario_cases(rng, 30 * scale) + set_cases(rng, 30 * scale) + path_cases(rng)
             + log_cases(rng, 16 * scale))
    # a handful through real processes: the console script, its exit code and its stderr
    picked = rng.sample(range(len(cases)), 4 * scale)
    return [Case(**{**c.__dict__, "subprocess": True}) if i in picked and not c.needs_logs else c
            for i, c in enumerate(cases)]


# ---- running a case ----------------------------------------------------------------------


def _hash(path: Path) -> str:
    """Content hash of a file, or of every file under a directory (names and bytes)."""
    h = hashlib.sha256()
    if path.is_dir():
        for p in sorted(path.rglob("*")):
            h.update(str(p.relative_to(path)).encode())
            if p.is_file():
                h.update(p.read_bytes())
    elif path.is_file():
        h.update(path.read_bytes())
    return h.hexdigest()


@functools.cache
def _command() -> Any:
    import typer.main

    from avs_cli.cli import app

    return typer.main.get_command(app)


class Hang(Exception):
    """The command did not finish within TIMEOUT_S."""


@contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    def fire(signum: int, frame: Any) -> None:
        raise Hang(f"no answer after {seconds:.0f} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@dataclass
class Outcome:
    exit_code: int | None
    stderr: str
    problems: list[str]


def _invoke(argv: list[str], subprocess_mode: bool, cwd: Path) -> tuple[int | None, str, str | None]:
    if subprocess_mode:
        exe = Path(sys.executable).with_name("avs")
        try:
            done = subprocess.run([str(exe), *argv], capture_output=True, text=True, timeout=TIMEOUT_S,
                                  cwd=cwd, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            return None, "", f"hang: no answer after {TIMEOUT_S:.0f} s"
        return done.returncode, done.stderr, None
    from unittest import mock

    from typer.testing import CliRunner

    old = Path.cwd()
    os.chdir(cwd)
    try:
        # typer rebuilds the click command from the type hints on every invoke (~0.1-0.5 s):
        # build it once, the same command every invoke would build
        with _alarm(TIMEOUT_S), mock.patch("typer.testing._get_command", lambda app: _command()):
            result = CliRunner().invoke(None, argv)  # type: ignore[arg-type]
    except Hang as exc:
        return None, "", f"hang: {exc}"
    finally:
        os.chdir(old)
    crash = None
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        if isinstance(result.exception, Hang):
            return None, "", f"hang: {result.exception}"
        crash = f"traceback: {result.exception.__class__.__name__}: {str(result.exception)[:200]}"
    return result.exit_code, result.stderr, crash


def run_case(case: Case, d: Path, logs: dict[str, Path]) -> Outcome:
    """Run ``case`` in the empty folder ``d``; the outcome lists what broke the rule."""
    d.mkdir(parents=True, exist_ok=True)
    case.make(d, logs)
    before = {rel: _hash(d / rel) for rel in case.inputs}
    argv = [a.replace("{d}", str(d)) for a in case.argv]
    code, stderr, crash = _invoke(argv, case.subprocess, d)
    problems = [crash] if crash else []
    if code is not None:
        if code not in case.expect_exit:
            problems.append(f"exit code {code}, expected {' or '.join(map(str, case.expect_exit))}")
        if "Traceback" in stderr:
            problems.append("a traceback on stderr")
        lines = [line for line in stderr.splitlines() if line.strip()]
        errors = [line for line in lines if line.startswith("avs: error:")]
        if code == 2 and len(errors) != 1:
            problems.append(f"{len(errors)} 'avs: error:' lines")
        if code == 2 and case.only_line and len(lines) != 1:
            problems.append(f"{len(lines)} lines on stderr, expected one")
        if code == 2 and case.expect_in_line and errors and case.expect_in_line not in errors[0]:
            problems.append(f"the error line does not mention {case.expect_in_line!r}")
        if code == 0 and 2 in case.expect_exit and 0 not in case.expect_exit:
            problems.append("accepted silently")
    for rel, digest in before.items():
        if _hash(d / rel) != digest:
            problems.append(f"input {rel} changed")
    return Outcome(code, stderr.strip()[-500:], problems)


def make_logs(folder: Path) -> dict[str, Path]:
    """One short low-resolution run per log format (the sources of the corrupted-log cases)."""
    from avs_cli.experiment.run import run_scenario
    from avs_cli.experiment.scenario import load_scenario

    logs = {}
    for fmt, (log_format, storage, name) in LOG_FORMATS.items():
        scenario = load_scenario(PAPER, [*BASE_OVERRIDES, f"log.format={log_format}", f"log.storage={storage}"])
        out = folder / fmt
        run_scenario(scenario, out, figures=False)
        logs[fmt] = out / name
    return logs

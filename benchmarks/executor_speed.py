"""Executor speed and memory: many short closed-loop runs through the one seam.

    python benchmarks/executor_speed.py [--repeats 3] [--parts abcdefg] [--seconds S [S ...]] [--tiny-runs 200]
                                        [--gain-sets 8] [--fresh | --cli] [--against DIR]

(a) 8 short runs (128x128, ``--seconds`` simulated each, figures on) through LocalExecutor
    with jobs=2 against jobs=1: wall time of the whole map, executor start included.
(b) the same 8 runs on a Dask LocalCluster of 2 worker processes against LocalExecutor(2),
    cluster start included (and reported on its own).
(c) ``--tiny-runs`` tiny runs (64x64, 2 s simulated, keep_log=False, figures=False) through
    LocalExecutor(2): the client's resident memory after the first outcome and after the
    last (peak by ``resource.getrusage``, current by psutil when installed): it must stay flat.
(d) the same ``--tiny-runs`` runs on a Dask LocalCluster(2) against LocalExecutor(2), cluster
    start included: what Dask costs per run on a sweep, beside its fixed start.
(e) ``avs batch`` of one short run with its output read through pipes (as CI reads it): the
    seconds to the command's exit and to the pipes' end (the workers' server holds them too);
    with ``--against DIR`` alternated with that tree's code.
(f) ``avs compare`` of the paper scenario (512x512, 84 s simulated, its log and figures) over
    ``--gain-sets`` values of K_a[0], and ``avs batch`` of a sweep file of the same runs,
    ``--jobs 2`` against ``--jobs 1`` (and the batch on a Dask LocalCluster of 2 against local
    workers), each a whole command timed as its user waits (issue 9's closed-loop row); with
    ``--against DIR`` alternated with that tree's code.

(g) the floor of (a): what no schedule of this code can take off a cold command on this
    machine. The workers' server's import (a fresh interpreter importing
    ``avs_cli.experiment.worker_preload``: no run can start before it, and nothing else of the
    command can use its core meanwhile), the batch's sweep figure drawn after the last run (a
    process forked from a warm server), and one run's work alone (``--jobs 1``) and beside a
    second (``--jobs 2``); then (F + 4 w2) / (F + 8 w1), F the import plus the figure, is the
    ratio of (a) if nothing else took time (no client start, plan, hand-out, index or exit).

With ``--cli`` each map of (a) and (b) is a whole ``avs batch`` command over a sweep file of
the same 8 runs, timed from outside as a user waits for it: the interpreter's start, the plan,
the workers' start, the runs, the sweep figures and the index (``-q``, a fresh output folder).

With ``--fresh`` each map of (a) and (b) runs in a new interpreter, as separate ``avs batch``
commands do: every one starts its workers (and their import of the simulation) from nothing.
Without it, the maps of one process share the forkserver that workers start from, which has
the simulation imported after the first map (the case of ``avs study``, many batches in one
process).

(a) and (b) also print the client's own CPU seconds (a busy client would take a core from the
workers).

Wall times are medians of ``--repeats`` runs (the range in brackets). This is a benchmark, not
a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from avs_cli.experiment.executor import DaskExecutor, LocalExecutor, RunSpec
from avs_cli.experiment.scenario import apply_override, load_raw

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "hosoda1998.yaml"


def spec(
    run_id: str, side_px: int, seconds: float, *extra: str, figures: bool = True, keep_log: bool = True
) -> RunSpec:
    raw = load_raw(PAPER)
    small = side_px < 100
    motion = f"[{{kind: translate, axis: right, amount: 0.05, start_s: {seconds / 4}, end_s: {seconds / 2}}}]"
    for assignment in (f"camera.width_px={side_px}", f"camera.height_px={side_px}",
                       f"tracker.template_px={7 if small else 11}", f"tracker.search_px={4 if small else 6}",
                       f"tracker.min_marker_area_px={2 if small else 4}", f"duration_s={seconds}",
                       f"target.motions={motion}", "expect=[]", *extra):
        apply_override(raw, assignment)
    return RunSpec(run_id, raw, f"{PAPER.name} [{run_id}]", figures=figures, keep_log=keep_log)


def short_batch(seconds: float) -> list[RunSpec]:
    gains = (0.01, 0.02, 0.03, 0.05, 0.08, 0.1, 0.2, 0.3)
    return [spec(f"K_a0={g}", 128, seconds, f"controller.K_a[0]={g}", f"controller.K_a[1]={g}") for g in gains]


def client_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def timed_map(make, specs: list[RunSpec]) -> tuple[float, float, list]:
    """(wall s of start + map, wall s of the start alone, outcomes)."""
    with tempfile.TemporaryDirectory(prefix="avs-bench-") as tmp:
        t0 = time.perf_counter()
        with make() as ex:
            if isinstance(ex, DaskExecutor):
                ex.start()
            t1 = time.perf_counter()
            outcomes = list(ex.map(specs, Path(tmp)))
        t2 = time.perf_counter()
    bad = [o for o in outcomes if o.status != "completed"]
    if bad:
        raise SystemExit(f"run {bad[0].run_id} {bad[0].status}: {bad[0].error}")
    return t2 - t0, t1 - t0, outcomes


def median_range(values: list[float]) -> str:
    return f"{statistics.median(values):.1f} s ({min(values):.1f}-{max(values):.1f})"


def fresh_map(name: str, seconds: float) -> tuple[float, float, list[float]]:
    """:func:`timed_map` of one variant in a new interpreter (``--one``), as one ``avs batch``
    sees it: no worker, server or import left over from an earlier map in this process."""
    out = subprocess.run([sys.executable, __file__, "--one", name, "--seconds", str(seconds)],
                         check=True, capture_output=True, text=True).stdout
    figures = json.loads(out.strip().splitlines()[-1])
    return figures["wall_s"], figures["start_s"], figures["run_s"]


def sweep_file(folder: Path, seconds: float) -> Path:
    """The 8 runs of :func:`short_batch` as a sweep file (a zip over the two gains)."""
    gains = [0.01, 0.02, 0.03, 0.05, 0.08, 0.1, 0.2, 0.3]
    path = folder / "eight.yaml"
    path.write_text(
        f"sweep: eight\nbase: {PAPER}\nset:\n  camera.width_px: 128\n  camera.height_px: 128\n"
        f"  tracker.template_px: 11\n  tracker.search_px: 6\n  tracker.min_marker_area_px: 4\n"
        f"  duration_s: {seconds}\n  target.motions: [{{kind: translate, axis: right, amount: 0.05, "
        f"start_s: {seconds / 4}, end_s: {seconds / 2}}}]\n  expect: []\n"
        f"zip:\n  controller.K_a[0]: {gains}\n  controller.K_a[1]: {gains}\n")
    return path


CLI_ARGS = {"local1": ["-j", "1"], "local2": ["-j", "2"], "dask2": ["--executor", "dask", "-j", "2"]}


def cli_map(name: str, seconds: float, tree: Path | None = None) -> tuple[float, float, list[float]]:
    """One ``avs batch`` command of the 8 runs, wall time as its user waits (start: unknown, 0);
    ``tree``: a folder holding another ``avs_cli``, first on the command's ``PYTHONPATH`` (its
    workers inherit it). Every command here runs in its temporary folder: the workers' server
    is a ``python -c`` whose path starts with its working folder, and in this repository's
    root that would import this tree's ``avs_cli`` instead of ``tree``'s."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
    with tempfile.TemporaryDirectory(prefix="avs-bench-") as tmp:
        sweep = sweep_file(Path(tmp), seconds)
        t0 = time.perf_counter()
        subprocess.run([str(Path(sys.executable).parent / "avs"), "batch", str(sweep), "-q", "-o",
                        str(Path(tmp) / "out"), *CLI_ARGS[name]], check=True, env=env, cwd=tmp)
        wall = time.perf_counter() - t0
        rows = [json.loads(line) for line in (Path(tmp) / "out" / "runs.jsonl").read_text().splitlines()]
    return wall, 0.0, [r["wall_s"] for r in rows]


MAKERS = {"local1": lambda: LocalExecutor(1), "local2": lambda: LocalExecutor(2),
          "dask2": lambda: DaskExecutor(n_workers=2)}


def part_ab(repeats: int, seconds: float, parts: str, fresh: bool = False, cli: bool = False,
            against: Path | None = None) -> dict:
    specs = short_batch(seconds)
    chosen = (["local1"] if "a" in parts else []) + ["local2"] + (["dask2"] if "b" in parts else [])
    if against is not None:  # each variant with the other tree too, interleaved
        chosen = [v for name in chosen for v in (name, f"against:{name}")]
    walls: dict[str, list[float]] = {name: [] for name in ("local1", "local2", "dask2", *chosen)}
    starts: dict[str, list[float]] = {name: [] for name in walls}
    run_s: list[float] = []
    runs_of: dict[str, list[list[float]]] = {name: [] for name in walls}  # each command's runs' work
    for r in range(repeats):
        for name in chosen:  # interleaved, so a change in the machine's load hits every variant alike
            cpu0 = client_cpu_s()
            if cli:
                base = name.removeprefix("against:")
                wall, start, runs = cli_map(base, seconds, against if base != name else None)
                cpu = float("nan")  # spent in the command
            elif fresh:
                wall, start, runs = fresh_map(name, seconds)
                cpu = float("nan")  # spent in the child
            else:
                wall, start, outcomes = timed_map(MAKERS[name], specs)
                runs = [o.wall_s for o in outcomes]
                cpu = client_cpu_s() - cpu0
            walls[name].append(wall)
            starts[name].append(start)
            runs_of[name].append(runs)
            if name == "local1":
                run_s += runs
            print(f"repeat {r + 1}: {name}: {wall:.1f} s (start {start:.1f} s; client CPU {cpu:.2f} s)", flush=True)
    out = {"runs": len(specs), "simulated_s_each": seconds, "walls_s": walls, "starts_s": starts,
           "run_s": runs_of}
    if run_s:
        out["run_work_s_median"] = statistics.median(run_s)
    return out


def rss() -> tuple[float, float | None]:
    """(peak RSS MiB by getrusage, current RSS MiB by psutil or None)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux
    try:
        import psutil
    except ImportError:
        return peak, None
    return peak, psutil.Process().memory_info().rss / 2**20


def part_c(n: int) -> dict:
    specs = [spec(f"tiny-{i:04d}", 64, 2.0, f"seed={i}", figures=False, keep_log=False) for i in range(n)]
    samples = []
    with tempfile.TemporaryDirectory(prefix="avs-bench-") as tmp, LocalExecutor(2) as ex:
        t0 = time.perf_counter()
        for k, outcome in enumerate(ex.map(specs, Path(tmp)), start=1):
            if outcome.status != "completed":
                raise SystemExit(f"run {outcome.run_id} {outcome.status}: {outcome.error}")
            if k in (1, 10, n // 2, n):
                peak, current = rss()
                samples.append({"outcomes": k, "peak_rss_mib": round(peak, 1),
                                "rss_mib": None if current is None else round(current, 1)})
                print(f"after {k} outcomes: peak RSS {peak:.1f} MiB, current {current} MiB", flush=True)
        wall = time.perf_counter() - t0
    return {"runs": n, "wall_s": wall, "samples": samples}


def part_d(n: int, repeats: int) -> dict:
    specs = [spec(f"tiny-{i:04d}", 64, 2.0, f"seed={i}", figures=False, keep_log=False) for i in range(n)]
    walls: dict[str, list[float]] = {"local2": [], "dask2": []}
    starts: list[float] = []
    makers = {"local2": lambda: LocalExecutor(2), "dask2": lambda: DaskExecutor(n_workers=2)}
    for r in range(repeats):
        for name, make in makers.items():
            wall, start, _ = timed_map(make, specs)
            walls[name].append(wall)
            if name == "dask2":
                starts.append(start)
            print(f"repeat {r + 1}: {n} tiny runs, {name}: {wall:.1f} s (start {start:.1f} s)", flush=True)
    return {"runs": n, "walls_s": walls, "dask_starts_s": starts}


def one_run_sweep(folder: Path) -> Path:
    """A sweep file of one short run (96x96, 1.5 s simulated, no motion): a command that is
    mostly its fixed costs."""
    path = folder / "one.yaml"
    path.write_text(f"sweep: one\nbase: {ROOT / 'scenarios' / 'quick.yaml'}\nset:\n  duration_s: 1.5\n"
                    "  camera.width_px: 96\n  camera.height_px: 96\n  target.motions: []\n  expect: []\n"
                    "grid:\n  controller.rate_limit: [0.2]\n")
    return path


def piped_command(tree: Path | None) -> tuple[float, float]:
    """One ``avs batch`` of :func:`one_run_sweep` (``-j 1 --no-figures -q``) with its stdout and
    stderr read through a pipe, as CI or ``subprocess.run(capture_output=True)`` read them:
    (seconds to the command's exit, seconds to the pipes' end)."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
    with tempfile.TemporaryDirectory(prefix="avs-bench-") as tmp:
        sweep = one_run_sweep(Path(tmp))
        exited: list[float] = []
        t0 = time.perf_counter()
        child = subprocess.Popen([str(Path(sys.executable).parent / "avs"), "batch", str(sweep), "-q", "-j", "1",
                                  "--no-figures", "-o", str(Path(tmp) / "out")], env=env, cwd=tmp,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # one pipe: no deadlock
        waiter = threading.Thread(target=lambda: (child.wait(), exited.append(time.perf_counter())))
        waiter.start()
        child.stdout.read()  # type: ignore[union-attr]  # returns at the pipe's end
        ended = time.perf_counter()
        waiter.join()
        if child.returncode != 0:
            raise SystemExit(f"avs batch failed ({child.returncode})")
    return exited[0] - t0, ended - t0


def part_e(repeats: int, against: Path | None) -> dict:
    """(e) :func:`piped_command` ``repeats`` times, alternating with ``against``'s tree."""
    trees = {"this tree": None} if against is None else {"this tree": None, "against": against}
    rows: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
    for _ in range(repeats):
        for name, tree in trees.items():
            rows[name].append(piped_command(tree))
    print(f"\n(e) avs batch of one short run, output read through pipes, {repeats} repeats")
    for name, pairs in rows.items():
        exits, ends = [e for e, _ in pairs], [n for _, n in pairs]
        gaps = [n - e for e, n in pairs]
        print(f"  {name}: exit {median_range(exits)}, pipes' end {median_range(ends)}, "
              f"pipes' end after the exit: median {1e3 * statistics.median(gaps):.0f} ms "
              f"({1e3 * min(gaps):.0f}-{1e3 * max(gaps):.0f})")
    return {name: [list(p) for p in pairs] for name, pairs in rows.items()}


def paper_command(kind: str, jobs: int, gain_sets: int, tree: Path | None) -> float:
    """One ``avs compare`` (``kind`` "compare") or ``avs batch`` of a sweep file ("batch", or
    "batch-dask" on a LocalCluster) of the paper scenario over ``gain_sets`` values of K_a[0],
    ``-j jobs``: the wall seconds to its exit."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
    values = [round(0.01 + 0.01 * i, 6) for i in range(gain_sets)]
    avs = str(Path(sys.executable).parent / "avs")
    with tempfile.TemporaryDirectory(prefix="avs-bench-") as tmp:
        out = str(Path(tmp) / "out")
        if kind == "compare":
            command = [avs, "compare", str(PAPER), "--grid", f"controller.K_a[0]={','.join(map(str, values))}"]
        else:
            sweep = Path(tmp) / "paper.yaml"
            sweep.write_text(f"sweep: paper\nbase: {PAPER}\ngrid:\n  controller.K_a[0]: {values}\n")
            command = [avs, "batch", str(sweep), *(["--executor", "dask"] if kind == "batch-dask" else [])]
        t0 = time.perf_counter()
        code = subprocess.run([*command, "-j", str(jobs), "-q", "-o", out], env=env, cwd=tmp).returncode
        wall = time.perf_counter() - t0
        if code not in (0, 1):  # 1: a run broke one of the paper's expectations (its gains differ)
            raise SystemExit(f"avs {kind} exited {code}")
        return wall


def part_f(repeats: int, gain_sets: int, against: Path | None) -> dict:
    """(f) :func:`paper_command` of both kinds with ``-j 1`` and ``-j 2``, ``repeats`` times,
    interleaved (and with ``against``'s tree)."""
    trees = {"this tree": None} if against is None else {"this tree": None, "against": against}
    variants = [(kind, name, jobs) for kind in ("compare", "batch") for name in trees for jobs in (1, 2)]
    variants += [("batch-dask", name, 2) for name in trees]
    walls: dict[tuple[str, str, int], list[float]] = {v: [] for v in variants}
    for r in range(repeats):
        for kind, name, jobs in variants:
            walls[kind, name, jobs].append(paper_command(kind, jobs, gain_sets, trees[name]))
            print(f"repeat {r + 1}: {name}: {kind} -j {jobs}: {walls[kind, name, jobs][-1]:.1f} s", flush=True)
    print(f"\n(f) the paper scenario over {gain_sets} gain sets, whole commands, {repeats} repeats")
    for kind in ("compare", "batch"):
        for name in trees:
            one, two = walls[kind, name, 1], walls[kind, name, 2]
            print(f"  avs {kind}, {name}: -j 1 {median_range(one)}, -j 2 {median_range(two)}; jobs=2 / jobs=1: "
                  f"{statistics.median(two) / statistics.median(one):.2f} (within a repeat: {paired(two, one)}); "
                  f"speed-up {statistics.median(one) / statistics.median(two):.2f}x")
        if against is not None:
            for jobs in (1, 2):
                print(f"  avs {kind} -j {jobs}: this tree / against: "
                      f"{paired(walls[kind, 'this tree', jobs], walls[kind, 'against', jobs])}")
    for name in trees:
        dask, local = walls["batch-dask", name, 2], walls["batch", name, 2]
        print(f"  avs batch --executor dask -j 2, {name}: {median_range(dask)}; dask / local: "
              f"{statistics.median(dask) / statistics.median(local):.2f} (within a repeat: {paired(dask, local)})")
    return {f"{kind} {name} -j {jobs}": w for (kind, name, jobs), w in walls.items()}


def fresh_import_s() -> float:
    """Seconds a fresh interpreter takes to import what the workers' server preloads (inside
    it, so that neither the interpreter's start nor its exit counts)."""
    code = ("import time\nt = time.perf_counter()\nimport avs_cli.experiment.worker_preload\n"
            "print(time.perf_counter() - t)")
    return float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                text=True, cwd=tempfile.gettempdir()).stdout)


def interpreter_s() -> float:
    """Wall seconds of ``python -c pass``: an interpreter's start and exit, nothing imported."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - t0


def part_g(repeats: int, seconds: float, ab: dict | None = None) -> dict:
    """(g) the floor of (a) (see the module docstring); with ``ab``, the (a) just measured
    (``--cli``), also the floor with the work of its own runs and the rest of its commands."""
    from avs_cli.experiment.batch import FIGURE_METRICS, SweepFigure, draw_sweep_figure
    from avs_cli.experiment.executor import side_by_side, worker_context

    imports = [fresh_import_s() for _ in range(repeats)]
    interpreters = [interpreter_s() for _ in range(repeats)]
    gains = (0.01, 0.02, 0.03, 0.05, 0.08, 0.1, 0.2, 0.3)
    lines = (("eight", {m: (gains, tuple(float(i) for i in range(8)), (0.0,) * 8) for m in FIGURE_METRICS}),)
    figure = SweepFigure("figures/eight.png", "eight: key metrics against controller.K_a[0]",
                         "controller.K_a[0]", False, lines)
    worker_context(start=True)
    figures = []
    with tempfile.TemporaryDirectory(prefix="avs-bench-") as tmp:
        side_by_side(draw_sweep_figure, [(figure, Path(tmp))])  # once the server has imported: not timed
        for _ in range(repeats):
            t0 = time.perf_counter()
            side_by_side(draw_sweep_figure, [(figure, Path(tmp))])
            figures.append(time.perf_counter() - t0)
    specs = short_batch(seconds)
    alone: list[float] = []
    beside: list[float] = []
    for _ in range(repeats):
        alone += [o.wall_s for o in timed_map(lambda: LocalExecutor(1), specs)[2]]
        beside += [o.wall_s for o in timed_map(lambda: LocalExecutor(2), specs)[2]]
    fixed = statistics.median(imports) + statistics.median(figures)
    w1, w2 = statistics.median(alone), statistics.median(beside)
    floor = (fixed + len(specs) / 2 * w2) / (fixed + len(specs) * w1)
    print(f"\n(g) the floor of (a), 8 runs of {seconds:g} s at 128x128, {repeats} repeats")
    print(f"  the workers' server's import: {median_range(imports)} (an interpreter's start and exit besides: "
          f"{1e3 * statistics.median(interpreters):.0f} ms)")
    print(f"  the sweep figure after the last run: {1e3 * statistics.median(figures):.0f} ms "
          f"({1e3 * min(figures):.0f}-{1e3 * max(figures):.0f})")
    print(f"  one run's work: alone {w1:.3f} s, beside a second {w2:.3f} s ({w2 / w1:.2f}x)")
    print(f"  floor of jobs=2 / jobs=1: ({fixed:.2f} + 4 x {w2:.3f}) / ({fixed:.2f} + 8 x {w1:.3f}) = {floor:.3f}")
    out = {"import_s": imports, "interpreter_s": interpreters, "sweep_figure_s": figures,
           "run_alone_s": alone, "run_beside_s": beside, "floor": floor}
    runs = (ab or {}).get("run_s", {})
    if runs.get("local1") and runs.get("local2"):
        # the runs of (a)'s commands, in the phase those commands saw; what else each command
        # took (its start, plan, hand-outs, index and exit) is its wall less the floor's parts
        a1 = statistics.median(w for command in runs["local1"] for w in command)
        a2 = statistics.median(w for command in runs["local2"] for w in command)
        cli_floor = (fixed + len(specs) / 2 * a2) / (fixed + len(specs) * a1)
        # per command: its wall less its runs' work shared over its workers
        rest = {name: [wall - sum(command) / jobs
                       for wall, command in zip(ab["walls_s"][name], runs[name], strict=True)]
                for name, jobs in (("local1", 1), ("local2", 2))}
        print(f"  with the work of (a)'s own runs (alone {a1:.3f} s, beside a second {a2:.3f} s, {a2 / a1:.2f}x): "
              f"floor {cli_floor:.3f}")
        print(f"  each command of (a) less its runs' work over its workers: --jobs 1 {median_range(rest['local1'])}, "
              f"--jobs 2 {median_range(rest['local2'])}; of which the import and the sweep figure {fixed:.2f} s")
        out |= {"cli_floor": cli_floor, "rest_s": rest}
    return out


def paired(numerators: list[float], denominators: list[float]) -> str:
    """The median of the per-repeat ratios, and their range."""
    ratios = [n / d for n, d in zip(numerators, denominators, strict=True)]
    return f"median {statistics.median(ratios):.2f}, {min(ratios):.2f}-{max(ratios):.2f}"


def report_ab(ab: dict, seconds: float, against: Path | None) -> None:
    """Print (a) and (b) of one run length: the medians, their ratios, and the tree in ``against``."""
    w = ab["walls_s"]
    print(f"\n8 runs of {seconds:g} s at 128x128"
          + (f" (one run's work: median {ab['run_work_s_median']:.1f} s)" if "run_work_s_median" in ab else ""))
    for name in ("local1", "local2", "dask2"):
        if w[name]:
            print(f"  {name}: {median_range(w[name])}; start {median_range(ab['starts_s'][name])}")
    # the ratio of the medians, and the median of the ratios within each repeat (the
    # variants of a repeat ran one after the other, so they saw much the same machine)
    if w["local1"]:
        print(f"  (a) jobs=2 / jobs=1: {statistics.median(w['local2']) / statistics.median(w['local1']):.2f}"
              f" (within a repeat: {paired(w['local2'], w['local1'])})")
    if w["dask2"]:
        print(f"  (b) dask(2) / local(2): {statistics.median(w['dask2']) / statistics.median(w['local2']):.2f}"
              f" (within a repeat: {paired(w['dask2'], w['local2'])})")
    if against is not None:
        for name in ("local1", "local2", "dask2"):
            if w.get(f"against:{name}"):
                print(f"  against {against}: {name}: {median_range(w[f'against:{name}'])}; "
                      f"this tree / against: {paired(w[name], w[f'against:{name}'])}")
        a = {name: w.get(f"against:{name}") for name in ("local1", "local2", "dask2")}
        if a["local1"]:
            print(f"  against: (a) jobs=2 / jobs=1: {paired(a['local2'], a['local1'])}")
        if a["dask2"]:
            print(f"  against: (b) dask(2) / local(2): {paired(a['dask2'], a['local2'])}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--parts", default="abc", help="which parts to run: a, b, c, d, e, f and/or g")
    parser.add_argument("--seconds", type=float, nargs="+", default=[12.0],
                        help="simulated seconds of each run in (a) and (b); several: (a) and (b) for each, "
                             "to see the ratios approach their limits as the runs' work outgrows the start")
    parser.add_argument("--tiny-runs", type=int, default=200)
    parser.add_argument("--gain-sets", type=int, default=8, help="(f): gain sets of the compared paper runs")
    parser.add_argument("--json", type=Path, help="write the figures here too")
    parser.add_argument("--fresh", action="store_true",
                        help="(a) and (b): each map in a new interpreter, as separate avs batch commands run")
    parser.add_argument("--cli", action="store_true",
                        help="(a) and (b): each map a whole avs batch command, timed from outside")
    parser.add_argument("--against", type=Path,
                        help="with --cli or --parts e or f: a folder holding another avs_cli (e.g. git archive REV "
                             "avs_cli | tar -x -C DIR), each command run with it too, interleaved")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # the child of --fresh: one map, figures as JSON
    args = parser.parse_args()
    if args.one:
        wall, start, outcomes = timed_map(MAKERS[args.one], short_batch(args.seconds[0]))
        print(json.dumps({"wall_s": wall, "start_s": start, "run_s": [o.wall_s for o in outcomes]}))
        return
    result: dict = {}
    if args.against is not None and not (args.against / "avs_cli" / "__init__.py").is_file():
        # else the commands would import this tree's avs_cli and compare it with itself
        parser.error(f"--against {args.against}: no avs_cli package in it")
    if "a" in args.parts or "b" in args.parts:
        if args.against is not None and not args.cli:
            parser.error("--against needs --cli (or --parts e)")
        result["ab"] = {}
        for seconds in args.seconds:
            ab = part_ab(args.repeats, seconds, args.parts, args.fresh, args.cli,
                         None if args.against is None else args.against.resolve())
            result["ab"][f"{seconds:g}"] = ab
            report_ab(ab, seconds, args.against)
    if "c" in args.parts:
        result["c"] = part_c(args.tiny_runs)
    if "d" in args.parts:
        result["d"] = d = part_d(args.tiny_runs, args.repeats)
        w = d["walls_s"]
        print(f"\n{args.tiny_runs} tiny runs (64x64, 2 s): local2 {median_range(w['local2'])}, "
              f"dask2 {median_range(w['dask2'])} (start {median_range(d['dask_starts_s'])}); "
              f"dask(2) / local(2): {statistics.median(w['dask2']) / statistics.median(w['local2']):.2f}")
    if "e" in args.parts:
        result["e"] = part_e(args.repeats, None if args.against is None else args.against.resolve())
    if "f" in args.parts:
        result["f"] = part_f(args.repeats, args.gain_sets, None if args.against is None else args.against.resolve())
    if "g" in args.parts:
        result["g"] = part_g(args.repeats, args.seconds[0],
                             result.get("ab", {}).get(f"{args.seconds[0]:g}") if args.cli else None)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())

"""The executor seam, local worker processes: real runs in real processes, killed for real."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from testkit import PAPER

from avs_cli.errors import ExecutorError
from avs_cli.experiment.executor import (
    LocalExecutor,
    RunSpec,
    check_specs,
    clear_leftovers,
    execute,
    make_executor,
)
from avs_cli.experiment.scenario import apply_override, load_raw
from avs_cli.experiment.verdicts import VERDICTS

TESTS = Path(__file__).resolve().parents[1]

#: 64x64 images, a 0.05 m move right: about a second of work per simulated second on one core.
SMALL = [
    "camera.width_px=64",
    "camera.height_px=64",
    "tracker.template_px=7",
    "tracker.search_px=4",
    "tracker.min_marker_area_px=2",
    "expect=[]",  # the paper's checks are about its four motions, not this one
]


def small_spec(run_id: str, duration_s: float = 1.0, *extra: str, **options) -> RunSpec:
    """A short closed-loop run at 64x64; ``duration_s`` long, the move in its middle half."""
    raw = load_raw(PAPER)
    motion = f"[{{kind: translate, axis: right, amount: 0.05, start_s: {duration_s / 4}, end_s: {duration_s / 2}}}]"
    for assignment in [*SMALL, f"duration_s={duration_s}", f"target.motions={motion}", *extra]:
        apply_override(raw, assignment)
    return RunSpec(run_id, raw, f"{PAPER.name} [{run_id}]", **options)


def alive(pid: int) -> bool:
    """The process exists and is not a zombie (killed, waiting to be reaped)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return Path("/proc").is_dir() is False
    return state not in ("Z", "X")


def test_execute_runs_a_spec_into_its_folder_and_judges_it(tmp_path):
    outcome = execute(small_spec("one"), tmp_path / "one")
    assert outcome.status == "completed" and outcome.error is None
    assert outcome.summary == json.loads((tmp_path / "one" / "summary.json").read_text())
    assert outcome.verdict in VERDICTS and outcome.oscillation_reversals is not None
    assert {"log.mcap", "scenario.yaml", "affine.png", "points.png"} <= {p.name for p in (tmp_path / "one").iterdir()}
    assert outcome.run_dir == tmp_path / "one" and outcome.wall_s > 0


def test_a_spec_that_asks_for_its_series_gets_the_affine_features_its_log_holds(tmp_path):
    from avs_cli.experiment.trace import trace_from_log

    outcome = execute(small_spec("one", series=True), tmp_path / "one")
    logged = trace_from_log(tmp_path / "one" / "log.mcap")
    assert outcome.series is not None and outcome.series.affine.shape == (len(logged.t_s), 4)
    # the very numbers avs compare decoded from each log before (its overlay and reversals)
    np.testing.assert_array_equal(outcome.series.t_s, logged.t_s)
    np.testing.assert_array_equal(outcome.series.affine, logged.affine)
    assert execute(small_spec("two"), tmp_path / "two").series is None  # not asked: nothing extra crosses


def test_a_run_that_raises_in_a_worker_is_returned_as_its_error_in_one_line(tmp_path):
    outcome = execute(small_spec("bad", 1.0, "controller.K_a=[1, 2]"), tmp_path / "bad")
    assert (outcome.status, outcome.verdict, outcome.summary) == ("failed", "diverged", None)
    assert "[bad]" in outcome.error and "controller.K_a" in outcome.error and "\n" not in outcome.error


def test_without_figures_and_log_only_the_summary_and_scenario_stay(tmp_path):
    outcome = execute(small_spec("lean", 1.0, figures=False, keep_log=False), tmp_path / "lean")
    assert outcome.status == "completed"
    assert {p.name for p in (tmp_path / "lean").iterdir()} == {"summary.json", "scenario.yaml"}


def test_a_run_without_its_log_has_the_same_summary(tmp_path):
    """keep_log=False writes no log at all (a discarding sink); the summary comes from the
    run's trace either way, so it is the same, to the byte."""
    noisy = "camera.noise_std=2.0"  # with noise, the case where skipping the log saves most
    with_log = execute(small_spec("with", 1.0, noisy, figures=False), tmp_path / "with")
    without = execute(small_spec("without", 1.0, noisy, figures=False, keep_log=False), tmp_path / "without")
    assert (tmp_path / "with" / "log.mcap").is_file()
    assert (tmp_path / "with" / "summary.json").read_bytes() == (tmp_path / "without" / "summary.json").read_bytes()
    assert without.summary == with_log.summary


def test_run_ids_must_be_unique_folder_names_before_anything_starts(tmp_path):
    with pytest.raises(ExecutorError, match="used twice"):
        check_specs([small_spec("a"), small_spec("a")])
    for bad in ("../up", "a b", "..", ""):
        with pytest.raises(ExecutorError, match="not a folder name"):
            LocalExecutor(1).map([small_spec(bad)], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_make_executor_gives_local_processes_and_refuses_unknown_kinds():
    assert isinstance(make_executor("local", 3, None), LocalExecutor)
    assert make_executor("local", 3, None).jobs == 3
    with pytest.raises(ExecutorError, match="unknown executor 'ray'"):
        make_executor("ray", None, None)  # type: ignore[arg-type]


def test_the_local_executor_yields_every_run_with_the_summary_it_wrote(tmp_path):
    specs = [small_spec(f"seed={i}", 1.0, f"seed={i}", f"controller.K_a[0]={0.03 * (i + 1)}") for i in range(3)]
    started = []
    with LocalExecutor(2) as ex:
        outcomes = {o.run_id: o for o in ex.map(specs, tmp_path, on_start=started.append)}
    assert sorted(started) == sorted(outcomes) == sorted(s.run_id for s in specs)
    for spec in specs:
        o = outcomes[spec.run_id]
        assert o.status == "completed" and o.run_dir == tmp_path / spec.run_id
        assert o.summary == json.loads((o.run_dir / "summary.json").read_text())
    # the same run in this process gives the same summary and verdict: the worker adds nothing
    here = execute(specs[0], tmp_path / "here")
    assert (here.summary, here.verdict) == (outcomes["seed=0"].summary, outcomes["seed=0"].verdict)


def _leftover(folder: Path) -> Path:
    folder.mkdir()
    (folder / "log.mcap").write_bytes(b"partial")
    return folder


def test_what_a_killed_client_left_beside_the_runs_to_run_again_is_removed_and_nothing_else(tmp_path):
    import fcntl

    gone = [_leftover(tmp_path / name) for name in (".K_a0=0.1.dask-0123456789ab", ".K_a0=0.1.part-a_b9xyzq",
                                                     ".K_a0=0.1.old-0badcafe", ".seed=2.dask-abcdefabcdef")]
    stays = [_leftover(tmp_path / name) for name in (
        ".seed=3.dask-abcdefabcdef",  # a run not run again now
        "K_a0=0.1",  # the run's own folder: the executor's to replace, not this
        ".K_a0=0.1.dask-mine",  # this client's own, in flight
        ".K_a0=0.1.avs-new-1-abc",  # another writer's kind of temporary folder
        ".K_a0=0.1.dask-held")]  # a live process still writes into it
    (tmp_path / ".seed=2.part-file").write_text("a file, not a folder")
    (tmp_path / ".seed=2.old-link").symlink_to(stays[1], target_is_directory=True)
    with open(stays[-1] / ".avs-lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        removed = clear_leftovers(tmp_path, ["K_a0=0.1", "seed=2"], keep=[stays[2]])
    assert sorted(removed) == sorted(gone)
    assert not any(p.exists() for p in gone)
    assert all((p / "log.mcap").read_bytes() == b"partial" for p in stays)
    assert (tmp_path / ".seed=2.part-file").is_file() and (tmp_path / ".seed=2.old-link").is_symlink()
    assert clear_leftovers(tmp_path / "absent", ["seed=2"]) == []


def test_every_kind_of_folder_a_run_passes_through_is_known_to_the_cleanup(tmp_path):
    import tempfile

    from avs_cli.experiment.run_task import PASSING_KINDS, passing_prefix

    made = [Path(tempfile.mkdtemp(prefix=passing_prefix("K_a0=0.1", kind), dir=tmp_path)) for kind in PASSING_KINDS]
    assert sorted(clear_leftovers(tmp_path, ["K_a0=0.1"])) == sorted(made)
    with pytest.raises(ValueError, match="unknown kind"):
        passing_prefix("K_a0=0.1", "tmp")


def test_the_local_executor_clears_what_a_killed_dask_client_left_of_its_runs(tmp_path):
    left = _leftover(tmp_path / ".seed=0.dask-0123456789ab")
    with LocalExecutor(1) as ex:
        [outcome] = ex.map([small_spec("seed=0", 0.5, figures=False)], tmp_path)
    assert outcome.status == "completed" and not left.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["seed=0"]


def test_a_run_past_the_timeout_has_its_worker_killed_and_the_others_go_on(tmp_path):
    # 600 simulated seconds take far longer than 3 s on any machine; the quick runs have their
    # own generous limit, so a loaded machine cannot time them out
    quick = {"figures": False, "timeout_s": 300.0}
    specs = [small_spec("endless", 600.0), small_spec("quick-a", 0.5, **quick), small_spec("quick-b", 0.5, **quick)]
    pids = {}
    with LocalExecutor(2) as ex:
        def on_start(run_id):
            pids.setdefault(run_id, ex.pid_of(run_id))

        outcomes = {o.run_id: o for o in ex.map(specs, tmp_path, timeout_s=3.0, on_start=on_start)}
        assert len(ex.worker_pids()) == 2  # the killed worker was replaced
    endless = outcomes["endless"]
    assert (endless.status, endless.verdict, endless.summary) == ("timeout", "diverged", None), endless
    assert "3 s" in endless.error and 3.0 <= endless.wall_s < 15.0, endless
    assert not alive(pids["endless"])
    assert outcomes["quick-a"].status == outcomes["quick-b"].status == "completed", outcomes


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGSEGV])
def test_a_worker_that_dies_gives_crashed_for_its_run_and_is_replaced(tmp_path, how):
    specs = [small_spec("victim", 30.0)] + [small_spec(r, 0.5, figures=False) for r in "abc"]
    with LocalExecutor(2) as ex:
        def on_start(run_id):
            if run_id == "victim":
                os.kill(ex.pid_of(run_id), how)

        outcomes = {o.run_id: o for o in ex.map(specs, tmp_path, on_start=on_start)}
        assert len(ex.worker_pids()) == 2
    victim = outcomes["victim"]
    assert (victim.status, victim.verdict, victim.summary) == ("crashed", "diverged", None)
    assert how.name in victim.error
    assert [outcomes[r].status for r in "abc"] == ["completed"] * 3


def test_workers_are_gone_after_close_and_a_new_map_starts_new_ones(tmp_path):
    ex = LocalExecutor(1)
    with ex:
        first = list(ex.map([small_spec("one", 0.5)], tmp_path))
        pids = ex.worker_pids()
    assert first[0].status == "completed" and len(pids) == 1
    deadline = time.monotonic() + 5
    while alive(pids[0]) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(pids[0])


CTRL_C_CLIENT = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {tests!r})
    sys.path.insert(0, {here!r})
    from pathlib import Path
    from test_executor import small_spec
    from avs_cli.experiment.executor import LocalExecutor

    if __name__ == "__main__":
        with LocalExecutor(2) as ex:
            def started(run_id):
                print("started", run_id, ex.pid_of(run_id), flush=True)
            try:
                for outcome in ex.map([small_spec("long-a", 300.0), small_spec("long-b", 300.0)], Path({out!r}),
                                      on_start=started):
                    print("outcome", outcome.run_id, flush=True)
            except KeyboardInterrupt:
                print("KeyboardInterrupt", flush=True)
                sys.exit(130)
""")


def test_ctrl_c_kills_the_workers_within_two_seconds_and_reraises(tmp_path):
    script = tmp_path / "client.py"
    here = str(Path(__file__).parent)
    script.write_text(CTRL_C_CLIENT.format(tests=str(TESTS), here=here, out=str(tmp_path / "out")))
    # its own session, so the SIGINT below reaches its process group as a terminal's Ctrl-C would
    child = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, start_new_session=True)
    pids = []
    try:
        while len(pids) < 2:
            line = child.stdout.readline()
            assert line, "the client ended before both runs started"
            if line.startswith("started"):
                pids.append(int(line.split()[2]))
        time.sleep(1.0)  # both runs are under way
        assert all(alive(p) for p in pids)
        sent = time.monotonic()
        os.killpg(child.pid, signal.SIGINT)
        while any(alive(p) for p in pids) and time.monotonic() - sent < 10:
            time.sleep(0.02)
        took = time.monotonic() - sent
        rest = child.communicate(timeout=30)[0]
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    assert took < 2.0, f"the workers were still alive {took:.2f} s after Ctrl-C"
    assert child.returncode == 130 and "KeyboardInterrupt" in rest, rest
    assert "outcome" not in rest


def test_no_module_but_the_executor_starts_processes_for_runs():
    # many runs go through one seam: a second pool would escape its timeouts, crash handling and Ctrl-C
    import ast

    package = Path(__file__).resolve().parents[2] / "avs_cli"
    pools = ("multiprocessing", "concurrent.futures", "distributed", "dask")
    offenders = []
    for path in sorted(package.rglob("*.py")):
        if path.name in ("executor.py", "local_workers.py", "dask_workers.py"):  # the seam and its two engines
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            offenders += [f"{path.relative_to(package)} imports {n}" for n in names
                          if any(n == p or n.startswith(p + ".") for p in pools)]
    assert not offenders, "\n".join(offenders)


def test_workers_are_refused_where_the_working_folder_holds_another_avs_cli(tmp_path, monkeypatch):
    from avs_cli.experiment.executor import worker_context

    (tmp_path / "avs_cli").mkdir()
    (tmp_path / "avs_cli" / "__init__.py").write_text("raise SystemExit('another avs')\n")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ExecutorError, match=r"holds another avs_cli package .* run avs from another folder"):
        worker_context()
    monkeypatch.chdir(Path(__file__).resolve().parents[2])  # the checkout of the package running
    worker_context()


def test_each_worker_gets_its_share_of_the_cores_for_opencv(monkeypatch):
    from avs_cli.experiment.executor import threads_per_worker

    monkeypatch.setattr(os, "cpu_count", lambda: 8)
    assert [threads_per_worker(n) for n in (1, 2, 3, 8, 16)] == [8, 4, 2, 1, 1]
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert threads_per_worker(2) == 1


def test_workers_start_from_a_server_that_has_the_simulation_imported():
    from avs_cli.experiment.executor import WORKER_PRELOAD, start_method, worker_context

    context = worker_context()
    assert context.get_start_method() == start_method()
    if start_method() == "forkserver":
        import multiprocessing.forkserver

        preload = getattr(multiprocessing.forkserver._forkserver, "_preload_modules", None)
        if preload is None:
            pytest.skip("this Python's forkserver does not show its preload list")
        assert WORKER_PRELOAD in preload


SERVER_DIES = """
import os, sys, time
from pathlib import Path
from avs_cli.experiment.executor import worker_context
worker_context("slow_import", start=True)
started = Path(sys.argv[1])
deadline = time.monotonic() + 90
while not started.exists() and time.monotonic() < deadline:  # the server is in its preload
    time.sleep(0.02)
print(started.read_text() if started.exists() else "never started", flush=True)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the parent-death signal is Linux's")
def test_the_workers_server_ends_with_its_client_even_mid_import(tmp_path):
    # a preload module after SERVER_EXIT that takes 60 s to import (and would leave a file at
    # the server's exit): the client exits while the server is in it. The server must end at
    # once, so that the client's pipes close, not after the import and its own teardown.
    started, teardown = tmp_path / "started", tmp_path / "teardown-ran"
    (tmp_path / "slow_import.py").write_text(
        "import atexit, os, pathlib, time\n"
        f"atexit.register(pathlib.Path({str(teardown)!r}).write_text, 'ran')\n"
        f"pathlib.Path({str(started)!r}).write_text(str(os.getpid()))\n"
        "time.sleep(60)\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *filter(None, [os.environ.get("PYTHONPATH")])])}
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", SERVER_DIES, str(started)], capture_output=True, text=True,
                          timeout=120, env=env, check=True)  # returns at the pipes' end
    waited = time.monotonic() - t0
    server = int(done.stdout.strip())  # the pid the server wrote from inside its preload
    deadline = time.monotonic() + 10
    while Path(f"/proc/{server}").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not Path(f"/proc/{server}").exists(), "the server outlived its client"
    assert waited < 45, f"the client's pipes stayed open {waited:.0f} s: the server finished its import first"
    assert not teardown.exists(), "the server ran its exit handlers instead of ending with its client"


def test_the_servers_exit_is_imported_by_the_server_only():
    from avs_cli.experiment.executor import SERVER_EXIT

    assert SERVER_EXIT not in sys.modules  # this process is a client: importing it would end it at exit
    source = (Path(__file__).resolve().parents[2] / "avs_cli").rglob("*.py")
    mentions = [p.name for p in source if SERVER_EXIT.rsplit(".", 1)[1] in p.read_text()]
    assert sorted(mentions) == ["local_workers.py"], mentions


def test_the_preload_pays_the_first_runs_first_use_costs():
    # in a fresh interpreter: importing the preload builds the log's type store and
    # matplotlib's mathtext parser, which the first run would otherwise build; then it freezes
    # what it holds out of the garbage collector (a forked worker's collections skip it)
    script = ("import gc, matplotlib.mathtext as m, avs_cli.logio.convert as c; "
              "before = (m.MathTextParser._parser is None, c.typestore.cache_info().currsize); "
              "frozen = gc.get_freeze_count(); "
              "import avs_cli.experiment.worker_preload; "
              "print(before, (m.MathTextParser._parser is None, c.typestore.cache_info().currsize), "
              "frozen, gc.get_freeze_count() > 50_000)")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "(True, 0) (False, 1) 0 True"


def test_the_preload_leaves_the_bag_writers_to_the_runs_that_write_bags():
    # an MCAP run (the default) needs neither ROS bag writer: ~0.04 s of the server's import
    script = ("import sys, avs_cli.experiment.worker_preload; "
              "print(sorted(m for m in sys.modules if m.startswith(('rosbags.rosbag1', 'rosbags.rosbag2', "
              "'avs_cli.logio.rosbag'))))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_processes_started_while_the_main_script_is_hidden_do_not_run_it(monkeypatch):
    import multiprocessing.spawn
    import types

    from avs_cli.experiment.executor import main_script_hidden

    script = types.ModuleType("__main__")
    script.__file__, script.__spec__ = "/somewhere/avs", None
    monkeypatch.setitem(sys.modules, "__main__", script)
    assert multiprocessing.spawn.get_preparation_data("w")["init_main_from_path"] == "/somewhere/avs"
    with main_script_hidden():
        assert "init_main_from_path" not in multiprocessing.spawn.get_preparation_data("w")
    assert script.__file__ == "/somewhere/avs"
    with pytest.raises(RuntimeError), main_script_hidden():
        raise RuntimeError("restored all the same")
    assert script.__file__ == "/somewhere/avs"
    with main_script_hidden(hide=False):  # e.g. side_by_side of a function defined in the script
        assert multiprocessing.spawn.get_preparation_data("w")["init_main_from_path"] == "/somewhere/avs"


MAIN_SCRIPT = """
import os, sys
from pathlib import Path
with open(sys.argv[1], "a") as marks:  # each process that runs this script leaves a line
    marks.write("ran\\n")
if __name__ == "__main__":
    from avs_cli.experiment.executor import LocalExecutor, RunSpec, side_by_side
    with LocalExecutor(1) as executor:  # a worker starts and takes a run (refused: not a scenario)
        (outcome,) = executor.map([RunSpec("bad", {"name": "bad"}, "bad")], Path(sys.argv[1]).parent / "runs")
        assert outcome.status == "failed", outcome
    side_by_side(os.getpid, [(), ()], processes=2)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="no forkserver")
def test_workers_and_figure_processes_of_a_script_do_not_run_the_script_again(tmp_path):
    # a script's forkserver children re-run the script (as __mp_main__) unless it is hidden:
    # here a worker and two side_by_side processes start, and only the parent leaves its line
    from avs_cli.experiment.executor import start_method

    if start_method() != "forkserver":
        pytest.skip("no forkserver here")
    script, marks = tmp_path / "script.py", tmp_path / "marks.txt"
    script.write_text(MAIN_SCRIPT)
    subprocess.run([sys.executable, str(script), str(marks)], check=True, timeout=120)
    assert marks.read_text() == "ran\n"


def test_a_run_is_the_same_whatever_opencv_thread_count_its_worker_has(tmp_path):
    # workers run OpenCV on their share of the cores; `avs run` on all of them: same log
    import cv2

    from avs_cli.experiment.executor import execute

    raw = load_raw(PAPER)
    for assignment in ("duration_s=1.5", "camera.noise_std=2", "expect=[]",
                       "target.motions=[{kind: translate, axis: right, amount: 0.05, start_s: 0.3, end_s: 1.2}]",
                       "faults=[{kind: blur, length_px: 15, angle_deg: 30, start_s: 0.5}]"):
        apply_override(raw, assignment)
    before = cv2.getNumThreads()
    logs = []
    try:
        for threads in (1, max(2, os.cpu_count() or 2)):
            cv2.setNumThreads(threads)
            outcome = execute(RunSpec(f"t{threads}", raw, "paper 512 px", figures=False), tmp_path / f"t{threads}")
            assert outcome.status == "completed", outcome.error
            logs.append((tmp_path / f"t{threads}" / "log.mcap").read_bytes())
    finally:
        cv2.setNumThreads(before)
    assert logs[0] == logs[1]


def test_work_side_by_side_comes_back_in_order_from_processes_that_leave_ctrl_c_to_the_caller():
    import signal

    from avs_cli.experiment.executor import side_by_side, start_method

    assert side_by_side(divmod, [(7, 2), (9, 4), (1, 1)]) == [(3, 1), (2, 1), (1, 0)]
    assert side_by_side(divmod, []) == []
    if start_method() == "forkserver":
        assert side_by_side(os.getpid, [(), ()], processes=2) != [os.getpid()] * 2  # not this process
        assert side_by_side(signal.getsignal, [(signal.SIGINT,)] * 2) == [signal.SIG_IGN] * 2

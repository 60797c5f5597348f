"""The executor seam on Dask: a real LocalCluster of two worker processes (run folders written
beside their place and renamed into it; joined by its address, shipped back as bytes), the
same outcomes as the local processes."""

import dataclasses
import json
import os
import signal
import threading
import time

import pytest
from test_executor import SMALL, alive, small_spec
from testkit import PAPER, one_line_error

pytest.importorskip("distributed", reason="the Dask executor needs the dask extra: pip install -e '.[dask]'")

from typer.testing import CliRunner

from avs_cli.cli import app
from avs_cli.errors import ExecutorError
from avs_cli.experiment.executor import (
    CONNECT_TIMEOUT_S,
    DaskExecutor,
    LocalExecutor,
    make_executor,
)

RUN_FILES = {"summary.json", "scenario.yaml", "log.mcap", "affine.png", "points.png"}


@pytest.fixture(scope="module")
def cluster():
    with DaskExecutor(n_workers=2) as ex:
        yield ex


def comparable(outcome):
    """An outcome bar its wall-clock time and where its folder's root is."""
    return dataclasses.replace(outcome, wall_s=0.0, run_dir=outcome.run_dir.name if outcome.run_dir else None)


def test_dask_and_local_processes_give_the_same_outcomes_and_the_files_arrive(cluster, tmp_path):
    specs = [small_spec(f"K_a0={g}", 1.0, f"controller.K_a[0]={g}", f"controller.K_a[1]={g}") for g in (0.03, 0.1, 0.3)]
    with LocalExecutor(2) as local:
        here = {o.run_id: o for o in local.map(specs, tmp_path / "local")}
    there = {o.run_id: o for o in cluster.map(specs, tmp_path / "dask")}
    assert sorted(there) == sorted(here) == sorted(s.run_id for s in specs)
    for run_id, local_outcome in here.items():
        assert comparable(there[run_id]) == comparable(local_outcome)
        assert there[run_id].status == "completed"
        folder = tmp_path / "dask" / run_id
        assert there[run_id].run_dir == folder
        assert {p.name for p in folder.iterdir()} == RUN_FILES
        assert json.loads((folder / "summary.json").read_text()) == there[run_id].summary
        assert (folder / "log.mcap").read_bytes() == (tmp_path / "local" / run_id / "log.mcap").read_bytes()
    assert sorted(p.name for p in (tmp_path / "dask").iterdir()) == sorted(here)  # no temporary folder left


def test_a_dask_run_that_raises_is_failed_and_its_folder_still_arrives(cluster, tmp_path):
    [outcome] = cluster.map([small_spec("bad", 1.0, "controller.K_a=[1, 2]")], tmp_path)
    assert (outcome.status, outcome.verdict) == ("failed", "diverged") and "controller.K_a" in outcome.error
    assert outcome.run_dir == tmp_path / "bad"


def test_an_unreachable_scheduler_is_one_error_line_before_any_run(tmp_path):
    start = time.monotonic()
    unreachable = make_executor("dask", None, "tcp://127.0.0.1:9")
    with pytest.raises(ExecutorError, match=r"cannot reach the Dask scheduler at tcp://127.0.0.1:9 ") as raised, \
            unreachable:
        pytest.fail("entered an executor without a scheduler")
    assert "\n" not in str(raised.value)
    assert time.monotonic() - start < CONNECT_TIMEOUT_S + 10


def test_avs_compare_with_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path):
    args = ["compare", str(PAPER), "--grid", "controller.K_a[0]=0.03,0.1", "--scheduler", "tcp://127.0.0.1:9",
            "--out", str(tmp_path / "cmp"), "--quiet"]
    for o in SMALL + ["duration_s=1.0", "target.motions=[]"]:
        args += ["--set", o]
    assert "cannot reach the Dask scheduler" in one_line_error(CliRunner().invoke(app, args))
    assert not (tmp_path / "cmp").exists() or not any((tmp_path / "cmp").iterdir())


def test_avs_compare_runs_on_a_dask_local_cluster(tmp_path):
    args = ["compare", str(PAPER), "--grid", "controller.K_a[0]=0.03,0.1", "--executor", "dask", "--jobs", "2",
            "--out", str(tmp_path / "cmp"), "--quiet"]
    motion = "[{kind: translate, axis: right, amount: 0.05, start_s: 0.25, end_s: 0.5}]"
    for o in [*SMALL, "duration_s=1.0", f"target.motions={motion}"]:
        args += ["--set", o]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert [g["run_dir"] for g in doc["gain_sets"]] == ["00-K_a_0_=0.03", "01-K_a_0_=0.1"]
    assert all(g["verdict"] != "diverged" and g["oscillation_reversals"] is not None for g in doc["gain_sets"])
    assert (tmp_path / "cmp" / "overlay.png").stat().st_size > 0
    assert (tmp_path / "cmp" / "00-K_a_0_=0.03" / "log.mcap").exists()


def _kill_the_worker_running(ex: DaskExecutor, run_id: str, stop: threading.Event) -> None:
    """SIGKILL the worker process that is running ``run_id``'s task, once it runs."""
    while not stop.is_set():
        for address, keys in ex._client.processing().items():
            if any(f"avs-run-{run_id}-" in str(k) for k in keys):
                pid = ex._client.run(os.getpid, workers=[address])[address]
                os.kill(pid, signal.SIGKILL)
                return
        time.sleep(0.05)


def test_a_run_whose_worker_dies_is_crashed_and_the_others_go_on(tmp_path):
    import dask

    # no retry: the first worker death makes the task a KilledWorker
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), DaskExecutor(n_workers=2) as ex:
        stop = threading.Event()
        killer = threading.Thread(target=_kill_the_worker_running, args=(ex, "victim", stop), daemon=True)
        killer.start()
        specs = [small_spec("victim", 30.0)] + [small_spec(r, 0.5, figures=False) for r in "ab"]
        try:
            outcomes = {o.run_id: o for o in ex.map(specs, tmp_path)}
        finally:
            stop.set()
    victim = outcomes["victim"]
    assert (victim.status, victim.verdict, victim.summary) == ("crashed", "diverged", None), victim
    assert "the Dask task failed" in victim.error and not (tmp_path / "victim").exists()
    assert [outcomes[r].status for r in "ab"] == ["completed"] * 2


def test_ctrl_c_during_a_dask_batch_cancels_the_runs_and_stops_the_local_cluster(tmp_path):
    ex = DaskExecutor(n_workers=2)
    ex.start()
    pids = list(ex._client.run(os.getpid).values())
    assert len(pids) == 2 and all(alive(p) for p in pids)

    def interrupt(run_id):
        if run_id == "third":
            raise KeyboardInterrupt

    specs = [small_spec(r, 30.0) for r in ("first", "second", "third")]
    started = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        for _ in ex.map(specs, tmp_path, on_start=interrupt):
            pass
    deadline = time.perf_counter() + 10.0
    while any(alive(p) for p in pids) and time.perf_counter() < deadline:
        time.sleep(0.1)
    assert not any(alive(p) for p in pids), "the LocalCluster's workers outlived Ctrl-C"
    assert time.perf_counter() - started < 15.0  # not the 30 s runs' time
    # "third" starts once a first run has ended: that run's folder arrived whole, nothing else did
    folders = list(tmp_path.iterdir())
    assert folders and all((f / "summary.json").is_file() for f in folders), folders
    assert not (tmp_path / "third").exists()
    ex.close()  # a second close is harmless


def test_a_dask_run_past_its_timeout_is_cancelled_and_reported_timeout(cluster, tmp_path):
    # last in this module: the cancelled task goes on in its worker until it ends
    specs = [small_spec("endless", 600.0, timeout_s=2.0), small_spec("quick", 0.5, figures=False)]
    outcomes = {o.run_id: o for o in cluster.map(specs, tmp_path)}
    assert (outcomes["endless"].status, outcomes["endless"].verdict) == ("timeout", "diverged")
    assert "2 s" in outcomes["endless"].error and outcomes["endless"].run_dir is None
    assert outcomes["quick"].status == "completed"
    assert not (tmp_path / "endless").exists()


def test_local_cluster_workers_run_opencv_on_their_share_of_the_cores(cluster):
    import cv2

    from avs_cli.experiment.executor import threads_per_worker

    threads = cluster._client.run(cv2.getNumThreads)
    assert sorted(threads.values()) == [threads_per_worker(2)] * 2


def test_a_joined_cluster_ships_the_folders_and_gives_what_our_local_cluster_writes_in_place(cluster, tmp_path):
    # joined by its address, the same cluster is one whose workers may not share our files:
    # runs come back packed; on our own LocalCluster they are written beside their folders
    specs = [small_spec(f"K_a0={g}", 1.0, f"controller.K_a[0]={g}") for g in (0.03, 0.3)]
    with DaskExecutor(cluster._client.scheduler.address) as joined:
        shipped = {o.run_id: o for o in joined.map(specs, tmp_path / "shipped")}
    beside = {o.run_id: o for o in cluster.map(specs, tmp_path / "beside")}
    for run_id, outcome in shipped.items():
        assert comparable(beside[run_id]) == comparable(outcome) and outcome.status == "completed"
        for name in RUN_FILES - {"affine.png", "points.png"}:
            here, there = (tmp_path / root / run_id / name for root in ("beside", "shipped"))
            assert here.read_bytes() == there.read_bytes()
    for root in ("shipped", "beside"):
        assert sorted(p.name for p in (tmp_path / root).iterdir()) == sorted(shipped)  # nothing hidden left


def test_a_run_given_up_leaves_no_folder_once_its_local_cluster_has_stopped(tmp_path):
    with DaskExecutor(n_workers=1) as ex:
        [outcome] = ex.map([small_spec("endless", 600.0, timeout_s=1.5)], tmp_path)
        assert outcome.status == "timeout"
        assert [p.name.split(".dask-")[0] for p in tmp_path.iterdir()] == [".endless"]  # its task runs on
    assert list(tmp_path.iterdir()) == []


def test_a_run_written_beside_replaces_an_earlier_folder_of_its_id_whole(tmp_path):
    from avs_cli.experiment.dask_workers import _move_into_place, run_beside

    old = tmp_path / "one"
    old.mkdir()
    (old / "stale.txt").write_text("from an earlier batch")
    part = tmp_path / ".one.dask-x"
    outcome, data = run_beside(small_spec("one", 0.5, figures=False), str(part))
    assert data == b"" and outcome.status == "completed" and (part / "summary.json").is_file()
    _move_into_place(part, old)
    assert sorted(p.name for p in old.iterdir()) == ["log.mcap", "scenario.yaml", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one"]


def test_a_run_whose_worker_dies_midway_runs_again_from_an_empty_folder_and_arrives_whole(tmp_path):
    with DaskExecutor(n_workers=2) as ex:  # the scheduler's default: a task whose worker died runs again
        stop = threading.Event()
        killed: list[int] = []

        def kill_midway() -> None:
            while not stop.is_set():  # once the run has written into its folder beside
                if any(any(p.rglob("*")) for p in tmp_path.glob(".victim.dask-*")):
                    for address, keys in ex._client.processing().items():
                        if any("avs-run-victim-" in str(k) for k in keys):
                            killed.append(ex._client.run(os.getpid, workers=[address])[address])
                            os.kill(killed[-1], signal.SIGKILL)
                            return
                time.sleep(0.01)

        killer = threading.Thread(target=kill_midway, daemon=True)
        killer.start()
        try:
            [outcome] = ex.map([small_spec("victim", 20.0)], tmp_path)
        finally:
            stop.set()
        killer.join(5.0)
    assert len(killed) == 1, "the run ended before its worker could be killed midway"
    assert outcome.status == "completed", outcome
    assert {p.name for p in (tmp_path / "victim").iterdir()} == RUN_FILES
    assert json.loads((tmp_path / "victim" / "summary.json").read_text()) == outcome.summary
    assert [p.name for p in tmp_path.iterdir()] == ["victim"]

"""Executors, checkpoints and resuming: the same results whichever way nodes run.

Runs are 0.3 s (300 steps) of light cargo at 20 m/s on moisture from 0 to
30 %: enough for rigid and flexible wheels (see test_collocation), and all
that matters here is that the arrays agree exactly.
"""

import io
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from terramech.cli import main
from terramech.progress import ProgressBar
from terramech.scenario import parse_scenario
from terramech.study import run_study
from terramech.study.checkpoints import Checkpoints
from terramech.study.executors import (
    DaskExecutor,
    InProcessExecutor,
    ProcessExecutor,
    make_executor,
)
from terramech.vehicle.outputs import STATISTICS as OUTPUTS


def _assert_same(a, b):
    for name, array in a.raw.items():
        if name != "wall_time_s":
            np.testing.assert_array_equal(array, b.raw[name], err_msg=name)
    for name in OUTPUTS:
        np.testing.assert_array_equal(a.mean(name), b.mean(name), err_msg=name)
        np.testing.assert_array_equal(a.std(name), b.std(name), err_msg=name)


@pytest.fixture(scope="module")
def scenario(moisture_study):
    return parse_scenario(moisture_study(0.3, 2), name="moisture")


@pytest.fixture(scope="module")
def in_process(scenario):
    return run_study(scenario, chunk_size=2)


@pytest.mark.subprocess
def test_dask_executor_equals_in_process(scenario, in_process):
    pytest.importorskip("dask.distributed")
    # Two worker threads in this process (quick to start, 127.0.0.1 only);
    # chunks of one node finish in any order.
    with DaskExecutor(workers=2, processes=False) as executor:
        assert executor.client.scheduler.address.startswith("inproc://")  # no sockets
        result = run_study(scenario, executor=executor, chunk_size=1)
    assert executor.client is None  # closed
    executor.close()  # idempotent
    _assert_same(result, in_process)


@pytest.mark.subprocess
def test_a_running_scheduler_is_reached_by_its_address(
    tmp_path, scenario, in_process, moisture_study
):
    """``--executor dask://HOST:PORT``: a scheduler on 127.0.0.1 with one worker thread."""
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
        host="127.0.0.1", dashboard_address=None,
    ) as cluster:  # fmt: skip
        address = cluster.scheduler_address.replace("tcp://", "dask://")
        assert address.startswith("dask://127.0.0.1:")
        (tmp_path / "s.toml").write_text(moisture_study(0.3, 2))
        out = tmp_path / "o"
        assert (
            main(
                [
                    "run",
                    str(tmp_path / "s.toml"),
                    "--out",
                    str(out),
                    "--executor",
                    address,
                    "--quiet",
                ]
            )
            == 0
        )
    with xr.open_dataset(out / "results.nc") as ds:
        np.testing.assert_array_equal(ds["sinkage"].values, in_process.raw["sinkage"])
        np.testing.assert_array_equal(
            ds["sinkage_std"].values, in_process.std("sinkage")
        )


@pytest.mark.subprocess
def test_local_processes_equal_in_process(scenario, in_process):
    with ProcessExecutor(2) as executor:
        result = run_study(scenario, executor=executor, chunk_size=2)
    _assert_same(result, in_process)


@pytest.mark.subprocess
def test_worker_processes_stream_their_chunks_to_files(
    tmp_path, scenario, in_process, monkeypatch
):
    """With an output folder, each worker saves its chunk; only paths come back."""
    saved_here = []
    original = Checkpoints.save

    def spy(self, node_ids, arrays):  # the parent's saves (the workers spawn)
        saved_here.append(node_ids)
        return original(self, node_ids, arrays)

    monkeypatch.setattr(Checkpoints, "save", spy)
    with ProcessExecutor(2) as executor:
        result = run_study(scenario, executor=executor, chunk_size=2, out=tmp_path)
    _assert_same(result, in_process)
    assert saved_here == []  # every chunk was saved by its worker
    files = sorted((tmp_path / "checkpoints").glob("chunk-*.npz"))
    assert len(files) == 2  # 3 nodes, 2 per chunk, the nominal run in the first
    # A rerun resumes from the workers' files: nothing runs again.
    again = run_study(scenario, chunk_size=2, out=tmp_path)
    _assert_same(again, in_process)
    assert again.nodes_resumed == 3


@pytest.mark.subprocess
def test_dask_streams_chunks_and_bounds_the_tasks_in_flight(
    tmp_path, scenario, in_process, monkeypatch
):
    """At most max(8, 4 per worker thread) tasks in flight; files, not arrays."""
    pytest.importorskip("dask.distributed")
    with DaskExecutor(workers=1, processes=False) as executor:
        count = {"submitted": 0, "handed": 0, "peak": 0}
        submit = executor.client.submit

        def counting(fn, job, **kw):
            count["submitted"] += 1
            ahead = count["submitted"] - count["handed"]
            count["peak"] = max(count["peak"], ahead)
            return submit(fn, job, **kw)

        monkeypatch.setattr(executor.client, "submit", counting)
        jobs = list(range(-20, 20))
        got = {}
        for i, value in executor.map(abs, jobs):
            got[i] = value
            count["handed"] += 1
        assert got == {i: abs(j) for i, j in enumerate(jobs)}
        # 8 in flight, and the one finished but not yet handed over.
        assert count["peak"] == 9 and count["submitted"] == len(jobs)
        result = run_study(scenario, executor=executor, chunk_size=1, out=tmp_path)
    _assert_same(result, in_process)
    # 3 nodes, one per chunk, the nominal run joining the first: 3 files.
    assert len(list((tmp_path / "checkpoints").glob("chunk-*.npz"))) == 3


@pytest.mark.subprocess
def test_a_failing_dask_task_raises_its_error():
    pytest.importorskip("dask.distributed")
    import math

    with (
        DaskExecutor(workers=1, processes=False) as executor,
        pytest.raises(ValueError, match="math domain error"),
    ):
        list(executor.map(math.sqrt, [4.0, -1.0, 9.0]))


def test_a_chunk_file_the_parent_cannot_read_is_named(tmp_path):
    checkpoints = Checkpoints(tmp_path, "k" * 32, 4, 11)
    with pytest.raises(ValueError, match="shared filesystem") as info:
        checkpoints.load(tmp_path / "chunk-000000-n2.npz")
    assert info.value.parameter == "executor"


def test_mujoco_threads_give_the_same_study(scenario, in_process):
    """MuJoCo's batch threads step the copies; the numbers do not change."""
    _assert_same(run_study(scenario, chunk_size=2, threads=2), in_process)
    with pytest.raises(ValueError, match="threads must be an integer >= 1") as info:
        run_study(scenario, threads=0)
    assert info.value.parameter == "threads"  # the command line names --threads


def test_executor_names():
    assert isinstance(make_executor(None), InProcessExecutor)
    assert make_executor("processes:3").workers == 3
    for bad, message in [
        ("threads", "executor must be one of"),
        ("processes:x", "needs an integer N"),
        ("dask://nohost", "must read dask://HOST:PORT"),
    ]:
        with pytest.raises(ValueError, match=message):
            make_executor(bad)


def test_bad_study_flags_exit_2(tmp_path, capsys, moisture_study):
    (tmp_path / "s.toml").write_text(moisture_study(0.3, 1))
    assert (
        main(
            [
                "run",
                str(tmp_path / "s.toml"),
                "--out",
                str(tmp_path / "o"),
                "--executor",
                "threads",
            ]
        )
        == 2
    )
    assert "--executor must be one of" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(
            [
                "run",
                str(tmp_path / "s.toml"),
                "--out",
                str(tmp_path / "o"),
                "--chunk-size",
                "0",
            ]
        )
    assert info.value.code == 2
    with pytest.raises(SystemExit) as info:
        main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
              "--threads", "none"])  # fmt: skip
    assert info.value.code == 2
    assert "--threads: must be an integer >= 1" in capsys.readouterr().err
    assert not (tmp_path / "o" / "results.nc").exists()


@pytest.mark.subprocess
@pytest.mark.slow
def test_a_run_killed_half_way_resumes_and_ends_identical(
    tmp_path, moisture_study, await_checkpoint
):
    """SIGKILL after the first checkpoint; the rerun reuses it and ends the same."""
    study = tmp_path / "study.toml"
    study.write_text(moisture_study(0.3, 5))  # 6 nodes, 1 per chunk
    out = tmp_path / "killed"
    command = [
        sys.executable,
        "-m",
        "terramech",
        "run",
        str(study),
        "--out",
        str(out),
        "--chunk-size",
        "1",
        "--quiet",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        await_checkpoint(proc, out)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "results.nc").exists()  # killed before the end
    saved = len(list((out / "checkpoints").glob("chunk-*.npz")))
    assert 1 <= saved < 6

    rerun = subprocess.run(
        command[:-1], env=env, capture_output=True, text=True, timeout=300
    )
    assert rerun.returncode == 0, rerun.stderr
    line = next(
        x for x in rerun.stdout.splitlines() if "reused" in x and "checkpoints" in x
    )
    reused = int(line.split("reused")[1].split()[0])
    assert 1 <= reused < 6
    assert f"{6 - reused} nodes run, {reused} reused" in rerun.stdout

    assert main(["run", str(study), "--out", str(tmp_path / "whole"), "--quiet"]) == 0
    with (
        xr.open_dataset(out / "results.nc") as a,
        xr.open_dataset(tmp_path / "whole" / "results.nc") as b,
    ):
        assert a.attrs["nodes_resumed"] == reused and b.attrs["nodes_resumed"] == 0
        for name in b.data_vars:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_checkpoints_of_another_study_are_removed(
    tmp_path, scenario, in_process, moisture_study
):
    first = run_study(scenario, tmp_path, chunk_size=2)
    _assert_same(first, in_process)
    folder = tmp_path / "checkpoints"
    (folder / ".chunk-000000-n2.abc123.npz").write_bytes(
        b"half written"
    )  # a killed write
    again = run_study(scenario, tmp_path, chunk_size=2)
    assert again.nodes_resumed == 3 and not list(folder.glob(".*"))
    _assert_same(again, in_process)
    other = parse_scenario(moisture_study(0.3, 1), name="moisture")
    messages = []
    fresh = run_study(other, tmp_path, log=messages.append)
    assert fresh.nodes_resumed == 0
    assert any("removed 2 checkpoint files of another study" in m for m in messages)
    assert Checkpoints(folder, "x", 0).open() == {}  # and a different key again


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_draws_on_a_terminal_only():
    tty = _Terminal()
    bar = ProgressBar(10, 2, stream=tty)
    bar.update(6.5, force=True)
    bar.close()
    bar.close()
    text = tty.getvalue()
    assert "nodes 6.5/10" in text and "elapsed" in text and "remaining" in text
    assert text.endswith("\n") and text.count("\n") == 1
    for stream, enabled in ((io.StringIO(), True), (_Terminal(), False)):
        quiet = ProgressBar(10, stream=stream, enabled=enabled)
        quiet.update(5, force=True)
        quiet.close()
        assert stream.getvalue() == ""


class _ShippingInProcess(InProcessExecutor):
    """Runs in this process but sizes tasks as for two remote workers."""

    ships_results = True

    def __init__(self):
        self.jobs = []

    @property
    def slots(self) -> int:
        return 2

    def map(self, fn, jobs, progress=None):
        self.jobs.extend(jobs)
        return super().map(fn, jobs, progress)


def test_batches_per_task_holds_a_seconds_work_and_four_tasks_a_worker():
    from terramech.study.runner import TASK_COPY_STEPS, batches_per_task

    # 5 s runs at 1 ms: a batch of 64 is the work of a task already.
    assert batches_per_task(100_000, 64, 5000, 16) == 1
    # 0.05 s runs: 100 batches would make TASK_COPY_STEPS; 10 000 nodes on
    # 2 workers are cut into at least 8 tasks, so 19 batches a task.
    assert -(-TASK_COPY_STEPS // (64 * 50)) == 100
    assert batches_per_task(10_000, 64, 50, 2) == 19
    assert batches_per_task(10_000_000, 64, 50, 2) == 100
    assert batches_per_task(100, 64, 50, 2) == 1  # too few nodes to merge


def test_tasks_of_several_batches_give_the_same_study(tmp_path):
    """Short runs, shipped to workers: several lock-step batches to a task
    (one checkpoint file each), the same numbers as one batch at a time."""
    text = MIXED_CARGO_SHORT
    scenario = parse_scenario(text, name="short")
    alone = run_study(scenario, chunk_size=1)
    executor = _ShippingInProcess()
    shipped = run_study(scenario, executor=executor, chunk_size=1, out=tmp_path)
    _assert_same(shipped, alone)
    sizes = [job.batches for job in executor.jobs]
    # 24 nodes in batches of 1 (the nominal run joins the first), 2 slots: at
    # least 4 tasks a slot, so 3 batches a task; the last 2 x 2 batches one
    # to a task (a short tail).
    assert sizes == [(2, 1, 1)] + [(1, 1, 1)] * 5 + [(1, 1)] + [(1,)] * 4
    files = sorted((tmp_path / "checkpoints").glob("chunk-*.npz"))
    assert len(files) == len(executor.jobs) == 11
    again = run_study(scenario, chunk_size=1, out=tmp_path)  # resumes the tasks
    assert again.nodes_resumed == 24
    _assert_same(again, alone)


#: 24 Monte Carlo nodes of 0.02 s runs (cargo uncertain: a model per node).
MIXED_CARGO_SHORT = """
[run]
duration = 0.02
[uncertainty]
method = "montecarlo"
samples = 24
seed = 5
[[uncertainty.parameter]]
name = "vehicle.cargo_mass"
distribution = "uniform"
low = 0.0
high = 2000.0
"""

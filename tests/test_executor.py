"""The executor (streetloc/core/executor.py): the same results on local processes and on a real
Dask cluster, a cluster that does not answer stops a stage with one line and exit code 2
before anything is written, and a worker killed mid-task is retried or the stage fails with
its outputs untouched."""

from __future__ import annotations

import hashlib
import operator
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import dask
import pytest
import yaml
from distributed import KilledWorker

from streetloc.config.params import ExecutorParams
from streetloc.core.executor import ExecutorError, open_executor
from streetloc.core.io import atomic_dir
from tests.conftest import ROOT, SMOKE_PARAMS, params_with

LOCAL_DASK = ExecutorParams(backend="dask", workers=2)


def _free_port() -> int:
    """A local port that nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _write_or_die(task: tuple[int, Path, Path | None]) -> str:
    """Write ``<i>.txt`` into the stage's folder; with a marker path, kill this worker process the
    first time (a half-written file left behind), as an out-of-memory kill would."""
    i, out, marker = task
    path = out / f"{i}.txt"
    if marker is not None and not marker.exists():
        marker.touch()
        path.write_text("half")
        os.kill(os.getpid(), signal.SIGKILL)
    path.write_text(f"task {i}\n" * (i + 1))
    return path.name


def _always_die(task: int) -> int:
    os.kill(os.getpid(), signal.SIGKILL)
    return task


def _tree_bytes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("params,workers", [(ExecutorParams(), 1), (ExecutorParams(), 2), (LOCAL_DASK, 2),
                                            (LOCAL_DASK, 1)])
def test_results_come_in_task_order_on_every_backend(params: ExecutorParams, workers: int):
    with open_executor(params) as ex:
        assert list(ex.map(operator.neg, range(40), workers, "test", chunksize=3)) == [-i for i in range(40)]
        assert sorted(ex.map(operator.neg, range(9), workers, "test", ordered=False)) == list(range(-8, 1))


def test_local_cluster_passes_the_shared_files_check_and_leaves_no_probe(tmp_path: Path):
    with open_executor(LOCAL_DASK) as ex:
        ex.check_shared(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_unanswered_address_raises_naming_the_key():
    with pytest.raises(ExecutorError) as err, \
            open_executor(ExecutorParams(backend="dask", address=f"tcp://127.0.0.1:{_free_port()}")):
        pass
    assert str(err.value).startswith("executor.address: got 'tcp://127.0.0.1:")
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("stage", ["simulate", "images", "train", "record_variant"])
def test_stage_exits_2_on_an_unanswered_address_and_writes_nothing(tmp_path: Path, stage: str):
    data = params_with("executor.backend", "dask")
    data["executor"]["address"] = f"tcp://127.0.0.1:{_free_port()}"
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(data))
    variant = [data["robustness"]["variants"][0]] if stage.endswith("_variant") else []
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / f"{stage}.py"), *variant], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("params error: executor.address: got 'tcp://"), lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.yaml"]


def test_killed_worker_is_retried_and_the_output_is_the_clean_one(tmp_path: Path):
    tasks = range(6)
    with open_executor() as ex, atomic_dir(tmp_path / "clean") as out:
        clean_names = list(ex.map(_write_or_die, [(i, out, None) for i in tasks], 2, "clean"))
    with open_executor(LOCAL_DASK) as ex, atomic_dir(tmp_path / "killed") as out:
        names = list(ex.map(_write_or_die, [(i, out, tmp_path / "died" if i == 3 else None) for i in tasks],
                            2, "killed"))
    assert (tmp_path / "died").exists()  # a worker did die mid-task
    assert names == clean_names
    assert _tree_bytes(tmp_path / "killed") == _tree_bytes(tmp_path / "clean")


def test_worker_killed_past_the_retries_fails_the_stage_with_nothing_written(tmp_path: Path):
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), pytest.raises(KilledWorker), \
            open_executor(LOCAL_DASK) as ex, atomic_dir(tmp_path / "out") as out:
        (out / "partial.txt").write_text("half")
        list(ex.map(_always_die, range(3), 2, "doomed"))
    assert list(tmp_path.iterdir()) == []


def _run_simulate(cwd: Path, executor: dict) -> None:
    data = yaml.safe_load(SMOKE_PARAMS.read_text())
    data["executor"] = executor
    (cwd / "params.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / "simulate.py")], cwd=cwd,
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]


def test_smoke_simulate_on_a_local_dask_cluster_is_byte_identical_to_processes(tmp_path: Path):
    """The smoke pipeline's simulate stage, on local processes and on Dask's own local cluster
    of 2 single-threaded worker processes: every output file has the same bytes."""
    (tmp_path / "processes").mkdir()
    (tmp_path / "dask").mkdir()
    _run_simulate(tmp_path / "processes", {"backend": "processes", "address": None, "workers": 2})
    _run_simulate(tmp_path / "dask", {"backend": "dask", "address": None, "workers": 2})
    outputs = ("data/raw", "reports/simulate", "reports/simulate_metrics.json")
    for name in outputs:
        a, b = tmp_path / "processes" / name, tmp_path / "dask" / name
        assert (_tree_bytes(a) if a.is_dir() else a.read_bytes()) == (_tree_bytes(b) if b.is_dir()
                                                                      else b.read_bytes()), name
    assert len(_tree_bytes(tmp_path / "dask" / "data" / "raw")) > 20


def test_cnns_trained_on_a_local_dask_cluster_are_byte_identical_to_the_serial_run(tmp_path: Path):
    """Two small CNNs trained one after another in this process (the ``processes`` default) and
    on 2 Dask workers: the same model and curve bytes (each task seeds torch itself)."""
    import cv2
    import numpy as np
    import pandas as pd

    from streetloc.config.params import TrainParams
    from streetloc.pipeline.train import _train_task, _TrainTask

    rng = np.random.default_rng(0)
    drive = tmp_path / "images"
    (drive / "lidar25d").mkdir(parents=True)
    for frame in range(6):
        image = rng.integers(0, 255, (224, 224, 3), np.uint8)
        cv2.imwrite(str(drive / "lidar25d" / f"{frame:06d}.png"), image)
    db, y = pd.DataFrame({"frame": range(6)}), np.array([0, 1, 0, 1, 0, 1])
    p = TrainParams(epochs=1, batch_size=3, threads=1)
    outputs = {}
    for name, params in (("serial", ExecutorParams()), ("dask", LOCAL_DASK)):
        out = tmp_path / name
        out.mkdir()
        tasks = [_TrainTask(p, protocol, "lidar25d", drive, db, y, [1, 2], out, out)
                 for protocol in ("drives", "random70")]
        with open_executor(params) as ex:
            list(ex.map(_train_task, tasks, 1 if ex.client is None else 2, "train"))
        outputs[name] = _tree_bytes(out)
    assert len(outputs["serial"]) == 4
    assert outputs["dask"] == outputs["serial"]

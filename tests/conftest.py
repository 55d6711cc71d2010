"""Shared fixtures: the real configs and small real pybullet worlds."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import pybullet as pb
import pytest

from streetloc.config.params import Params, load_params

ROOT = Path(__file__).resolve().parents[1]
SMOKE_PARAMS = ROOT / "tests" / "smoke.params.yaml"


def run_ok(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """Run a command (the venv's ``dvc`` first on PATH) in ``cwd``; fail the test, with the
    end of its output, unless it exits 0."""
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "DVC_NO_ANALYTICS": "1"}
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def params_with(key: str, value) -> dict:
    """The committed params.yaml as a mapping, with the dotted ``key`` set to ``value``."""
    import yaml

    data = yaml.safe_load((ROOT / "params.yaml").read_text())
    *path, last = key.split(".")
    node = data
    for k in path:
        node = node[k]
    node[last] = value
    return data


def smoke_clone(dst: Path, leave_out: tuple[str, ...] = (), write: dict[str, str] | None = None) -> None:
    """The project's tracked and unignored files (but those under ``leave_out``) in ``dst``,
    with the smoke params as ``params.yaml``, no ``dvc.lock`` and the files of ``write``
    (relative path → text), committed to a fresh git repo."""
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split("\0")
    for rel in filter(lambda r: r and not r.startswith(leave_out), files):
        if (ROOT / rel).is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, dst / rel)
    shutil.copy(SMOKE_PARAMS, dst / "params.yaml")
    (dst / "dvc.lock").unlink(missing_ok=True)
    for rel, text in (write or {}).items():
        (dst / rel).write_text(text)
    git = ["git", "-c", "user.name=ci", "-c", "user.email=ci@localhost"]
    subprocess.run(["git", "init", "-q"], cwd=dst, check=True)
    subprocess.run(git + ["add", "-A"], cwd=dst, check=True)
    subprocess.run(git + ["commit", "-qm", "smoke"], cwd=dst, check=True)


class SmokeRun(NamedTuple):
    """The pipeline run on the smoke params in a clone (:func:`smoke_pipeline`), and what its
    first ``dvc repro`` wrote, kept before any test changes the clone."""

    path: Path
    lock: str  # dvc.lock
    metrics: bytes  # reports/metrics.json


@pytest.fixture(scope="session")
def smoke_pipeline(tmp_path_factory) -> SmokeRun:
    """The project's tracked and unignored files in a fresh git repo, with the smoke params,
    after ``dvc repro``; without the city-size study (``scale/``, tests/test_scale.py), whose
    stages `dvc status` would otherwise list beside the pipeline's. One run for the session:
    the end-to-end modules share it."""
    dst = tmp_path_factory.mktemp("clone")
    smoke_clone(dst, ("scale/",))
    run_ok(["dvc", "repro"], dst)
    return SmokeRun(dst, (dst / "dvc.lock").read_text(), (dst / "reports" / "metrics.json").read_bytes())


@pytest.fixture(scope="session")
def smoke_params() -> Params:
    return load_params(SMOKE_PARAMS)


@pytest.fixture()
def client() -> Iterator[int]:
    """An empty pybullet DIRECT client with a ground plane."""
    cid = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, -9.81, physicsClientId=cid)
    plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
    pb.createMultiBody(0, plane, -1, [0, 0, 0], physicsClientId=cid)
    yield cid
    pb.disconnect(physicsClientId=cid)


def add_box(client: int, center: tuple[float, float, float], half: tuple[float, float, float]) -> int:
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.3, 0.2, 1],
                               physicsClientId=client)
    return pb.createMultiBody(0, col, vis, center, physicsClientId=client)

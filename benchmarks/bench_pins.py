"""What CPU-independent bytes cost the pipeline: each stage run as the pipeline runs it
(``pinned``) and with the pins taken out (``free``), in turn, side by side (prints figures;
not a test).

``free`` is the same code with the kernel choices a plain install makes: torch's defaults
(oneDNN and NNPACK on, oneMKL dispatching by CPU instead of its COMPATIBLE branch:
``streetloc.exact.exacttorch`` undone before the first MKL call) and numpy's own matmul and
transcendental loops in place of :mod:`streetloc.exact.exactmath`'s (BLAS products, SIMD
``exp``/``arctan2``…). Its outputs are other bytes (on another CPU, other bytes again),
so each stage runs in a git checkout where ``dvc repro`` has run (and committed nothing
since), and after a ``free`` run ``dvc checkout --force`` and ``git checkout reports`` put
the stage's pinned outputs back for the next stage.

Per stage: wall-clock seconds and CPU seconds (user + system of the stage's processes),
medians over ``--repeats`` (the two configurations alternate which runs first), and the
ratio pinned / free. The robustness stage runs ``--variants``, a subset of the default sweep
with each kind of variant (re-recorded in weather, re-lit, LiDAR fault, camera fault) in
the sweep's proportions (default: half of it), and the sweep's figure is the subset's times
the sweep's size over the subset's.

    python benchmarks/bench_pins.py --workdir DIR [--stages simulate images train localize track robustness]
                                    [--repeats 1] [--variants fog,rain,...]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import yaml

from streetloc.config.variants import variant_overrides

ROOT = Path(__file__).resolve().parents[1]

# Run in the child process, before the stage script: the pins undone.
FREE = r"""
import os, runpy, sys
import numpy as np
import streetloc  # the thread-count variables, as a stage sets them
from streetloc.exact import exactmath
from streetloc.exact.exacttorch import torch  # sets MKL_CBWR and turns oneDNN and NNPACK off
# MKL reads MKL_CBWR at its first call, which has not happened yet.
del os.environ["MKL_CBWR"]
torch.backends.mkldnn.enabled = True
torch.backends.nnpack.set_flags(True)
def _same_dtype(fn):
    def call(*args):
        arrays = [np.asarray(a) for a in args]
        floats = [a.dtype if a.dtype in (np.float32, np.float64) else np.float64 for a in arrays]
        dtype = np.result_type(*floats)
        return fn(*[a.astype(dtype) for a in arrays])
    return call
for name in ("exp", "log", "tan", "arctan", "arccos", "arctan2"):
    setattr(exactmath, name, _same_dtype(getattr(np, name)))
exactmath.wrap_angle = lambda a: np.arctan2(np.sin(a), np.cos(a))
exactmath.matmul = lambda a, b: np.matmul(np.asarray(a), np.asarray(b))
exactmath.rotate = lambda points, rotation: np.asarray(points) @ np.asarray(rotation).T
exactmath.dot = lambda a, b: float(np.dot(np.asarray(a, np.float64), np.asarray(b, np.float64)))
exactmath.norm = lambda v: float(np.linalg.norm(np.asarray(v, np.float64)))
sys.argv = [sys.argv[1]]
runpy.run_path(sys.argv[0], run_name="__main__")
"""

PINNED = r"""
import runpy, sys
sys.argv = [sys.argv[1]]
runpy.run_path(sys.argv[0], run_name="__main__")
"""

KINDS = ("weather", "lit", "lidar_fault", "camera_fault")


def variant_kind(name: str) -> str:
    """What a variant does (``streetloc.config.variants``), for the extrapolation: re-records the drive
    in weather or under other light, or faults the LiDAR's or the camera's recording."""
    overrides = variant_overrides(name)
    if "condition" in overrides:
        return "weather" if overrides["condition"] in ("rain", "fog") else "lit"
    return "lidar_fault" if any(k.startswith("lidar_") for k in overrides) else "camera_fault"


def run_stage(workdir: Path, stage: str, config: str, variants: list[str] = ()) -> tuple[float, float]:
    """(wall s, CPU s) of one run of ``stages/<stage>.py`` in ``workdir``; ``robustness``: the
    ``record_variant`` and ``localize_variant`` stages of each of ``variants``."""
    if stage == "robustness":
        runs = [run_stage(workdir, f"{kind}_variant", config, [v]) for v in variants
                for kind in ("record", "localize")]
        return sum(w for w, _ in runs), sum(c for _, c in runs)
    env = {**os.environ, "PYTHONPATH": str(workdir)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", FREE if config == "free" else PINNED, f"stages/{stage}.py",
                           *variants], cwd=workdir, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"{stage} ({config}) failed:\n{proc.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def restore(workdir: Path, stage: str, variants: list[str] = ()) -> None:
    """The stage's pinned outputs back: the cached ones from the DVC cache, the small
    reports (``cache: false``, committed) from git."""
    dvc = Path(sys.executable).parent / "dvc"
    subprocess.run(["git", "checkout", "-q", "--", "reports"], cwd=workdir, check=True)
    targets = [f"record_variant@{v}" for v in variants] if stage == "robustness" else [stage]
    subprocess.run([str(dvc), "checkout", "--force", "-q", *targets], cwd=workdir, check=True,
                   env={**os.environ, "PATH": f"{dvc.parent}{os.pathsep}{os.environ['PATH']}"})


def row(label: str, pinned: tuple[float, float], free: tuple[float, float]) -> str:
    (pw, pc), (fw, fc) = pinned, free
    return f"{label:<22}{pw:>12.1f}s{fw:>10.1f}s{pw / fw:>7.2f}{pc:>11.1f}s{fc:>9.1f}s{pc / fc:>7.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workdir", type=Path, required=True, help="a checkout where dvc repro has run")
    ap.add_argument("--stages", nargs="+", default=["simulate", "images", "train", "localize", "track",
                                                     "robustness"])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--variants", default="fog,rain,fog_mor30,rain_50mmh,dusk,dropout_10,dropout_50,"
                                           "noise_5cm,exposure_x0.5,blackout")
    args = ap.parse_args()
    workdir = args.workdir.resolve()
    params_path = workdir / "params.yaml"
    original = params_path.read_text()
    default_variants = yaml.safe_load(original)["robustness"]["variants"]
    subset = args.variants.split(",")
    rows = []
    for stage in args.stages:
        runs: dict[str, list[tuple[float, float]]] = {"pinned": [], "free": []}
        try:
            if stage == "robustness":  # a subset of the sweep, one variant of each kind
                data = yaml.safe_load(original)
                data["robustness"]["variants"] = subset
                params_path.write_text(yaml.safe_dump(data, sort_keys=False))
            for r in range(args.repeats):
                for config in (("pinned", "free") if r % 2 == 0 else ("free", "pinned")):
                    runs[config].append(run_stage(workdir, stage, config, subset))
                    if config == "free":
                        restore(workdir, stage, subset)
                    wall, cpu = runs[config][-1]
                    print(f"  {stage} {config}: {wall:.1f} s wall, {cpu:.1f} s CPU", flush=True)
        finally:
            params_path.write_text(original)
        if stage == "robustness":
            restore(workdir, stage, subset)
        med = {c: (statistics.median(w for w, _ in v), statistics.median(u for _, u in v))
               for c, v in runs.items()}
        rows.append((stage, med))
    print(f"\n{'stage':<22}{'pinned wall':>13}{'free wall':>11}{'ratio':>7}{'pinned CPU':>12}"
          f"{'free CPU':>10}{'ratio':>7}")
    total = {"pinned": [0.0, 0.0], "free": [0.0, 0.0]}
    for stage, med in rows:
        scale, label = 1.0, stage
        if stage == "robustness":
            counts = {k: sum(variant_kind(v) == k for v in default_variants) for k in KINDS}
            in_subset = {k: sum(variant_kind(v) == k for v in subset) for k in KINDS}
            ratios = {counts[k] / in_subset[k] if in_subset[k] else None for k in KINDS if counts[k]}
            if len(ratios) == 1 and None not in ratios:  # the sweep's proportions: extrapolate
                scale = ratios.pop()
                label = f"robustness ×{scale:g}"
            else:
                label = "robustness (subset)"
        p, f = med["pinned"], med["free"]
        print(row(label, p, f))
        for c in total:
            total[c][0] += med[c][0] * scale
            total[c][1] += med[c][1] * scale
    p, f = total["pinned"], total["free"]
    print(row("all", p, f))
    print(f"\nrobustness: {len(subset)} of the sweep's {len(default_variants)} variants "
          f"({', '.join(subset)})")


if __name__ == "__main__":
    main()

"""Run the pipeline's numeric kernels natively and under an emulated CPU, and compare the bytes.

QEMU's user-mode emulator (``qemu-x86_64 -cpu <model>``) runs this machine's Python with
another CPU model's CPUID, so numpy, OpenBLAS, torch, glibc and Open3D each pick the code they
would pick on that CPU. The kernels every stored output rests on are run on recorded frames of
``data/raw`` (run in a workspace after ``dvc repro simulate``; its ``params.yaml``) both ways:

* the LiDAR weather models (fog at three MORs, rain at 5, 25 and 50 mm/h) and the sensor faults
  (dropout, range noise) on the frames' returns;
* every image kind of each frame, the map's turned camera-view wedges included
  (``streetloc.imaging.frames.frame_images``);
* Scan Context's descriptors and shift distances between the frames;
* the Bayes filter over the map's views (motion and observation updates, the estimate);
* the ICP target and a registration between two frames;
* the CNN's features of the frames' images (the Table I network, seeded, untrained).

It prints each kernel's hash both ways and exits 1 if any differs. The simulator itself
(pybullet) runs under QEMU too, at about 1/50 of its native speed, so it is left to the
pipeline runs. QEMU 7.2 (Debian 12's ``qemu-user``) crashes in numpy's code under pybullet;
QEMU 10 (``bookworm-backports``) runs it. QEMU's TCG emulates no AVX-512 CPU, so the model
unlike the host (``--cpu auto``, the default) is an AVX2 and FMA one, the CPUs the outputs are
claimed for: Intel's ``Haswell`` on an AVX-512 host or on an AMD one (another vendor: OpenBLAS
picks kernels by model, oneMKL by vendor), AMD's ``EPYC`` on an Intel AVX2 host. Older models
(``SandyBridge``: no AVX2, no FMA) fall outside the claim: glibc's libm then takes its
non-FMA paths.

    python scripts/check_emulated_cpu.py [--cpu auto] [--frames 3] [--drive data/raw/query]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def _digest(*arrays) -> str:
    import numpy as np

    h = hashlib.md5()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def kernel_hashes(drive: Path, frames: int) -> dict[str, str]:
    """Each kernel's output hash on the first ``frames`` frames of ``drive``."""
    import numpy as np
    import pandas as pd

    from streetloc.config.params import load_params
    from streetloc.core.io import read_depth_png, read_pcd_with_intensity, read_rgb_png
    from streetloc.icp.registration import icp_relative_pose, icp_target
    from streetloc.imaging.frames import frame_images, image_specs
    from streetloc.imaging.kinds import drive_kinds
    from streetloc.place.scancontext import column_shift_distance, scan_context
    from streetloc.sensor_models.beams import lidar_height_m
    from streetloc.sensor_models.faults import fault_lidar
    from streetloc.sensor_models.intensity import detection_threshold
    from streetloc.sensor_models.weather import apply_lidar_fog, apply_lidar_rain
    from streetloc.tracking.bayes_filter import MapViews, TrackSpec, track_drive

    params = load_params(Path("params.yaml"))
    sensors = json.loads((drive / "sensors.json").read_text())
    specs = image_specs(params.images, sensors)
    threshold = detection_threshold(params.lidar.min_reflectivity, params.lidar.max_range_m)
    out: dict[str, str] = {}
    clouds, descriptors = [], []
    for frame in range(frames):
        points, intensity = read_pcd_with_intensity(drive / "lidar" / f"{frame:06d}.pcd")
        rgb = read_rgb_png(drive / "rgb" / f"{frame:06d}.png")
        depth = read_depth_png(drive / "depth" / f"{frame:06d}.png")
        clouds.append(points)
        ranges = np.sqrt((points * points).sum(axis=1))
        valid = np.ones(len(points), bool)
        power = intensity.astype(np.float64) / (255.0 * np.pi * params.lidar.intensity_saturation_m ** 2)
        for mor in (50.0, 30.0, 20.0):
            r = apply_lidar_fog(ranges, valid, power, mor, threshold, np.random.default_rng(frame))
            out[f"fog_mor{mor:g}/{frame}"] = _digest(r.ranges, r.valid, r.power)
        for rate in (5.0, 25.0, 50.0):
            r = apply_lidar_rain(ranges, valid, power, rate, threshold, np.random.default_rng(frame))
            out[f"rain_{rate:g}mmh/{frame}"] = _digest(r.ranges, r.valid, r.power)
        faults = (("dropout_25", {"lidar_dropout": 0.25}), ("noise_5cm", {"lidar_range_sigma_m": 0.05}))
        for name, update in faults:
            drive_params = params.drives.query.model_copy(update=update)
            faulted = fault_lidar(points, intensity, drive_params, params.lidar.min_range_m,
                                  np.random.default_rng(frame))
            out[f"{name}/{frame}"] = _digest(faulted[0], faulted[1])
        for kind, image in sorted(frame_images(points, rgb, depth, specs, drive_kinds("map", params.images),
                                                         intensity).items()):
            out[f"image {kind}/{frame}"] = _digest(image)
        descriptors.append(scan_context(points, lidar_height_m(sensors)))
    out["scancontext descriptors"] = _digest(*descriptors)
    out["scancontext distances"] = _digest(*column_shift_distance(descriptors[0], np.array(descriptors)))
    target = icp_target(clouds[0])
    out["icp target"] = _digest(*target)
    pose, fitness = icp_relative_pose(clouds[1], target, np.eye(4))
    out["icp registration"] = _digest(pose, np.array([fitness]))

    poses = pd.read_csv(drive / "poses.csv")
    views = MapViews.from_poses(poses)
    rng = np.random.default_rng(0)
    k = 5
    near = rng.integers(0, 2 * views.n, (len(poses), k))
    dist = rng.random((len(poses), k))
    forward = np.abs(rng.normal(0.5, 0.05, len(poses)))
    res = track_drive(views, np.zeros(len(poses), int), forward, near, dist,
                      TrackSpec(**params.track.model_dump()))
    out["bayes filter"] = _digest(res.view, res.xy, res.street_mass)

    import torch

    from streetloc.cnn.network import LocalizationCNN, images_to_tensor, set_deterministic

    set_deterministic(0, 1)
    net = LocalizationCNN(len(poses["street"].unique())).eval()
    images = np.stack([frame_images(c, None, None, specs, ("lidar25d",))["lidar25d"] for c in clouds])
    with torch.no_grad():
        out["cnn features"] = _digest(net.pool2(images_to_tensor(images)).numpy())
    return out


def emulated_cpu_unlike_host() -> str:
    """A CPU with AVX2 and FMA (what the outputs are claimed for) unlike this one: Intel's
    Haswell on an AVX-512 host or an AMD one, AMD's EPYC (Zen 1) on an Intel AVX2 host. The
    vendor matters too: OpenBLAS picks its kernels by CPU model and oneMKL by vendor."""
    info = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").is_file() else ""
    return "Haswell" if " avx512f" in info or "AuthenticAMD" in info else "EPYC"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cpu", default="auto", help="QEMU CPU model (qemu-x86_64 -cpu help lists them); "
                    "auto: one unlike this machine's (see above)")
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--drive", type=Path, default=Path("data/raw/query"))
    ap.add_argument("--qemu", default="qemu-x86_64")
    ap.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        args.worker.write_text(json.dumps(kernel_hashes(args.drive, args.frames), sort_keys=True))
        return
    if args.cpu == "auto":
        args.cpu = emulated_cpu_unlike_host()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory(prefix="streetloc-emulated-") as work:
        results = {}
        for label, prefix in (("native", []), (f"qemu -cpu {args.cpu}", [args.qemu, "-cpu", args.cpu])):
            out = Path(work) / f"{len(results)}.json"
            cmd = [*prefix, sys.executable, __file__, "--worker", str(out), "--frames", str(args.frames),
                   "--drive", str(args.drive)]
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if proc.returncode != 0:
                tail = [ln for ln in proc.stderr.splitlines() if "TCG doesn't support" not in ln][-5:]
                sys.exit(f"{label}: exit code {proc.returncode}\n" + "\n".join(tail))
            results[label] = json.loads(out.read_text())
    (a_label, a), (b_label, b) = results.items()
    differ = sorted(k for k in a if a[k] != b.get(k))
    for key in sorted(a):
        print(f"{'DIFFERS' if key in differ else 'same   '}  {key}: {a[key][:12]} {b.get(key, '-')[:12]}")
    if differ:
        print(f"{len(differ)} of {len(a)} kernels differ between {a_label} and {b_label}")
        sys.exit(1)
    print(f"all {len(a)} kernels give the same bytes {a_label} and under {b_label}")


if __name__ == "__main__":
    main()

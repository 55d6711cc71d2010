"""Check that the OpenBLAS kernel does not change the recorded and imaged bytes.

OpenBLAS picks its kernel by CPU (``OPENBLAS_CORETYPE`` overrides the choice), so a
matrix product left in the data path would give other bytes on another machine. This
copies the project's tracked files to a temporary folder, runs ``dvc repro images``
(``simulate`` and ``images``) on the committed params there with ``OPENBLAS_CORETYPE``
set for that command alone, and compares the two stages' output hashes with the
committed ``dvc.lock``. Exit 0 when they are equal, 1 otherwise.

    python scripts/check_blas_kernel.py [--coretype Haswell] [--rev HEAD]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("simulate", "images")


def out_hashes(lock: dict) -> dict[str, list[tuple[str, str]]]:
    return {s: [(o["path"], o["md5"]) for o in lock["stages"][s]["outs"]] for s in STAGES}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--coretype", default="Haswell", help="OPENBLAS_CORETYPE for the run (default Haswell)")
    ap.add_argument("--rev", default="HEAD", help="the commit whose dvc.lock and files are checked")
    args = ap.parse_args()
    committed = yaml.safe_load(subprocess.run(["git", "show", f"{args.rev}:dvc.lock"], cwd=ROOT, check=True,
                                              capture_output=True, text=True).stdout)
    with tempfile.TemporaryDirectory(prefix="blas-kernel-") as tmp:
        work = Path(tmp) / "repo"
        subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(ROOT), str(work)], check=True)
        subprocess.run(["git", "checkout", "-q", args.rev], cwd=work, check=True)
        env = {**os.environ, "OPENBLAS_CORETYPE": args.coretype, "DVC_NO_ANALYTICS": "1",
               "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
        print(f"dvc repro images with OPENBLAS_CORETYPE={args.coretype} in {work} …", flush=True)
        subprocess.run(["dvc", "repro", "images"], cwd=work, env=env, check=True)
        got = out_hashes(yaml.safe_load((work / "dvc.lock").read_text()))
    want = out_hashes(committed)
    bad = [f"{s}: {p} committed {dict(want[s]).get(p)}, with {args.coretype} {h}"
           for s in STAGES for p, h in got[s] if dict(want[s]).get(p) != h]
    for s in STAGES:
        for p, h in got[s]:
            print(f"  {s:9s} {p:32s} {h}  {'same' if dict(want[s]).get(p) == h else 'DIFFERENT'}")
    if bad:
        print(f"OPENBLAS_CORETYPE={args.coretype} changed {len(bad)} outputs")
        sys.exit(1)
    print(f"same hashes with OPENBLAS_CORETYPE={args.coretype} as the committed dvc.lock ({args.rev})")


if __name__ == "__main__":
    main()

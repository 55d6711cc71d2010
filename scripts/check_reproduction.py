"""Check that the pipeline just run reproduced the committed results bit for bit.

A fresh clone's ``dvc repro`` skips every stage whose outputs are all committed to git
(``cache: false``: ``track``, ``evaluate``, the ``track_variant@…`` stages,
``robustness_summary``, ``report``) once its inputs reproduce, so it never runs them. With
``--rerun-committed`` those stages are first executed again (``dvc repro --force
--single-item``, in ``dvc.yaml`` order), so that every stage's outputs are made on this machine.

Then compares the workspace's ``dvc.lock`` with the committed one (``git show
HEAD:dvc.lock``: every stage's deps, params and outs, hashes included) and the
headline metrics of ``reports/metrics.json`` and ``reports/robustness.json``
with the committed ones; prints what differs and exits 1 if anything does.

    python scripts/check_reproduction.py [--rev HEAD] [--rerun-committed]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import yaml

HEADLINE_MODES = ("paper", "lidar", "lidar_icp", "scancontext", "oracle")
HEADLINE_KEYS = ("street_accuracy", "med_m", "recall1_5m")


def committed(rev: str, path: str) -> str:
    return subprocess.run(["git", "show", f"{rev}:{path}"], capture_output=True, text=True,
                          check=True).stdout


def lock_differences(old: dict, new: dict) -> list[str]:
    out = []
    for stage in sorted(set(old["stages"]) | set(new["stages"])):
        a, b = old["stages"].get(stage), new["stages"].get(stage)
        if a is None or b is None:
            out.append(f"dvc.lock: stage {stage} only in the {'workspace' if a is None else 'commit'}")
            continue
        for section in ("deps", "outs"):
            ha = {e["path"]: e.get("md5") for e in a.get(section, [])}
            hb = {e["path"]: e.get("md5") for e in b.get(section, [])}
            for path in sorted(set(ha) | set(hb)):
                if ha.get(path) != hb.get(path):
                    out.append(f"dvc.lock: {stage} {section[:-1]} {path}: {ha.get(path)} -> {hb.get(path)}")
        if a.get("params") != b.get("params"):
            out.append(f"dvc.lock: {stage} params differ")
    return out


def metric_differences(name: str, old: dict, new: dict) -> list[str]:
    out = []
    for group in sorted(set(old) | set(new)):
        for mode in HEADLINE_MODES:
            for key in HEADLINE_KEYS:
                a = old.get(group, {}).get(mode, {}).get(key)
                b = new.get(group, {}).get(mode, {}).get(key)
                if a != b:
                    out.append(f"{name}: {group}.{mode}.{key}: committed {a}, reproduced {b}")
    return out


def committed_output_stages(stages) -> list[str]:
    """The names of the stages (DVC ``Stage`` objects, in ``dvc.yaml`` order) whose outputs,
    metrics and plots are all uncached: the ones a fresh clone finds complete and skips."""
    return [s.addressing for s in stages if s.cmd and s.outs and not any(o.use_cache for o in s.outs)]


def pipeline_stages(stages, repo_root: str = ".") -> list:
    """The default pipeline's stages (``dvc.yaml`` at the root): not the city-size study's
    (``scale/dvc.yaml``), which ``dvc repro`` does not run and whose inputs a fresh clone lacks."""
    root = os.path.abspath(os.path.join(repo_root, "dvc.yaml"))
    return [s for s in stages if os.path.abspath(s.dvcfile.path) == root]


def rerun_committed_stages() -> None:
    from dvc.repo import Repo

    with Repo() as repo:
        names = committed_output_stages(pipeline_stages(repo.index.stages))
    print(f"re-executing the {len(names)} stages with committed outputs: {' '.join(names)}", flush=True)
    subprocess.run(["dvc", "repro", "--force", "--single-item", *names], check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rev", default="HEAD")
    ap.add_argument("--rerun-committed", action="store_true",
                    help="first execute again the stages a fresh clone skips (their outputs are in git)")
    args = ap.parse_args()
    if args.rerun_committed:
        rerun_committed_stages()
    problems = lock_differences(yaml.safe_load(committed(args.rev, "dvc.lock")),
                                yaml.safe_load(open("dvc.lock").read()))
    for path in ("reports/metrics.json", "reports/robustness.json"):
        problems += metric_differences(path, json.loads(committed(args.rev, path)),
                                       json.loads(open(path).read()))
    if problems:
        print(f"NOT reproduced ({len(problems)} differences):")
        print("\n".join(f"  {p}" for p in problems))
        sys.exit(1)
    print(f"reproduced: dvc.lock and the headline metrics equal those at {args.rev}")


if __name__ == "__main__":
    main()

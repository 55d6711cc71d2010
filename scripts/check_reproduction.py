"""Check that the pipeline just run reproduced the committed results bit for bit.

A fresh clone's ``dvc repro`` skips every stage whose outputs are all committed to git
(``cache: false``: ``track``, ``evaluate``, the ``track_variant@…`` stages,
``robustness_summary``, ``report``) once its inputs reproduce, so it never runs them. With
``--rerun-committed`` those stages are first executed again, so that every stage's outputs are
made on this machine: each stage's outputs are deleted and its command run, as ``dvc repro
--force`` would, ``--jobs`` stages at a time in the order of their deps (the ``track_variant@…``
stages depend on none of each other). ``dvc status`` then says whether every re-made output
has the hash ``dvc.lock`` records. The commands run outside DVC because DVC runs one stage at a
time and parses and rewrites the whole ``dvc.lock`` after each (about 5 s a stage here).

Then compares the workspace's ``dvc.lock`` with the committed one (``git show
HEAD:dvc.lock``: every stage's deps, params and outs, hashes included) and the
headline metrics of ``reports/metrics.json`` and ``reports/robustness.json``
with the committed ones; prints what differs and exits 1 if anything does.

    python scripts/check_reproduction.py [--rev HEAD] [--rerun-committed [--jobs 2]]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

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


@dataclass
class StageRun:
    """What re-executing one stage needs: its name, command, outputs and deps, and (from
    :func:`order_runs`) the other re-executed stages whose outputs it reads."""

    name: str
    cmd: str
    outs: list[str]
    deps: list[str]
    after: set[str] = field(default_factory=set)


def _inside(path: str, top: str) -> bool:
    return path == top or path.startswith(top.rstrip("/") + "/")


def order_runs(runs: list[StageRun]) -> list[StageRun]:
    """``runs`` with ``after`` filled: stage B comes after stage A when one of B's deps is, or
    is inside, or holds one of A's outputs."""
    for b in runs:
        b.after = {a.name for a in runs if a is not b
                   and any(_inside(d, o) or _inside(o, d) for d in b.deps for o in a.outs)}
    return runs


def execute_in_dep_order(runs: list[StageRun], jobs: int, run_one) -> list[str]:
    """Call ``run_one(run)`` for every run, at most ``jobs`` at once, each once the runs it
    comes ``after`` have finished; the names of those that failed (their dependants are not
    started)."""
    done: set[str] = set()
    failed: list[str] = []
    pending = list(runs)
    running: dict[Future, StageRun] = {}
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        while pending or running:
            for run in [r for r in pending if r.after <= done][: jobs - len(running)]:
                pending.remove(run)
                running[pool.submit(run_one, run)] = run
            if not running:  # what is left waits on a failed stage
                failed += [r.name for r in pending]
                break
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                run = running.pop(fut)
                (done.add if fut.result() else failed.append)(run.name)
    return failed


def _run_stage(run: StageRun) -> bool:
    for out in run.outs:  # as `dvc repro --force`: the stage makes its outputs anew
        path = Path(out)
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)
    start = time.monotonic()
    proc = subprocess.run(run.cmd, shell=True, capture_output=True, text=True)
    print(f"\n> {run.cmd}   ({time.monotonic() - start:.0f} s, exit {proc.returncode})\n"
          f"{proc.stdout}{proc.stderr}", end="", flush=True)
    return proc.returncode == 0


def rerun_committed_stages(jobs: int) -> list[str]:
    """Execute again the stages a fresh clone skips; what ``dvc status`` says of their outputs
    afterwards (nothing when every one has the hash ``dvc.lock`` records)."""
    from dvc.repo import Repo

    with Repo() as repo:
        pipeline = pipeline_stages(repo.index.stages)
        committed_names = set(committed_output_stages(pipeline))
        runs = order_runs([StageRun(s.addressing, s.cmd, [str(o.def_path) for o in s.outs],
                                    [str(d.def_path) for d in s.deps])
                           for s in pipeline if s.addressing in committed_names])
    names = [r.name for r in runs]
    print(f"re-executing the {len(names)} stages with committed outputs, {jobs} at a time: "
          f"{' '.join(names)}", flush=True)
    # The variant stages keep their wall times in a scratch file under .dvc/tmp for the
    # sweep's progress line; two at once would race on it, so it is set aside meanwhile.
    scratch, aside = Path(".dvc/tmp"), Path(".dvc/tmp.rerun-committed")
    if scratch.is_dir():
        scratch.rename(aside)
    try:
        failed = execute_in_dep_order(runs, jobs, _run_stage)
    finally:
        if aside.is_dir():
            shutil.rmtree(scratch, ignore_errors=True)
            aside.rename(scratch)
    if failed:
        return [f"stage {name} failed or did not run" for name in failed]
    status = subprocess.run(["dvc", "status", "--json", *names], capture_output=True, text=True)
    if status.returncode != 0:
        return [f"dvc status failed: {status.stderr.strip()[-500:]}"]
    changed = json.loads(status.stdout or "{}")
    return [f"{name}: {json.dumps(entry, sort_keys=True)}" for name, entries in sorted(changed.items())
            for entry in entries]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rev", default="HEAD")
    ap.add_argument("--rerun-committed", action="store_true",
                    help="first execute again the stages a fresh clone skips (their outputs are in git)")
    ap.add_argument("--jobs", type=int, default=2, help="stages re-executed at once (default 2)")
    args = ap.parse_args()
    problems = rerun_committed_stages(max(1, args.jobs)) if args.rerun_committed else []
    problems += lock_differences(yaml.safe_load(committed(args.rev, "dvc.lock")),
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

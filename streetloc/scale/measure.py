"""Wall time and peak memory of one stage's command: ``python -m streetloc.scale.measure OUT --
CMD ...`` runs CMD and writes its measurements to OUT (JSON), then exits with CMD's status.

Measurements change from run to run, so OUT is never a stage output: ``scale/dvc.yaml`` runs
each city's stage through this wrapper and the files under ``scale/measured/`` are kept in git
beside the results, not in ``dvc.lock``. The wrapper changes nothing the command computes.

* ``wall_s``: the command's process, start to exit (its imports included);
* ``peak_rss_mib``: the peak RSS of the largest single process, the command's own or one of its
  workers (``getrusage(RUSAGE_CHILDREN).ru_maxrss`` once it has exited: the maximum over every
  process reaped below the wrapper): the peak memory per worker;
* ``tree_rss_mib``: the largest summed RSS of the whole process tree, sampled by psutil every
  0.2 s (the machine's memory the stage needed at once).
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil

from streetloc.core.io import atomic_write_text

SAMPLE_S = 0.2


def _sample_tree_rss(pid: int, stop: threading.Event, peak: list[float]) -> None:
    """Keep ``peak[0]``: the largest summed RSS (MiB) of ``pid`` and its descendants."""
    try:
        root = psutil.Process(pid)
    except psutil.Error:
        return
    while not stop.is_set():
        total = 0
        try:
            procs = [root, *root.children(recursive=True)]
        except psutil.Error:
            break
        for proc in procs:
            try:
                total += proc.memory_info().rss
            except psutil.Error:
                pass
        peak[0] = max(peak[0], total / 2**20)
        stop.wait(SAMPLE_S)


def measure_command(cmd: list[str]) -> tuple[int, dict]:
    """Run ``cmd`` (inheriting stdin/out/err); (its exit status, its measurements)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)
    peak, stop = [0.0], threading.Event()
    sampler = threading.Thread(target=_sample_tree_rss, args=(proc.pid, stop, peak), daemon=True)
    sampler.start()
    rc = proc.wait()
    wall = time.perf_counter() - t0
    stop.set()
    sampler.join()
    # RUSAGE_CHILDREN: the largest ru_maxrss among the processes this one and its waited-for
    # descendants reaped; the command is the only child, so its own peak is in it too.
    children_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return rc, {"command": " ".join(cmd), "exit_status": rc, "wall_s": round(wall, 2),
                "peak_rss_mib": round(children_kib / 1024.0, 1), "tree_rss_mib": round(peak[0], 1)}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 3 or argv[1] != "--":
        print("usage: python -m streetloc.scale.measure OUT.json -- CMD [ARG ...]", file=sys.stderr)
        return 2
    out, cmd = Path(argv[0]), argv[2:]
    rc, measured = measure_command(cmd)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, json.dumps(measured, indent=2) + "\n")
    return rc


if __name__ == "__main__":
    raise SystemExit(main())

"""The README's headline results table, generated from ``reports/metrics.json``.

    python scripts/readme_results.py                    # print the markdown table
    python scripts/readme_results.py --check README.md  # exit 1 if the README's block differs
    python scripts/readme_results.py --write README.md  # rewrite the README's block

The README holds the table between the lines ``<!-- results:begin -->`` and
``<!-- results:end -->``; ``tests/test_readme.py`` checks that it equals what this script
prints for the committed metrics. Only the standard library: it runs without the venv.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
METRICS = ROOT / "reports" / "metrics.json"
BEGIN = "<!-- results:begin -->"
END = "<!-- results:end -->"

# The headline modes, in the order the README lists them, with what each matches.
MODES = (
    ("paper", "LiDAR map, IHS-fusion queries (the paper's method)"),
    ("lidar", "LiDAR map, LiDAR queries"),
    ("lidar_icp", "`lidar` refined by point-to-plane ICP"),
    ("lidar_retrieval", "LiDAR map, LiDAR queries, descriptor trained for retrieval"),
    ("lidar_retrieval_icp", "`lidar_retrieval` refined by point-to-plane ICP"),
    ("lidar_retrieval_rerank", "`lidar_retrieval`'s first 5 places re-ranked by ICP fitness"),
    ("lidar_union_rerank", "the first 5 places of `lidar_retrieval` and of `lidar`, re-ranked by ICP"),
    ("rgbd", "IHS fusion against IHS fusion"),
    ("depth25d", "camera only: depth at the LiDAR's beams against the LiDAR map"),
    ("depth25d_icp", "`depth25d` refined by ICP of the depth cloud"),
    ("depth25d_rerank", "camera only: `depth25d`'s first 5 places re-ranked by the depth cloud's ICP"),
    ("scancontext", "Scan Context baseline"),
    ("oracle", "nearest map frame to the truth (retrieval floor)"),
)
HEADER = ("mode", "matches", "street accuracy", "Recall@1 5 m", "MED", "tracked: street accuracy",
          "tracked: MED")


def _accuracy(value: float) -> str:
    return f"{value:.3f}"


def _metres(value: float) -> str:
    return f"{value:.3f} m" if value < 1.0 else f"{value:.2f} m"


def table(metrics: dict) -> str:
    """The markdown table: one frame at a time (``drives``) and filtered over the drive
    (``drives_tracked``); a mode the ``track`` stage does not filter shows ``–``."""
    single = metrics["drives"]
    tracked = metrics.get("drives_tracked", {})
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    for mode, what in MODES:
        if mode not in single:
            continue
        m = single[mode]
        row = [f"`{mode}`", what, _accuracy(m["street_accuracy"]), _accuracy(m["recall1_5m"]),
               _metres(m["med_m"])]
        t = tracked.get(mode)
        row += [_accuracy(t["street_accuracy"]), _metres(t["med_m"])] if t else ["–", "–"]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def read_block(text: str) -> str | None:
    """What lies between the markers (stripped of surrounding blank lines), or None."""
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        return None
    return text[start + len(BEGIN):end].strip("\n")


def write_block(text: str, block: str) -> str:
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"no {BEGIN} ... {END} block")
    return text[:start + len(BEGIN)] + "\n" + block + "\n" + text[end:]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--metrics", type=Path, default=METRICS, help="default: reports/metrics.json")
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--check", type=Path, metavar="README", help="exit 1 if its block differs")
    group.add_argument("--write", type=Path, metavar="README", help="rewrite its block")
    args = ap.parse_args(argv)
    block = table(json.loads(args.metrics.read_text()))
    if args.check:
        current = read_block(args.check.read_text())
        if current is None:
            print(f"{args.check}: no {BEGIN} ... {END} block", file=sys.stderr)
            return 1
        if current != block:
            print(f"{args.check}: the results block differs from {args.metrics}; "
                  f"run python scripts/readme_results.py --write {args.check}", file=sys.stderr)
            return 1
        return 0
    if args.write:
        try:
            args.write.write_text(write_block(args.write.read_text(), block))
        except ValueError as exc:
            print(f"{args.write}: {exc}", file=sys.stderr)
            return 1
        return 0
    print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())

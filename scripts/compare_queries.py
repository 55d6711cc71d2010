"""Is a change in a mode's street accuracy more than chance? Two per-query tables of the same
queries (``reports/queries/<protocol>_<mode>.csv``, e.g. before and after a change), compared
query by query: each table's street accuracy, the queries only one of them gets right,
McNemar's exact test on those (the two-sided binomial test of the discordant pairs), and a
95 % block-bootstrap interval of the difference (blocks of consecutive queries, since
neighbouring frames of a drive are not independent).

A table is a path, or ``REV:path`` for the file as committed at a git revision:

    python scripts/compare_queries.py c57025f:reports/queries/drives_pixels.csv \\
        reports/queries/drives_pixels.csv [--block 20] [--draws 10000]
"""

from __future__ import annotations

import argparse
import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import binomtest


def read_table(spec: str) -> pd.DataFrame:
    if ":" in spec and not Path(spec).exists():
        text = subprocess.run(["git", "show", spec], check=True, capture_output=True, text=True).stdout
        return pd.read_csv(io.StringIO(text))
    return pd.read_csv(spec)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--block", type=int, default=20, help="queries per bootstrap block")
    ap.add_argument("--draws", type=int, default=10000)
    args = ap.parse_args()
    a, b = read_table(args.before), read_table(args.after)
    if len(a) != len(b) or not (a["query_frame"].to_numpy() == b["query_frame"].to_numpy()).all():
        print("the two tables do not hold the same queries in the same order", file=sys.stderr)
        return 2
    moved = np.hypot(a["true_x"] - b["true_x"], a["true_y"] - b["true_y"]).max()
    right_a = (a["pred_street"] == a["true_street"]).to_numpy()
    right_b = (b["pred_street"] == b["true_street"]).to_numpy()
    only_a, only_b = int((right_a & ~right_b).sum()), int((~right_a & right_b).sum())
    p = binomtest(min(only_a, only_b), only_a + only_b).pvalue if only_a + only_b else 1.0
    diff = right_b.astype(float) - right_a.astype(float)
    blocks = [diff[i:i + args.block] for i in range(0, len(diff), args.block)]
    rng = np.random.default_rng(0)
    boot = [np.concatenate([blocks[j] for j in rng.integers(0, len(blocks), len(blocks))]).mean()
            for _ in range(args.draws)]
    low, high = np.percentile(boot, [2.5, 97.5])
    print(f"queries: {len(a)} (true positions moved at most {moved:.3f} m between the tables)")
    print(f"street accuracy: before {right_a.mean():.3f}, after {right_b.mean():.3f}, "
          f"difference {diff.mean():+.3f} (95 % block bootstrap [{low:+.3f}, {high:+.3f}])")
    print(f"right only before: {only_a}, right only after: {only_b}; McNemar exact p = {p:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

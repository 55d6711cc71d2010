"""scripts/compare_queries.py: the paired comparison of two per-query tables."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "compare_queries.py"


def _table(path: Path, right: np.ndarray) -> Path:
    n = len(right)
    pd.DataFrame({"query_frame": np.arange(n), "true_street": np.ones(n, int),
                  "pred_street": np.where(right, 1, 2), "true_x": np.zeros(n), "true_y": np.arange(n) * 0.5}
                 ).to_csv(path, index=False)
    return path


def _run(*args: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True)


def test_a_few_swapped_queries_are_chance_and_many_are_not(tmp_path: Path):
    rng = np.random.default_rng(0)
    before = rng.random(400) < 0.4
    few = before.copy()
    few[np.flatnonzero(before)[:3]] = False  # three queries lost
    out = _run(_table(tmp_path / "a.csv", before), _table(tmp_path / "b.csv", few))
    assert out.returncode == 0, out.stderr
    assert "right only before: 3, right only after: 0; McNemar exact p = 0.25" in out.stdout
    many = before.copy()
    many[np.flatnonzero(before)[:60]] = False
    out = _run(tmp_path / "a.csv", _table(tmp_path / "c.csv", many))
    assert "McNemar exact p = 0.00" in out.stdout and "difference -0.150" in out.stdout


def test_tables_of_other_queries_are_refused(tmp_path: Path):
    out = _run(_table(tmp_path / "a.csv", np.ones(10, bool)), _table(tmp_path / "b.csv", np.ones(11, bool)))
    assert out.returncode == 2 and "same queries" in out.stderr

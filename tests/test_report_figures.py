"""The report's per-street tables and the evaluation figures' layout, on small synthetic tables:
one row per mode and one column per street, grids that keep panels readable, one heatmap cell
per mode × variant, and byte-identical PNGs from the same data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from streetloc.config.params import WorldParams
from streetloc.evaluation.plots import (
    confusion_figure,
    grid_shape,
    robustness_figure,
    robustness_heatmaps,
    trajectory_map_figure,
)
from streetloc.pipeline.report import per_street_tables
from streetloc.sim.world import CityLayout, street_grid

NAMES = {1: "Cedar Avenue", 2: "Harbour Street", 3: "Mill Road", 4: "Station Street"}


def _per_street(modes: list[str], streets: list[int]) -> pd.DataFrame:
    rows = []
    for protocol in ("drives", "random70"):
        for k, mode in enumerate(modes):
            for s in streets:
                rows.append({"protocol": protocol, "mode": mode, "street": s, "street_name": NAMES[s],
                             "n_queries": 10, "street_accuracy": 0.1 * k + 0.01 * s,
                             "paper_mse": 0.0, "med_m": 10.0 * k + s})
    return pd.DataFrame(rows)


def _table_lines(block: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in block.splitlines()]


def test_per_street_tables_have_a_row_per_mode_and_a_column_per_named_street():
    modes = ["paper", "lidar", "oracle"]  # not alphabetical: the stage's order is kept
    blocks = per_street_tables(_per_street(modes, [3, 1, 2]))
    assert blocks[0] == "Street accuracy:" and blocks[2] == "Mean error (MED, m):"
    for block in (blocks[1], blocks[3]):
        lines = _table_lines(block)
        assert lines[0] == ["mode", "1 Cedar Avenue", "2 Harbour Street", "3 Mill Road"]
        assert [row[0] for row in lines[2:]] == modes  # drives rows only, one per mode
    acc, med = _table_lines(blocks[1]), _table_lines(blocks[3])
    assert acc[3][1:] == ["0.110", "0.120", "0.130"]  # lidar (k = 1) on streets 1, 2, 3
    assert med[4][1:] == ["21.00", "22.00", "23.00"]  # oracle (k = 2), metres to 2 decimals


@pytest.mark.parametrize(("n", "shape"), [(1, (1, 1)), (4, (1, 4)), (5, (2, 3)), (10, (3, 4)), (13, (4, 4))])
def test_grid_shape_caps_the_columns_and_fills_the_rows(n, shape):
    rows, cols = grid_shape(n)
    assert (rows, cols) == shape
    assert rows * cols >= n > (rows - 1) * cols


def _queries(n_modes: int, n: int = 40) -> dict[str, pd.DataFrame]:
    rng = np.random.default_rng(0)
    tables = {}
    for k in range(n_modes):
        true = np.repeat([1, 2, 3, 4], n // 4)
        pred = np.where(rng.random(n) < 0.8, true, rng.integers(1, 5, n))
        x, y = rng.uniform(0, 100, n), rng.uniform(0, 100, n)
        tables[f"mode{k}"] = pd.DataFrame({"true_street": true, "pred_street": pred, "true_x": x,
                                           "true_y": y, "pred_x": x + 1, "pred_y": y,
                                           "error_m": rng.uniform(0, 30, n)})
    return tables


def _readable(path, n_panels: int) -> tuple[int, int]:
    width, height = Image.open(path).size
    rows, cols = grid_shape(n_panels)
    assert 0.5 <= width / height <= 3.0, (width, height)  # a grid, not a strip
    assert width <= 2000  # fits a screen at 100 % zoom
    assert width / cols >= 300 and height / rows >= 300  # each panel large enough to read
    return width, height


def test_confusion_and_trajectory_figures_are_grids_of_readable_panels(tmp_path):
    tables = _queries(10)
    confusion_figure(tables, tmp_path / "confusion.png", NAMES)
    _readable(tmp_path / "confusion.png", 10)
    city = CityLayout(100.0, street_grid(WorldParams()), [])
    trajectory_map_figure(city, tables, tmp_path / "trajectories.png")
    _readable(tmp_path / "trajectories.png", 10)


def _sweep(modes: list[str], variants: list[str]) -> dict:
    return {v: {m: {"street_accuracy": 0.25 + 0.75 * (i + j) / (len(modes) + len(variants)),
                    "med_m": 0.05 * (1 + i) * (1 + j)}
                for i, m in enumerate(modes)} for j, v in enumerate(variants)}


def test_robustness_heatmaps_have_one_written_cell_per_mode_and_variant():
    modes = ["lidar", "rgbd", "lidar@tracked"]
    variants = ["rain", "clear", "fog", "blackout"]  # clear moves to the first column
    fig = robustness_heatmaps(_sweep(modes, variants))
    heatmaps = [ax for ax in fig.axes if ax.images]
    assert len(heatmaps) == 2  # street accuracy and MED
    for ax in heatmaps:
        assert ax.images[0].get_array().shape == (len(modes), len(variants))
        assert len(ax.texts) == len(modes) * len(variants)
        assert [t.get_text() for t in ax.get_xticklabels()] == ["clear", "rain", "fog", "blackout"]
        assert [t.get_text() for t in ax.get_yticklabels()] == modes
    acc, med = heatmaps
    cell = {(round(t.get_position()[1]), round(t.get_position()[0])): t.get_text() for t in acc.texts}
    assert cell[(1, 0)] == f"{0.25 + 0.75 * (1 + 1) / 7:.3f}"  # rgbd on clear (variant index 1)
    cell = {(round(t.get_position()[1]), round(t.get_position()[0])): t.get_text() for t in med.texts}
    assert cell[(2, 3)] == f"{0.05 * 3 * 4:.2f}"  # lidar@tracked on blackout


def test_robustness_figure_is_byte_identical_from_the_same_data(tmp_path):
    data = _sweep(["lidar", "pixels", "oracle"], ["clear", "fog", "noise_2cm"])
    robustness_figure(data, tmp_path / "a.png")
    robustness_figure(data, tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    width, height = Image.open(tmp_path / "a.png").size
    assert 0.4 <= width / height <= 2.5

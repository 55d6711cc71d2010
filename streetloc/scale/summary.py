"""The study's table and plot (stage ``summary`` of ``scale/dvc.yaml``): every city's row, the
cities in order of size, as ``scale.json``, a Markdown report and a figure of each mode's
street accuracy, Recall@1 within 5 m and mean error against the city's area."""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib.pyplot as plt

from streetloc.core.figures import save_figure
from streetloc.core.io import InputError, atomic_write_text, to_json

PLOTTED = ("street_accuracy", "recall1_5m", "med_m")
TABLE_KEYS = ("street_accuracy", "recall1_5m", "recall1_10m", "med_m")


def read_cities(cities_dir: Path) -> list[dict]:
    """The cities' rows (``collect@<city>``'s files), smallest city first."""
    rows = []
    for path in sorted(cities_dir.glob("*.json")):
        try:
            rows.append(json.loads(path.read_text()))
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: missing or corrupt city figures ({exc})") from None
    if not rows:
        raise InputError(f"{cities_dir}: no city figures (*.json)")
    return sorted(rows, key=lambda r: (r["area_km2"], r["streets"], r["city"]))


def study_document(rows: list[dict]) -> dict:
    """``scale.json``: the cities, and per mode its figures city by city (``dvc metrics``)."""
    modes = {"single_frame": {}, "tracked": {}}
    for r in rows:
        for section in modes:
            for mode, figures in r[section].items():
                modes[section].setdefault(mode, {})[r["city"]] = figures
    return {"protocol": "drives", "cities": rows, **modes}


def _cell(v: float | None, key: str) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return f"{v:.2f} m" if key.endswith("_m") else f"{v:.3f}"


def study_markdown(rows: list[dict]) -> str:
    """The report: the cities, then one table per figure with a column per city."""
    names = [r["city"] for r in rows]
    lines = ["# City-size study", "",
             "The pipeline's own stages (`scale/dvc.yaml`) in each city; the `drives` protocol: the map "
             "drive is the database, the separate query drive the queries. Wall times and memory per "
             "stage: `scale/measured/` (measurements, not stage outputs).", "",
             "| city | streets | grid | area | frames every | map frames | query frames | collisions |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['city']} | {r['streets']} | {r['grid']} | {r['area_km2']:g} km² | {r['spacing_m']:g} m "
              f"| {r['map_frames']} | {r['query_frames']} | {r['collisions']} |" for r in rows]
    for section, title, keys in (("single_frame", "One frame at a time", TABLE_KEYS),
                                 ("tracked", "Tracked along the drive", (*TABLE_KEYS, "first_fix_m"))):
        modes = list(dict.fromkeys(m for r in rows for m in r[section]))
        for key in keys:
            lines += ["", f"## {title}: `{key}`", "", "| mode | " + " | ".join(names) + " |",
                      "|---|" + "---|" * len(names)]
            for mode in modes:
                cells = [_cell(r[section].get(mode, {}).get(key), key) for r in rows]
                lines.append(f"| `{mode}` | " + " | ".join(cells) + " |")
    lines += ["", "## Database views per mode", "", "| mode | " + " | ".join(names) + " |",
              "|---|" + "---|" * len(names)]
    for mode in dict.fromkeys(m for r in rows for m in r["database_rows"]):
        cells = [str(r["database_rows"].get(mode, "—")) for r in rows]
        lines.append(f"| `{mode}` | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_study(rows: list[dict], path: Path) -> None:
    """One panel per figure; single frames solid, tracked dashed, one colour per mode."""
    area = [r["area_km2"] for r in rows]
    modes = list(dict.fromkeys(m for r in rows for sec in ("single_frame", "tracked") for m in r[sec]))
    colours = {m: plt.get_cmap("tab20")(i % 20) for i, m in enumerate(modes)}
    fig, axes = plt.subplots(1, len(PLOTTED), figsize=(5 * len(PLOTTED) + 3, 4.2), layout="constrained")
    for ax, key in zip(axes, PLOTTED):
        for section, style in (("single_frame", "-"), ("tracked", "--")):
            for mode in dict.fromkeys(m for r in rows for m in r[section]):
                ys = [r[section].get(mode, {}).get(key, math.nan) for r in rows]
                ax.plot(area, ys, style, marker="o", color=colours[mode],
                        label=mode if section == "single_frame" else f"{mode} (tracked)")
        if len(set(area)) > 1:
            ax.set_xscale("log")
        ax.set_xticks(area, [f"{r['streets']} streets\n{r['area_km2']:g} km²" for r in rows])
        ax.minorticks_off()
        ax.set_xlabel("city area")
        ax.set_ylabel(key)
        ax.set_title(f"{key} against city size")
        ax.grid(alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right center", fontsize=7)
    save_figure(fig, path)


def run_summary_stage(cities_dir: Path, json_path: Path, markdown_path: Path, plot_path: Path) -> None:
    """Stage ``summary``: ``scale.json``, the report and the plot from every city's row."""
    rows = read_cities(cities_dir)
    atomic_write_text(json_path, to_json(study_document(rows)))
    atomic_write_text(markdown_path, study_markdown(rows))
    tmp = plot_path.with_name(f".tmp-{plot_path.name}")
    plot_study(rows, tmp)
    tmp.replace(plot_path)

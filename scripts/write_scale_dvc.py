"""Write ``scale/dvc.yaml``, the city-size study's pipeline, from the pipeline's ``dvc.yaml``.

Each city (``scale/params.yaml``'s ``cities``) runs the pipeline's own stages, up to
``evaluate``, in ``scale/cities/<city>/`` with the params ``configure@<city>`` wrote there: the
same commands, code deps, params keys and outputs as ``dvc.yaml`` lists (the paths of the
code from the city's directory), each run through ``streetloc.scale.measure`` so that its wall
time and peak memory land in ``scale/measured/<city>/<stage>.json``. The robustness sweep and
the report are not part of the study. The outputs are DVC-cached, but for the metrics files,
which are small and committed as in the pipeline; ``collect@<city>`` and ``summary`` then
gather every city's figures under ``scale/results/`` (committed).

    python scripts/write_scale_dvc.py          # rewrite scale/dvc.yaml
    python scripts/write_scale_dvc.py --check  # exit 1 if scale/dvc.yaml is not what it would write

tests/test_scale.py checks that the committed file is this script's output, so a change to a
stage of ``dvc.yaml`` reaches the study with it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from scripts.stage_closure import ROOT, imported_closure  # noqa: E402

PIPELINE_STAGES = ("simulate", "images", "train", "train_retrieval", "localize", "vote", "track", "evaluate")
UP = "../../../"  # from scale/cities/<city>/ to the repository root
CACHE_FALSE = ("reports/metrics.json", "reports/simulate_metrics.json", "reports/headline.json")
HEADER = ("# The city-size study (docs/scale_and_memory.md): written by scripts/write_scale_dvc.py from\n"
          "# ../dvc.yaml and checked by tests/test_scale.py; edit those, not this file.\n"
          "# Run it from the repository root: dvc repro scale/dvc.yaml\n")


def _code_deps(script: str, prefix: str) -> list[str]:
    return [prefix + script, *(prefix + m for m in sorted(imported_closure(script)))]


def _out(entry, keep_uncached: tuple[str, ...]) -> object:
    path = entry if isinstance(entry, str) else next(iter(entry))
    return {path: {"cache": False}} if path in keep_uncached else path


def city_stage(name: str, body: dict) -> dict:
    """The pipeline stage ``name`` run in a city's directory."""
    script = f"stages/{name}.py"
    if body["cmd"] != f"python {script}":
        raise SystemExit(f"dvc.yaml: stage {name}: expected the command 'python {script}'")
    data_deps = [d for d in body["deps"]
                 if isinstance(d, str) and not d.startswith(("stages/", "streetloc/", "${"))]
    do = {"wdir": "cities/${key}",
          "cmd": (f"python -m streetloc.scale.measure ../../measured/${{key}}/{name}.json -- "
                  f"python {UP}{script}"),
          "deps": [*data_deps, *_code_deps(script, UP)],
          "params": list(body.get("params", []))}
    for kind in ("outs", "metrics"):
        if kind in body:
            do[kind] = [_out(o, CACHE_FALSE) for o in body[kind]]
    return {"foreach": "${cities}", "do": do}


def scale_pipeline(pipeline: dict) -> dict:
    stages: dict = {
        "configure": {"foreach": "${cities}", "do": {
            "cmd": "python ../stages/scale_configure.py ${key}",
            "deps": ["${base}", *_code_deps("stages/scale_configure.py", "../")],
            "params": ["base", "spacing_m", "memory", "cities.${key}"],
            "outs": [{"cities/${key}/params.yaml": {"cache": False}}]}},
    }
    for name in PIPELINE_STAGES:
        stages[name] = city_stage(name, pipeline["stages"][name])
    stages["collect"] = {"foreach": "${cities}", "do": {
        "cmd": "python ../stages/scale_collect.py ${key}",
        "deps": ["cities/${key}/params.yaml", "cities/${key}/reports/metrics.json",
                 "cities/${key}/reports/simulate_metrics.json", "cities/${key}/data/images/map/index.csv",
                 *_code_deps("stages/scale_collect.py", "../")],
        "params": ["cities.${key}"],
        "outs": [{"results/cities/${key}.json": {"cache": False}}]}}
    stages["summary"] = {
        "cmd": "python ../stages/scale_summary.py",
        "deps": ["results/cities", *_code_deps("stages/scale_summary.py", "../")],
        "outs": [{"results/scale.md": {"cache": False}}],
        "metrics": [{"results/scale.json": {"cache": False}}],
        "plots": [{"results/scale.png": {"cache": False}}]}
    return {"stages": stages}


def scale_dvc_text() -> str:
    pipeline = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    return HEADER + yaml.safe_dump(scale_pipeline(pipeline), sort_keys=False, width=120)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="exit 1 if scale/dvc.yaml differs")
    args = ap.parse_args()
    path = ROOT / "scale" / "dvc.yaml"
    text = scale_dvc_text()
    if args.check:
        same = path.is_file() and path.read_text() == text
        verdict = "up to date" if same else "differs: run python scripts/write_scale_dvc.py"
        print(f"{path.relative_to(ROOT)}: {verdict}")
        return 0 if same else 1
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

import importlib.util
import sys

from tests.conftest import ROOT

spec = importlib.util.spec_from_file_location("check_reproduction",
                                              ROOT / "scripts" / "check_reproduction.py")
check = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = check  # its dataclasses look their module up there
spec.loader.exec_module(check)


def _lock(md5: str) -> dict:
    return {"stages": {"train": {"deps": [{"path": "data/images", "md5": "a"}],
                                 "outs": [{"path": "models", "md5": md5}],
                                 "params": {"train": {"epochs": 4}}}}}


def test_identical_locks_and_metrics_pass():
    assert check.lock_differences(_lock("x"), _lock("x")) == []
    m = {"drives": {"lidar": {"street_accuracy": 1.0, "med_m": 1.1, "recall1_5m": 1.0}}}
    assert check.metric_differences("metrics.json", m, m) == []


def test_a_changed_output_hash_or_headline_metric_is_reported():
    diff = check.lock_differences(_lock("x"), _lock("y"))
    assert diff == ["dvc.lock: train out models: x -> y"]
    old = {"drives": {"lidar": {"street_accuracy": 1.0, "med_m": 1.1, "recall1_5m": 1.0}}}
    new = {"drives": {"lidar": {"street_accuracy": 0.99, "med_m": 1.1, "recall1_5m": 1.0}}}
    assert check.metric_differences("metrics.json", old, new) == [
        "metrics.json: drives.lidar.street_accuracy: committed 1.0, reproduced 0.99"]


def test_the_stages_a_fresh_clone_skips_are_those_with_committed_outputs_only():
    from types import SimpleNamespace as S

    def stage(name: str, *cached: bool, cmd: str = "python x.py"):
        return S(addressing=name, cmd=cmd, outs=[S(use_cache=c) for c in cached])

    stages = [stage("simulate", True, False), stage("track", False, False), stage("data.dvc", True, cmd=""),
              stage("localize_variant@fog", False), stage("report", False), stage("nothing_out")]
    assert check.committed_output_stages(stages) == ["track", "localize_variant@fog", "report"]


def test_the_committed_pipeline_has_its_skipped_stages_named():
    from dvc.repo import Repo

    with Repo(str(ROOT)) as repo:
        names = check.committed_output_stages(check.pipeline_stages(repo.index.stages, str(ROOT)))
        study = [s.addressing for s in repo.index.stages if s not in check.pipeline_stages(repo.index.stages,
                                                                                          str(ROOT))]
    assert {"track", "evaluate", "robustness_summary", "report"} <= set(names)
    assert not {"simulate", "images", "train", "localize"} & set(names)
    # The city-size study (scale/dvc.yaml) is not re-run: its cities' inputs are DVC-cached.
    assert study and all(name.startswith("scale/dvc.yaml:") for name in study)
    assert not any(name.startswith("scale/") for name in names)


def test_re_executed_stages_wait_for_the_stages_whose_outputs_they_read():
    runs = check.order_runs([
        check.StageRun("track", "t", ["reports/tracked", "reports/trajectories"], ["data/matches"]),
        check.StageRun("evaluate", "e", ["reports/metrics.json"], ["reports/tracked", "data/matches"]),
        check.StageRun("track_variant@fog", "f", ["reports/robustness_tracked/fog.json"],
                       ["reports/tracked/lidar.csv"]),
        check.StageRun("summary", "s", ["reports/robustness.json"], ["reports/robustness_tracked"]),
    ])
    assert [sorted(r.after) for r in runs] == [[], ["track"], ["track"], ["track_variant@fog"]]
    started: list[str] = []

    def run_one(run):
        assert run.after <= set(started), f"{run.name} started before {run.after - set(started)}"
        started.append(run.name)
        return run.name != "evaluate"

    failed = check.execute_in_dep_order(runs, 2, run_one)
    assert failed == ["evaluate"] and set(started) == {"track", "evaluate", "track_variant@fog", "summary"}


def test_a_failed_stage_keeps_its_dependants_from_starting():
    runs = check.order_runs([check.StageRun("a", "a", ["x"], []), check.StageRun("b", "b", ["y"], ["x"]),
                             check.StageRun("c", "c", ["z"], ["y"])])
    started: list[str] = []
    failed = check.execute_in_dep_order(runs, 2, lambda run: started.append(run.name) or False)
    assert started == ["a"] and failed == ["a", "b", "c"]

"""The ``record_variant@<variant>`` stages: one robustness variant's query drive recorded, and
everything that depends on the recording alone.

Variant names (``robustness.variants``) and what each changes: :mod:`streetloc.config.variants`.
A condition (rain, fog, dusk, night, a fog MOR or a rain rate) re-records the query drive under
it (same route, seed and everything else); a sensor fault faults the clear query recording's
frames (a fault acts on what a sensor delivers, never on the controller, so driving again
would give the same trajectory: :mod:`streetloc.sensor_models.faults`). The images the changed
sensors feed are made from it, and its modes file says which modes must localize it again
(:mod:`streetloc.core.variant_files`). Nothing here depends on the models, the map's indexes or
the ``localize`` / ``track`` params, so an experiment on those re-records nothing.

Streets are simulated and frames imaged ``sim.workers`` / ``images.workers`` at a time through
the executor, with the same bytes whatever the counts.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from streetloc.config.params import Params
from streetloc.config.variants import variant_overrides
from streetloc.core.executor import Executor, open_executor
from streetloc.core.io import InputError, atomic_dir
from streetloc.core.stage_times import log_variant_done
from streetloc.core.variant_files import VariantRecording
from streetloc.imaging.frames import make_drive_images
from streetloc.place.modes import MODES, SWEPT_MODES, query_sensor
from streetloc.sensor_models.faults import SENSOR_FILES, fault_recording, same_recording_of, same_trajectory
from streetloc.sim.recording import simulate


def run_record_variant_stage(params: Params, name: str, raw_dir: Path, out_dir: Path,
                             modes_file: Path) -> None:
    """``out_dir`` (``data/robustness/<name>``, replaced atomically as a whole): the variant's
    recording of the query drive and its images; ``modes_file``: which modes must run on it."""
    start = time.perf_counter()
    overrides = variant_overrides(name)
    query = params.drives.query.model_copy(update=overrides)
    variant = params.model_copy(update={"drives": params.drives.model_copy(update={"query": query})})
    clear_raw = raw_dir / "query"
    with open_executor(params.executor) as ex:
        if not (clear_raw / "poses.csv").is_file():
            raise InputError(f"{clear_raw / 'poses.csv'}: missing (run the simulate stage first)")
        _record(variant, overrides, clear_raw, out_dir, modes_file, ex)
    log_variant_done("record_variant", name, time.perf_counter() - start, params.robustness.variants)


def _record(variant: Params, overrides: dict, clear_raw: Path, out_dir: Path, modes_file: Path,
            ex: Executor) -> None:
    query = variant.drives.query
    with atomic_dir(out_dir) as tmp:
        ex.check_shared(tmp)
        recording = VariantRecording(tmp, modes_file)
        if "condition" in overrides:
            simulate(variant.simulation, tmp / "raw", drives=("query",), executor=ex)
            unchanged = {s for s in SENSOR_FILES if same_recording_of(recording.raw, clear_raw, s)}
            for sensor in sorted(unchanged):  # the clear drive's frames, byte for byte: not kept twice
                for sub, _ in SENSOR_FILES[sensor]:
                    shutil.rmtree(recording.raw / sub)
            same_poses = same_trajectory(recording.raw, clear_raw)
        else:
            changed = fault_recording(clear_raw, recording.raw, query, variant.lidar.min_range_m)
            unchanged, same_poses = set(SENSOR_FILES) - set(changed), True
        if same_poses:
            unchanged.add("poses")
        rerun = [m for m in SWEPT_MODES if query_sensor(m) not in unchanged]
        kinds = tuple(dict.fromkeys(MODES[m].query for m in rerun if MODES[m].query))
        make_drive_images(recording.raw, recording.images, variant.images, kinds, ex)
        recording.write_modes(rerun, [m for m in SWEPT_MODES if m not in rerun], sorted(unchanged))

"""Stage ``track``: every distance mode's matches filtered over the query drive (a Bayes filter
on the wheel odometry), the ICP modes refined from the tracked estimates, and the trajectories."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.track import run_track_stage
from streetloc.tracking.bayes_filter import TrackSpec


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_track_stage(TrackSpec(**params.track.model_dump()), Path("data/raw"), Path("data/images"),
                        Path("reports/queries"), Path("data/neighbours"), Path("data/features"),
                        Path("reports/tracked"), Path("reports/trajectories"), params.data.sensors)


if __name__ == "__main__":
    main()

"""Stage ``images``: PCA 2.5D LiDAR images, IHS RGB-D fusion and depth-to-2.5D per frame."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.images import run_images_stage


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_images_stage(params.images, Path("data/raw"), Path("data/images"), Path("reports/images"),
                         params.executor, params.data.sensors)


if __name__ == "__main__":
    main()

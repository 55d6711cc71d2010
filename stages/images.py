"""Stage ``images``: PCA 2.5D LiDAR images, IHS RGB-D fusion and depth-to-2.5D per frame."""

import sys
from pathlib import Path

from streetloc.images import run_images_stage
from streetloc.io import InputError
from streetloc.logs import setup_logging
from streetloc.params import load_params_or_exit


def main() -> None:
    params = load_params_or_exit("params.yaml")
    setup_logging()
    try:
        run_images_stage(params.images, Path("data/raw"), Path("data/images"), Path("reports/images"))
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()

"""Stage ``localize``: CNN features, the K-NN search and ICP for every mode and protocol."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.localize import run_localize_stage


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_localize_stage(params.localize, params.train, Path("data/raw"), Path("data/images"),
                           Path("models"), Path("data/matches"), Path("data/features"),
                           Path("data/neighbours"), params.data.sensors)


if __name__ == "__main__":
    main()

"""Stage ``train``: the Table I CNNs, one per image source and protocol."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.train import run_train_stage


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_train_stage(params.train, Path("data/images"), Path("models"), Path("reports/train"),
                        params.executor, params.data.sensors)


if __name__ == "__main__":
    main()

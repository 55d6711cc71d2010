"""Stage ``train_retrieval``: the place descriptors trained for retrieval, one per protocol."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.train_retrieval import run_train_retrieval_stage


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_train_retrieval_stage(params.retrieval, params.train, Path("data/images"), Path("models"),
                                  Path("reports/train_retrieval"))


if __name__ == "__main__":
    main()

"""Stage ``vote``: the K-NN vote (eq. 8) over the localize stage's matches → per-query tables."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.vote import run_vote_stage


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_vote_stage(params.localize.k, Path("data/matches"), Path("reports/queries"))


if __name__ == "__main__":
    main()

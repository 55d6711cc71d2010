"""Stage ``train``: the Table I CNNs, one per image source and protocol."""

import sys
from pathlib import Path

from streetloc.io import InputError
from streetloc.logs import setup_logging
from streetloc.params import load_params_or_exit
from streetloc.train import run_train_stage


def main() -> None:
    params = load_params_or_exit("params.yaml")
    setup_logging()
    try:
        run_train_stage(params.train, Path("data/images"), Path("models"), Path("reports/train"))
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()

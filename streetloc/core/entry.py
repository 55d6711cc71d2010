"""What every stage script does on start and on a bad input (stages/*.py)."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path

from streetloc.config.params import Params, ParamsError, load_params_or_exit
from streetloc.core.io import InputError
from streetloc.core.logs import setup_logging


def start_stage(params_path: str | Path = "params.yaml") -> Params:
    """The validated params (a bad file: one line and exit code 2, before anything is written),
    with the stage's logging set up."""
    params = load_params_or_exit(params_path)
    setup_logging()
    return params


def stage_variant(params: Params, argv: list[str]) -> str:
    """The robustness variant a per-variant stage runs (its one argument, as ``dvc.yaml``'s
    ``foreach`` passes it): one of ``robustness.variants``; otherwise one line, exit code 2."""
    if len(argv) != 1 or argv[0] not in params.robustness.variants:
        got = " ".join(argv) if argv else "no variant"
        print(f"params error: robustness.variants: got {got!r} as the stage's variant; allowed: one of "
              f"{', '.join(params.robustness.variants)}", file=sys.stderr)
        raise SystemExit(2)
    return argv[0]


@contextlib.contextmanager
def exit_on_input_error() -> Iterator[None]:
    """A missing or corrupt input: one line naming the file and exit code 1, no traceback. A
    params problem found only once the stage runs (a cluster at ``executor.address`` that does
    not answer): one line naming the key and exit code 2, as for a bad params file."""
    try:
        yield
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    except ParamsError as exc:
        print(f"params error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None

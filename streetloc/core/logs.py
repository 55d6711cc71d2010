"""Concise logging for the stages (to stderr; never into stage outputs)."""

import logging


def setup_logging(level: int = logging.INFO) -> None:
    logging.basicConfig(level=level, format="%(levelname).1s %(name)s: %(message)s")

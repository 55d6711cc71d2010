"""The ``vote`` stage: each mode's per-query table under every protocol, its street voted by
the K nearest database views the ``localize`` stage kept (eq. 8, ``localize.k``). Cheap on
purpose: an experiment over K runs this stage and those after it, nothing that embeds,
searches or registers."""

from __future__ import annotations

import logging
from pathlib import Path

from streetloc.core.io import atomic_dir, atomic_write_text
from streetloc.core.protocols import PROTOCOLS
from streetloc.place.matches import read_matches, vote_all

log = logging.getLogger(__name__)


def run_vote_stage(k: int, matches_dir: Path, queries_dir: Path) -> None:
    """``queries_dir/<protocol>_<mode>.csv``: every mode's per-query table, voting with ``k``."""
    with atomic_dir(queries_dir) as tmp:
        for protocol in PROTOCOLS:
            tables = vote_all(read_matches(matches_dir, f"{protocol}_"), k, f"{matches_dir}/{protocol}_*")
            for name, table in tables.items():
                atomic_write_text(tmp / f"{protocol}_{name}.csv",
                                  table.to_csv(index=False, float_format="%.6f"))
                acc = (table["pred_street"] == table["true_street"]).mean()
                log.info("%s / %s: %d queries, street accuracy %.3f, mean error %.2f m", protocol, name,
                         len(table), acc, table["error_m"].mean())

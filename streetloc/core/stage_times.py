"""Wall times of the robustness variants' stages, for the sweep's progress line.

DVC runs each variant's ``record_variant``, ``localize_variant`` and ``track_variant`` stage as
a process of its own: every ``record_variant@<v>`` first, in ``robustness.variants`` order,
then every ``localize_variant@<v>``, then every ``track_variant@<v>`` (no kind depends on
another variant, and DVC orders the expanded stages so). The times of the stages already run
are kept in a scratch file under ``.dvc/tmp/`` (never a stage output: no timing enters what a
stage writes). A stage's estimate of the time left is the time of the variant stages after it
in that order (the last time seen for each, else the mean of the times seen for that kind of
stage): an upper bound, since a later stage that is up to date is skipped.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

log = logging.getLogger(__name__)
TIMES_FILE = Path(".dvc") / "tmp" / "streetloc_variant_times.json"
KINDS = ("record_variant", "localize_variant", "track_variant")


def _read(path: Path) -> dict[str, dict[str, float]]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def later_stages(kind: str, variant: str, variants: tuple[str, ...]) -> list[tuple[str, str]]:
    """The (kind, variant) stages DVC runs after ``kind@variant`` in a full sweep."""
    order = [(k, v) for k in KINDS for v in variants]
    return order[order.index((kind, variant)) + 1:] if (kind, variant) in order else []


def record_and_estimate(kind: str, variant: str, seconds: float, variants: tuple[str, ...],
                        path: Path = TIMES_FILE) -> float | None:
    """Keep this stage's time; the estimated seconds left for the stages after it
    (:func:`later_stages`; None while a kind they include has no time seen yet)."""
    times = _read(path)
    times.setdefault(kind, {})[variant] = round(seconds, 1)
    if path.parent.is_dir():  # a scratch file: where .dvc/tmp is missing there is nothing to keep
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(times, sort_keys=True))
        tmp.replace(path)
    left = 0.0
    for k, v in later_stages(kind, variant, variants):
        seen = times.get(k, {})
        if not seen:
            return None
        left += seen.get(v, sum(seen.values()) / len(seen))
    return left


def log_variant_done(kind: str, variant: str, seconds: float, variants: tuple[str, ...]) -> None:
    """One line per variant stage finished: its time, its place in the sweep and the ETA."""
    left = record_and_estimate(kind, variant, seconds, variants)
    where = f"{variants.index(variant) + 1} of {len(variants)}" if variant in variants else "not in the sweep"
    eta = "" if left is None else f"; the sweep's later stages: at most ≈ {left / 60:.1f} min"
    log.info("%s@%s done in %.0f s (%s)%s", kind, variant, seconds, where, eta)

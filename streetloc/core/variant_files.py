"""A robustness variant's recording on disk, as the ``record_variant`` stage writes it and the
``localize_variant`` stage reads it.

Under ``data/robustness/<variant>/``: ``raw/query/`` holds the frames of the sensors the variant
changed (the others are the clear drive's, byte for byte, and are not kept twice),
``images/query/`` the images those sensors feed with their ``index.csv``. Its modes file
(``reports/robustness_modes/<variant>.json``, committed) says which modes must run again on it
(``run``), which answer exactly as on the clear drive (``from_clear_drive``) and which
recordings are unchanged (``unchanged_recordings``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from streetloc.core.io import InputError, atomic_write_text, to_json

# In a variant's nearest-views directory (``data/robustness_neighbours/<variant>/``, written by
# ``localize_variant``, read by ``track_variant``): the modes it holds, in the order they ran.
NEIGHBOURS_MODES = "modes.json"


def saved_table(path: Path, stage: str) -> pd.DataFrame:
    """A per-query table another stage wrote (an InputError naming it when missing)."""
    if not path.is_file():
        raise InputError(f"{path}: missing (run the {stage} stage first)")
    return pd.read_csv(path)


@dataclass(frozen=True)
class VariantRecording:
    root: Path
    modes_file: Path

    @property
    def raw(self) -> Path:
        return self.root / "raw" / "query"

    @property
    def images(self) -> Path:
        return self.root / "images" / "query"

    def write_modes(self, run: list[str], from_clear_drive: list[str], unchanged: list[str]) -> None:
        atomic_write_text(self.modes_file, to_json({"run": run, "from_clear_drive": from_clear_drive,
                                                    "unchanged_recordings": unchanged}))

    def read_modes(self) -> dict:
        """The modes file (an InputError naming it when it is missing or corrupt)."""
        try:
            modes = json.loads(self.modes_file.read_text())
        except FileNotFoundError:
            raise InputError(f"{self.modes_file}: missing (run the record_variant stage first)") from None
        except json.JSONDecodeError as exc:
            raise InputError(f"{self.modes_file}: not JSON ({exc.msg})") from None
        keys = {"run", "from_clear_drive", "unchanged_recordings"}
        if not isinstance(modes, dict) or not keys <= set(modes):
            raise InputError(f"{self.modes_file}: expected the keys {', '.join(sorted(keys))}")
        return modes

"""The project's parameter sets (ssp/parameter_sets.toml): the one source of the sets that the
written .ssp binds (master.ssp_write) and that a run or an analysis selects by name."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from .ssp_archive import SspError
from .toml_file import read_toml

ROOT = Path(__file__).resolve().parent.parent
SSP_SOURCE_DIR = ROOT / "ssp"
DEFAULT_SET = "baseline"     # the set SystemStructure.ssd binds (the first of parameter_sets.toml)


def parameter_sets(path: Path = SSP_SOURCE_DIR / "parameter_sets.toml") -> dict[str, dict[str, Any]]:
    """Each set's name and its component.parameter values, in the file's order (the baseline first)."""
    raw = read_toml(path, SspError, "parameter-set file")
    return {name: dict(values) for name, values in raw.items()}

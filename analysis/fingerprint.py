"""A fingerprint of the model: results computed with another model must never be resumed as ours."""
from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_PATTERNS = ("vehicle_physics/**/*.py", "vehicle_physics/data/**/*.toml", "vehicle_physics/data/**/*.tir",
             "vehicle_physics/data/**/*.csv", "analysis/data/thesis_*.toml", "ssp/parameter_sets.toml",
             "analysis/damping.py")   # the measure of every D row is part of the result
# (the thesis' tables are, as the studies' cases; analysis/data/levers.toml is not: no stored result uses it)


@lru_cache(maxsize=1)
def model_fingerprint() -> str:
    """sha256 (first 16 hex digits) over the physics code, every data file it reads and the damping measure."""
    h = hashlib.sha256()
    for pattern in _PATTERNS:
        for path in sorted(ROOT.glob(pattern)):
            if "__pycache__" in path.parts:
                continue
            h.update(str(path.relative_to(ROOT)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]

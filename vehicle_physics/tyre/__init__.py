"""Shared tyre models of the car/caravan model (Fratila 1994, 2.4.7-2.4.8).

Every tyre has ``forces(fz, kappa, alpha, gamma) -> (fx, fy, mz)`` in SAE
J670 wheel axes (x forward, y right, z down; positive alpha gives negative
fy) and ``cornering_stiffness(fz, gamma=0.0)`` [N/rad, positive].
Run-time dependencies: the standard library only (numpy not needed).
"""

from __future__ import annotations

import os

from ..parameters import ParameterError
from .tir_file import TirData, TirFormatError, read_tir
from .magic_formula import MagicFormulaTyre
from .table_tyre import TableFormatError, TableTyre, write_table_csv
from .transient import relaxation_rate, vertical_tyre_force
from .factory import Tyre, TyreScales, check_stated_properties, make_tyre, mounted_pair, tyre_path

__all__ = [
    "TirData", "TirFormatError", "read_tir", "MagicFormulaTyre",
    "TableTyre", "TableFormatError", "write_table_csv",
    "relaxation_rate", "vertical_tyre_force", "load_tyre",
    "Tyre", "TyreScales", "check_stated_properties", "make_tyre", "mounted_pair", "tyre_path",
]


def load_tyre(path, scaling: dict | None = None, **kwargs):
    """Tyre model chosen by file extension, with the model's own options (vehicles use make_tyre).

    ``.tir`` -> MagicFormulaTyre (``scaling``: MF factors such as
    {"LKY": 0.8}); ``.csv`` -> TableTyre (``kwargs``: cx_per_load, mu_x,
    mu_x_per_load, lateral_scale)."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext == ".tir":
        if kwargs:
            raise TypeError(f"unexpected arguments for a .tir tyre: {sorted(kwargs)}")
        return MagicFormulaTyre.from_tir(path, scaling=scaling)
    if ext == ".csv":
        if scaling:
            raise ValueError("MF scaling factors do not apply to a table tyre; "
                             "use lateral_scale=")
        return TableTyre(path, **kwargs)
    raise ParameterError(f"{path}: unknown tyre file type {ext!r} (expected .tir or .csv)")

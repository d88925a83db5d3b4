"""The one way a vehicle gets its tyres: `make_tyre(file, scales)` and `mounted_pair(tyre)`.

A vehicle's parameters name a property file and generic scales (cornering
stiffness, aligning moment); this module turns them into a tyre behind the
`Tyre` protocol, whatever the file's model: a Magic Formula `.tir` (the
scales become its LKY and LTR factors) or a measured `.csv` table.
"""
from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from .mirror import MirroredTyre


@runtime_checkable
class Tyre(Protocol):
    """What the vehicles ask of a tyre (SAE wheel axes, see the package docstring)."""

    def forces(self, fz: float, kappa: float, alpha: float, gamma: float) -> tuple[float, float, float]: ...

    def cornering_stiffness(self, fz: float, gamma: float = 0.0) -> float: ...


@dataclass(frozen=True)
class TyreScales:
    """Changes to a tyre as measured: 1 leaves it as the file says."""

    cornering_stiffness: float = 1.0          # MF LKY; a table's F_y and M_z
    aligning_moment: float = 1.0              # MF LTR (pneumatic trail); .tir only
    longitudinal_stiffness_per_load: float | None = None   # a table's C_x / F_z (None: the table default)


def tyre_path(file: str, data_dir=None) -> str:
    """An absolute file as it is; a relative one inside `data_dir` (default: the package data)."""
    if os.path.isabs(file):
        return file
    if data_dir is None:
        from ..parameters import data_file
        return str(data_file(file))
    return str(Path(data_dir) / file)


def make_tyre(file: str, scales: TyreScales = TyreScales(), data_dir=None) -> Tyre:
    """The tyre of a property file (.tir or .csv) with `scales` applied."""
    from . import load_tyre
    path = tyre_path(file, data_dir)
    if path.lower().endswith(".csv"):
        if scales.aligning_moment != 1.0:
            from ..parameters import ParameterError
            raise ParameterError(f"parameter 'aligning_moment_scale' ({scales.aligning_moment:g}) applies to .tir "
                                 f"tyres only; {path} is a table, whose moment scales with its cornering stiffness")
        extra = ({} if scales.longitudinal_stiffness_per_load is None
                 else {"cx_per_load": scales.longitudinal_stiffness_per_load})
        return load_tyre(path, lateral_scale=scales.cornering_stiffness, **extra)
    return load_tyre(path, scaling={"LKY": scales.cornering_stiffness, "LTR": scales.aligning_moment})


def check_stated_properties(tyre: Tyre, params: Any, file_parameter: str = "tyre_file") -> list[str]:
    """Where a tyre file states a property the vehicle's parameters hold too (free radius, vertical
    stiffness and damping) and the parameter is still its baseline value, a warning for each that
    differs: the wheel runs on the parameter (the file's value enters the Magic Formula's own moment
    arms only), so a swapped tyre file would otherwise keep the baseline tyre's radius and rates
    unsaid. A parameter set on purpose is the user's choice and is not questioned. `file_parameter`
    names the parameter that gives the tyre's file, for the message."""
    stated = {"tyre_free_radius": ("UNLOADED_RADIUS", getattr(tyre, "unloaded_radius", None), "m"),
              "tyre_vertical_stiffness": ("VERTICAL_STIFFNESS", getattr(tyre, "vertical_stiffness", None), "N/m"),
              "tyre_vertical_damping": ("VERTICAL_DAMPING", getattr(tyre, "vertical_damping", None), "N s/m")}
    baseline = {f.name: f.default for f in dataclasses.fields(params)}
    said = []
    for name, (key, in_file, unit) in stated.items():
        value = getattr(params, name, None)
        if in_file is None or value is None or value != baseline.get(name):
            continue
        if abs(float(value) - float(in_file)) > 1e-9 * max(abs(float(in_file)), 1.0):
            # named as the parameter gives it: an FMU's resolved path is its own, temporary, folder
            source = f"{file_parameter} {getattr(params, file_parameter)}"
            said.append(f"{source} states {key} {float(in_file):g} {unit}, but parameter '{name}' is still the "
                        f"baseline's {float(value):g} {unit}, which the wheel runs on (set {name} = "
                        f"{float(in_file):g} for the file's)")
    for message in said:
        warnings.warn(message, stacklevel=2)
    return said


def mounted_pair(tyre: Tyre) -> tuple[Tyre, Tyre]:
    """(right, left): the file's tyre on the side it describes (TYRESIDE; left unless it says right),
    its mirror image on the other."""
    if getattr(tyre, "side", "left") == "right":
        return tyre, MirroredTyre(tyre)
    return MirroredTyre(tyre), tyre

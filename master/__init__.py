"""Co-simulation master for the car/caravan FMU set.

Core API (see the submodules for details):

* :mod:`master.units`: :class:`~master.units.Unit`, :class:`~master.units.FmuUnit`,
  :class:`~master.units.MasterError`, :class:`~master.units.UnknownVariableError`
* :mod:`master.system`: :class:`~master.system.Connection`,
  :class:`~master.system.PowerBond`, :class:`~master.system.System`
* :mod:`master.algorithms`: :class:`~master.algorithms.AlgorithmSettings`,
  :func:`~master.algorithms.run_cosimulation`, :class:`~master.algorithms.CosimResult`
"""
import importlib as _importlib

# Where each name of the core API lives; imported on first use (PEP 562), so that a process that
# needs one submodule (the plot worker, master.results) does not import them all.
_EXPORTS = {
    "ALGORITHMS": "algorithms", "AlgorithmSettings": "algorithms", "CosimResult": "algorithms",
    "output_grid": "algorithms", "run_cosimulation": "algorithms",
    "Connection": "system", "PowerBond": "system", "System": "system",
    "FmuUnit": "units", "MasterError": "units", "StepStatus": "units", "Unit": "units",
    "UnitFailure": "units", "UnknownVariableError": "units",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(_importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))

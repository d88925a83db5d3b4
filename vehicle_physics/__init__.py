"""Physics of the car-caravan model, apart from FMI (docs/model.md).

All submodules are imported here: FMUs loaded into one process share the
first-imported copy of this package, so it must be complete from the start.
"""
from . import parameters, differences, integrators, tyre, equilibrium, planar_body  # noqa: F401
from . import caravan, towball, car, driver, towed_caravan  # noqa: F401

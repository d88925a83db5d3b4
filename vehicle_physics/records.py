"""The combination's parameter records by component name: the one place where the component names
of the system (car, caravan, towball, driver) meet the records of their physics."""
from __future__ import annotations

from . import car, caravan, driver, towball

RECORDS = {"car": car.CarParameters, "caravan": caravan.CaravanParameters,
           "towball": towball.TowballParameters, "driver": driver.DriverParameters}
VEHICLE_RECORDS = {k: RECORDS[k] for k in ("car", "caravan", "towball")}    # those with physical data

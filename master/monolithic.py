"""The monolithic reference: the same physics cores as the FMUs, assembled into one ODE.

No communication steps, no zero-order hold: the link forces and the driver's
outputs are evaluated from the current states inside every derivative call,
and scipy integrates the whole system at a tight tolerance. The difference
between a co-simulation and this reference is the co-simulation error.

Initialisation mirrors what the FMUs do: the caravan's static nose load sets
the link preload and the car's trim, the link rests at the initial relative
position, and the driver gets the car's trim torque as feed-forward.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from scipy.integrate import solve_ivp

from fmus.fmu_settings import vehicle_start_parameters
from vehicle_physics import car as cr
from vehicle_physics import caravan as cv
from vehicle_physics import driver as dv
from vehicle_physics import towball as tb
from vehicle_physics.parameters import record_from_mapping

from .system_description import SYSTEMS, SystemDescription

_CORES = ("car", "caravan", "towball", "driver")     # the components this reference has a core for
# the vehicles' start speed where none is given: their FMUs' default (fmus.fmu_settings)
_DEFAULT_SPEED = next(v for n, v, *_ in vehicle_start_parameters("") if n == "initial_speed")
_LINK_KINEMATICS = tuple(name for name, _, _ in tb.LINK_INPUTS[:len(tb.LinkKinematics._fields)])

def _split(cls, values: Mapping[str, Any]) -> tuple[Any, dict[str, float]]:
    fields = {f.name for f in dataclasses.fields(cls)}
    record = record_from_mapping(cls, {k: v for k, v in values.items() if k in fields})
    extra = {k: float(v) for k, v in values.items() if k not in fields}
    return record, extra


@dataclass
class MonolithicSystem:
    car: cr.CarModel
    driver: dv.DriverParameters
    car_extra: dict
    caravan: cv.CaravanModel | None = None
    caravan_extra: dict | None = None
    link: tb.TowballParameters | None = None
    driver_table: Any = None
    description: Any = None          # a SystemDescription; None: the project's CarCaravan/CarAlone

    @classmethod
    def from_parameters(cls, applied: Mapping[str, Mapping[str, Any]]) -> "MonolithicSystem":
        """From {component: {parameter: value}} (e.g. LoadedSystem.parameters with (type, value) pairs)."""
        def plain(d):
            return {k: (v[1] if isinstance(v, tuple) else v) for k, v in d.items()}
        car_p, car_extra = _split(cr.CarParameters, plain(applied["car"]))
        drv_p, _ = _split(dv.DriverParameters, plain(applied["driver"]))
        table = dv.read_driver_table(drv_p.steer_table_file) if drv_p.steering_mode == "table" else None
        msys = cls(car=cr.CarModel(car_p), driver=drv_p, car_extra=car_extra, driver_table=table)
        if "caravan" in applied:
            cv_p, cv_extra = _split(cv.CaravanParameters, plain(applied["caravan"]))
            msys.caravan = cv.CaravanModel(cv_p)
            msys.caravan_extra = cv_extra
            msys.link, _ = _split(tb.TowballParameters, plain(applied["towball"]))
        return msys


class Assembly:
    """State layout [car | caravan | driver integrators] and the coupled right-hand side.

    The cores exchange signals exactly as the system description's connections say
    (`master.system_description`): the car's and caravan's state outputs first, then the
    feedthrough units (driver, link) in the description's step order, then each core's
    input record from what is connected to it (an unconnected input is 0, as in the FMUs)."""

    def __init__(self, m: MonolithicSystem, description: SystemDescription | None = None):
        self.m = m
        self.description = (description or m.description
                            or SYSTEMS["CarCaravan" if m.caravan is not None else "CarAlone"])
        missing = [c for c in self.description.components if c not in _CORES
                   or (c in ("caravan", "towball") and m.caravan is None)]
        if missing:
            raise ValueError(f"the monolithic reference has no core for component(s) {', '.join(missing)} "
                             f"of system {self.description.name}")
        self._sources = {c: self.description.sources(c) for c in _CORES}
        self._plans: dict = {}
        self._feedthrough = [c for c in self.description.step_order if c in ("driver", "towball")]
        self.nc = cr.N_STATES
        self.nv = cv.N_STATES if m.caravan is not None else 0
        e = m.car_extra
        speed = e.get("initial_speed", _DEFAULT_SPEED)
        xv0 = None
        self.nose_output = 0.0
        if m.caravan is not None:
            ce = m.caravan_extra
            xv0 = cv.caravan_initial_state(m.caravan, ce.get("initial_speed", speed), ce.get("initial_hitch_x", 0.0),
                                           ce.get("initial_hitch_y", 0.0), ce.get("initial_yaw", 0.0))
            self.nose_output = m.caravan.s.nose_load
        # the link at rest carries only the nose load it is given: what the car trims against
        self.nose = self._routed("towball", "static_nose_load", {"caravan": {"static_nose_load": self.nose_output}})
        at_rest = {"towball": {"car_fz": self.nose, "caravan_fz": -self.nose}}
        hitch = [self._routed("car", f"hitch_f{c}", at_rest) for c in "xyz"]
        xc0, self.trim_torque = cr.car_initial_state(m.car, speed, hitch_fx=hitch[0], hitch_fz=hitch[2],
                                                     yaw=e.get("initial_yaw", 0.0),
                                                     hitch_x=e.get("initial_hitch_x", 0.0),
                                                     hitch_y=e.get("initial_hitch_y", 0.0))
        start = self._state_outputs(xc0, xv0)
        producible = {**{u: set(v) for u, v in start.items()},
                      "driver": {n for n, _, _ in dv.DRIVER_OUTPUTS}, "towball": {n for n, _, _ in tb.LINK_OUTPUTS}}
        for c in self.description.connections:
            if c.source_variable not in producible.get(c.source_unit, ()):
                raise ValueError(f"the monolithic reference cannot route {c.label}: it has the vehicles' "
                                 f"state outputs and the link's and driver's outputs only")
        feedforward = self._routed("driver", "feedforward_drive_torque", start)
        self.driver_p = dataclasses.replace(m.driver, feedforward_torque=m.driver.feedforward_torque + feedforward)
        self.rest = (0.0, 0.0, 0.0)
        if m.caravan is not None:
            self.rest = tb.relative_position(self._kinematics(start))
        st = dv.driver_initial_state(self.driver_p, self._driver_inputs(start))
        self.centre = (st.centre_x, st.centre_y)
        self.x0 = np.concatenate([xc0, xv0 if xv0 is not None else [], [st.speed_integral, st.radial_integral]])

    # --- routing by the description's connections
    def _routed(self, unit: str, name: str, signals: Mapping[str, Mapping[str, float]]) -> float:
        src = self._sources[unit].get(name)
        if src is None:
            return 0.0
        return float(signals.get(src[0], {}).get(src[1], 0.0))

    def _record(self, unit: str, fields, signals) -> list[float]:
        """The values connected to `fields` of `unit`, in that order (0 where nothing is)."""
        plan = self._plans.get((unit, fields))
        if plan is None:
            plan = self._plans[(unit, fields)] = [self._sources[unit].get(n) for n in fields]
        return [0.0 if src is None else signals[src[0]][src[1]] for src in plan]

    def _state_outputs(self, xc, xv) -> dict[str, dict[str, float]]:
        out = {"car": dict(cr.car_state_outputs(xc, self.m.car), trim_drive_torque=self.trim_torque)}
        if self.nv:
            out["caravan"] = dict(cv.caravan_state_outputs(xv, self.m.caravan), static_nose_load=self.nose_output)
        return out

    def _kinematics(self, signals) -> tb.LinkKinematics:
        return tb.LinkKinematics(*self._record("towball", _LINK_KINEMATICS, signals))

    def _driver_inputs(self, signals) -> dv.DriverInputs:
        return dv.DriverInputs(*self._record("driver", dv.DriverInputs._fields, signals))

    def split(self, y):
        return y[:self.nc], y[self.nc:self.nc + self.nv], y[self.nc + self.nv:]

    def evaluate(self, t, y):
        """Every unit's signals at (t, y), by unit name; plus the driver's state and inputs."""
        xc, xv, xd = self.split(y)
        signals = self._state_outputs(xc, xv)
        dstate = dv.DriverState(float(xd[0]), float(xd[1]), *self.centre)
        dinp = None
        for unit in self._feedthrough:
            if unit == "driver":
                dinp = self._driver_inputs(signals)
                signals["driver"] = dv.driver_outputs(t, dinp, dstate, self.driver_p, self.m.driver_table)
            elif self.nv:
                f = tb.link_forces(self._kinematics(signals), self.m.link, self.rest,
                                   self._routed("towball", "static_nose_load", signals))
                signals["towball"] = tb.link_outputs(f)
        return signals, dstate, dinp

    def _car_inputs(self, signals, steering_wheel_angle=None) -> cr.CarInputs:
        ci = cr.CarInputs(*self._record("car", cr.CarInputs._fields, signals))
        return ci if steering_wheel_angle is None else ci._replace(steering_wheel_angle=steering_wheel_angle)

    def rhs(self, t, y, steering_wheel_angle: float | None = None):
        """dy/dt; `steering_wheel_angle` replaces the driver's steering (linearisation input)."""
        xc, xv, xd = self.split(y)
        signals, dstate, dinp = self.evaluate(t, y)
        parts = [cr.car_derivatives(xc, self._car_inputs(signals, steering_wheel_angle), self.m.car)]
        if self.nv:
            vi = cv.CaravanInputs(*self._record("caravan", cv.CaravanInputs._fields, signals))
            parts.append(cv.caravan_derivatives(xv, vi, self.m.caravan))
        parts.append(np.array(dv.driver_derivatives(t, dinp, dstate, self.driver_p)))
        return np.concatenate(parts)

    def unit_inputs(self, t, y) -> dict[str, tuple]:
        """Each core's input record at (t, y), as the connections route it (car, caravan, driver)."""
        signals, _, dinp = self.evaluate(t, y)
        out = {"car": tuple(self._car_inputs(signals)), "driver": tuple(dinp)}
        if self.nv:
            out["caravan"] = tuple(self._record("caravan", cv.CaravanInputs._fields, signals))
        return out

    def outputs(self, t, y) -> dict[str, float]:
        xc, xv, xd = self.split(y)
        signals, _, _ = self.evaluate(t, y)
        out = {f"car.{k}": v for k, v in cr.car_outputs(xc, self._car_inputs(signals), self.m.car).items()}
        out.update({f"driver.{k}": v for k, v in signals.get("driver", {}).items()})
        if self.nv:
            vi = cv.CaravanInputs(*self._record("caravan", cv.CaravanInputs._fields, signals))
            out.update({f"caravan.{k}": v for k, v in cv.caravan_outputs(xv, vi, self.m.caravan).items()})
            out.update({f"towball.{k}": v for k, v in signals.get("towball", {}).items()})
        return out


@dataclass
class MonolithicResult:
    time: np.ndarray
    values: np.ndarray
    names: list[str]
    stats: dict
    end_reason: str = "stop time reached"
    completed: bool = True

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]


def run_monolithic(m: MonolithicSystem, stop_time: float, output_interval: float = 0.01,
                   recorded: list[str] | None = None, rtol: float = 1e-8, atol: float = 1e-9,
                   method: str = "LSODA") -> MonolithicResult:
    """Integrate the assembled system with scipy; sample every output_interval."""
    if not (stop_time > 0 and output_interval > 0):
        raise ValueError("stop_time and output_interval must be > 0")
    asm = Assembly(m)
    n = int(math.floor(stop_time / output_interval + 1e-9))
    grid = np.append(np.arange(n + 1) * output_interval, stop_time) if n * output_interval < stop_time - 1e-12 \
        else np.arange(n + 1) * output_interval
    t0 = time.perf_counter()
    sol = solve_ivp(asm.rhs, (0.0, float(grid[-1])), asm.x0, method=method, t_eval=grid,
                    rtol=rtol, atol=atol, max_step=0.01)
    wall = time.perf_counter() - t0
    first = asm.outputs(0.0, asm.x0)
    names = list(recorded) if recorded else sorted(first)
    names = [nm for nm in names if nm in first]
    values = np.empty((len(sol.t), len(names)))
    for i, t in enumerate(sol.t):
        out = asm.outputs(t, sol.y[:, i])
        values[i] = [out[nm] for nm in names]
    return MonolithicResult(sol.t, values, names,
                            {"algorithm": "monolithic", "method": method, "rtol": rtol, "atol": atol,
                             "rhs_evaluations": int(sol.nfev), "wall_time_total": wall,
                             "solver_message": sol.message},
                            "stop time reached" if sol.success else f"integrator failed: {sol.message}",
                            bool(sol.success))

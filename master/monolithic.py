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

from vehicle_physics import car as cr
from vehicle_physics import caravan as cv
from vehicle_physics import driver as dv
from vehicle_physics import towball as tb
from vehicle_physics.parameters import record_from_mapping

_EXTRA_NAMES = {"initial_speed", "initial_hitch_x", "initial_hitch_y", "initial_yaw", "max_roll_angle"}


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
    """State layout [car | caravan | driver integrators] and the coupled right-hand side."""

    def __init__(self, m: MonolithicSystem):
        self.m = m
        self.nc = cr.N_STATES
        self.nv = cv.N_STATES if m.caravan is not None else 0
        e = m.car_extra
        speed = e.get("initial_speed", 25.0)
        self.nose = 0.0
        xv0 = None
        if m.caravan is not None:
            ce = m.caravan_extra
            xv0 = cv.caravan_initial_state(m.caravan, ce.get("initial_speed", speed), ce.get("initial_hitch_x", 0.0),
                                           ce.get("initial_hitch_y", 0.0), ce.get("initial_yaw", 0.0))
            self.nose = m.caravan.s.nose_load
        xc0, torque = cr.car_initial_state(m.car.p, speed, hitch_fz=self.nose, tyres=m.car.tyres,
                                           derived=m.car.d, yaw=e.get("initial_yaw", 0.0),
                                           hitch_x=e.get("initial_hitch_x", 0.0),
                                           hitch_y=e.get("initial_hitch_y", 0.0))
        self.driver_p = dataclasses.replace(m.driver, feedforward_torque=m.driver.feedforward_torque + torque)
        self.rest = (0.0, 0.0, 0.0)
        if m.caravan is not None:
            self.rest = tb.relative_position(self._kinematics(xc0, xv0))
        st = dv.driver_initial_state(self.driver_p, self._driver_inputs(xc0))
        self.centre = (st.centre_x, st.centre_y)
        self.x0 = np.concatenate([xc0, xv0 if xv0 is not None else [], [st.speed_integral, st.radial_integral]])

    def _kinematics(self, xc, xv):
        ch = cr.hitch_kinematics(xc, self.m.car.d)
        vh = cv.hitch_kinematics(xv, self.m.caravan)
        return tb.LinkKinematics(*ch, xc[cr.YAW], xc[cr.YAW_RATE], *vh, xv[cv.YAW], xv[cv.YAW_RATE])

    @staticmethod
    def _driver_inputs(xc):
        return dv.DriverInputs(float(xc[cr.X]), float(xc[cr.Y]), float(xc[cr.YAW]), float(xc[cr.U]),
                               float(xc[cr.YAW_RATE]), float(xc[cr.V]))

    def split(self, y):
        return y[:self.nc], y[self.nc:self.nc + self.nv], y[self.nc + self.nv:]

    def evaluate(self, t, y):
        """All coupling signals at (t, y): link forces, driver outputs and inputs."""
        xc, xv, xd = self.split(y)
        link = None
        if self.nv:
            link = tb.link_forces(self._kinematics(xc, xv), self.m.link, self.rest, self.nose)
        dstate = dv.DriverState(float(xd[0]), float(xd[1]), *self.centre)
        dinp = self._driver_inputs(xc)
        dout = dv.driver_outputs(t, dinp, dstate, self.driver_p, self.m.driver_table)
        return link, dout, dstate, dinp

    def rhs(self, t, y, steering_wheel_angle: float | None = None):
        """dy/dt; `steering_wheel_angle` replaces the driver's steering (linearisation input)."""
        xc, xv, xd = self.split(y)
        link, dout, dstate, dinp = self.evaluate(t, y)
        hx = (link.car_fx, link.car_fy, link.car_fz, link.car_mz) if link else (0.0, 0.0, 0.0, 0.0)
        steer = dout["steering_wheel_angle"] if steering_wheel_angle is None else steering_wheel_angle
        ci = cr.CarInputs(steer, dout["drive_torque"], dout["brake_torque"], *hx)
        parts = [cr.car_derivatives(t, xc, ci, self.m.car.p, self.m.car.d, self.m.car.tyres)]
        if self.nv:
            vi = cv.CaravanInputs(link.caravan_fx, link.caravan_fy, link.caravan_fz, link.caravan_mz,
                                  dout["caravan_brake_torque"])
            parts.append(cv.caravan_derivatives(xv, vi, self.m.caravan))
        parts.append(np.array(dv.driver_derivatives(t, dinp, dstate, self.driver_p)))
        return np.concatenate(parts)

    def outputs(self, t, y) -> dict[str, float]:
        xc, xv, xd = self.split(y)
        link, dout, _, _ = self.evaluate(t, y)
        hx = (link.car_fx, link.car_fy, link.car_fz, link.car_mz) if link else (0.0, 0.0, 0.0, 0.0)
        ci = cr.CarInputs(dout["steering_wheel_angle"], dout["drive_torque"], dout["brake_torque"], *hx)
        out = {f"car.{k}": v for k, v in cr.car_outputs(xc, ci, self.m.car.p, self.m.car.d, self.m.car.tyres).items()}
        out.update({f"driver.{k}": v for k, v in dout.items()})
        if self.nv:
            vi = cv.CaravanInputs(link.caravan_fx, link.caravan_fy, link.caravan_fz, link.caravan_mz,
                                  dout["caravan_brake_torque"])
            out.update({f"caravan.{k}": v for k, v in cv.caravan_outputs(xv, vi, self.m.caravan).items()})
            for name in ("car_fx", "car_fy", "car_fz", "car_mz", "caravan_fx", "caravan_fy", "caravan_fz",
                         "caravan_mz", "articulation_angle", "articulation_rate"):
                out[f"towball.{name}"] = getattr(link, name)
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

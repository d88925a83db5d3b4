"""pythonfmu script of the car FMU (instance `car`); physics in vehicle_physics.car."""
from __future__ import annotations

from fmus.slave_base import PhysicsSlave
from fmus.vehicle_checks import angle_limit_reason, check_vehicle_start_parameters
from fmus.fmu_settings import FMU_SETTINGS
from vehicle_physics import car as cr


class CarSlave(PhysicsSlave):
    """Ford Sierra 1.8 LX, 14 DOF plus tyre lags (Fratila 1994, Appendix F)."""

    parameter_record = cr.CarParameters
    own_parameters = FMU_SETTINGS["car"]
    inputs = cr.CAR_INPUTS
    input_nominals = {"hitch_fx": 1000.0, "hitch_fy": 1000.0, "hitch_fz": 1000.0, "hitch_mz": 1000.0,
                      "steering_wheel_angle": 0.1, "drive_torque": 100.0, "brake_torque": 100.0}
    outputs = cr.CAR_OUTPUTS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = "Ford Sierra 1.8 LX towing car (Fratila 1994): 14 DOF plus tyre lags, SAE axes"
        self.author = "caravan-cosim authors"
        self.license = "MIT"
        self._trim_torque = 0.0

    def build_model(self, params):
        return cr.CarModel(params, data_dir=self.data_dir)

    def initial_state(self, model, inputs):
        check_vehicle_start_parameters(self)
        ci = cr.CarInputs(*inputs)
        x0, torque = cr.car_initial_state(model, float(self.initial_speed), hitch_fz=ci.hitch_fz,
                                          hitch_fx=ci.hitch_fx, yaw=float(self.initial_yaw),
                                          hitch_x=float(self.initial_hitch_x), hitch_y=float(self.initial_hitch_y))
        self._trim_torque = float(torque)
        return x0

    def derivatives(self, x, inputs, model):
        return cr.car_derivatives(x, inputs, model)

    def output_values(self, x, inputs, model):
        values = cr.car_outputs(x, inputs, model)
        values["trim_drive_torque"] = self._trim_torque
        return values

    def state_output_values(self, x, model):
        values = cr.car_state_outputs(x, model)
        values["trim_drive_torque"] = self._trim_torque
        return values

    def tyre_loads(self, x, model):
        return cr.car_tyre_loads(x, model.p)

    def check_state(self, x, model):
        return (angle_limit_reason("car roll", x[cr.ROLL], float(self.max_roll_angle), "roll-over", "max_roll_angle")
                or angle_limit_reason("car pitch", x[cr.PITCH], float(self.max_pitch_angle), "pitch-over",
                                      "max_pitch_angle"))

    def extra_state(self):
        return {"_trim_torque": self._trim_torque}

    def restore_extra_state(self, extra):
        self._trim_torque = float(extra["_trim_torque"])

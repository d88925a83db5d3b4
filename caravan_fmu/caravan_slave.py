"""pythonfmu script of the caravan FMU (instance `caravan`); physics in vehicle_physics.caravan."""
from __future__ import annotations

from fmus.slave_base import PhysicsSlave
from fmus.vehicle_checks import angle_limit_reason, check_vehicle_start_parameters
from fmus.fmu_settings import FMU_SETTINGS
from vehicle_physics import caravan as cv


class CaravanSlave(PhysicsSlave):
    """Towed caravan, 10 DOF plus tyre lag states (Fratila 1994, ch. 2)."""

    parameter_record = cv.CaravanParameters
    own_parameters = FMU_SETTINGS["caravan"]
    inputs = cv.CARAVAN_INPUTS
    input_nominals = {"hitch_fx": 1000.0, "hitch_fy": 1000.0, "hitch_fz": 1000.0, "hitch_mz": 1000.0}
    outputs = cv.CARAVAN_OUTPUTS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = "Towed caravan (Fratila 1994): 10 DOF plus tyre lags, SAE axes"
        self.author = "caravan-cosim authors"
        self.license = "MIT"

    def build_model(self, params):
        return cv.CaravanModel(params, data_dir=self.data_dir)

    def input_start_values(self, defaults):
        # the ball carries the static nose load (the force on the caravan points up: negative z)
        return {"hitch_fz": -cv.CaravanModel(defaults, data_dir=self.data_dir).s.nose_load}

    def initial_state(self, model, inputs):
        check_vehicle_start_parameters(self)
        return cv.caravan_initial_state(model, float(self.initial_speed), float(self.initial_hitch_x),
                                        float(self.initial_hitch_y), float(self.initial_yaw))

    def derivatives(self, x, inputs, model):
        return cv.caravan_derivatives(x, cv.CaravanInputs(*inputs), model)

    def output_values(self, x, inputs, model):
        values = cv.caravan_outputs(x, cv.CaravanInputs(*inputs), model)
        values["static_nose_load"] = model.s.nose_load
        return values

    def state_output_values(self, x, model):
        values = cv.caravan_state_outputs(x, model)
        values["static_nose_load"] = model.s.nose_load
        return values

    def tyre_loads(self, x, model):
        return cv.caravan_tyre_loads(x, model.p)

    def check_state(self, x, model):
        return (angle_limit_reason("caravan roll", x[cv.ROLL], float(self.max_roll_angle), "roll-over", "max_roll_angle")
                or angle_limit_reason("caravan pitch", x[cv.PITCH], float(self.max_pitch_angle), "pitch-over",
                                      "max_pitch_angle"))

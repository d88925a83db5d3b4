"""pythonfmu script of the caravan FMU (instance `caravan`); physics in vehicle_physics.caravan."""
from __future__ import annotations

import math

from fmus.slave_base import PhysicsSlave, angle_limit_reason
from vehicle_physics import caravan as cv


class CaravanSlave(PhysicsSlave):
    """Towed caravan, 10 DOF plus tyre lag states (Fratila 1994, ch. 2)."""

    parameter_record = cv.CaravanParameters
    parameter_file = "caravan_bailey.toml"
    extra_parameters = (
        ("initial_speed", 25.0, "m/s", "forward speed of the steady straight run at t = 0"),
        ("initial_hitch_x", 0.0, "m", "inertial X of the coupling head at t = 0"),
        ("initial_hitch_y", 0.0, "m", "inertial Y of the coupling head at t = 0"),
        ("initial_yaw", 0.0, "rad", "yaw angle at t = 0"),
        ("max_roll_angle", 0.35, "rad", "roll angle beyond which the run stops (small-angle model; roll-over)"),
        ("max_pitch_angle", 0.35, "rad", "pitch angle beyond which the run stops (small-angle model; pitch-over)"),
    )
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
        for name in ("initial_speed", "initial_hitch_x", "initial_hitch_y", "initial_yaw", "max_roll_angle",
                     "max_pitch_angle"):
            if not math.isfinite(float(getattr(self, name))):
                raise cv.ParameterError(f"parameter '{name}' must be finite")
        for name in ("max_roll_angle", "max_pitch_angle"):
            if float(getattr(self, name)) <= 0.0:
                raise cv.ParameterError(f"parameter '{name}' must be > 0")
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

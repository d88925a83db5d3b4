"""pythonfmu script of the driver FMU (instance `driver`); models in vehicle_physics.driver.

Open-loop steering (DRIV1: impulse, step, sine, CSV table), speed control,
and the steer-pad path follower (DRIV2). The outputs follow the inputs
directly (the driver reacts to the car's current position and speed); the
car's outputs depend on its states only, so the loop has no algebraic loop.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path


from fmus.fmu_settings import FMU_SETTINGS
from fmus.slave_base import FeedthroughSlave, ModelError
from vehicle_physics import driver as dv


class DriverSlave(FeedthroughSlave):
    """Driver models DRIV1/DRIV2 of Fratila 1994 with Appendix F4 gains."""

    parameter_record = dv.DriverParameters
    own_parameters = FMU_SETTINGS["driver"]
    inputs = dv.DRIVER_INPUTS
    outputs = dv.DRIVER_OUTPUTS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = "Driver models DRIV1/DRIV2 (Fratila 1994, Appendix F4)"
        self.author = "caravan-cosim authors"
        self.license = "MIT"
        self._state = dv.DriverState()
        self._table = None
        self._params_cache = None

    def _params(self, model):
        # the record with the car's trim torque added, rebuilt only when that input changes
        ff = float(self.feedforward_drive_torque)
        cached = self._params_cache
        if cached is not None and cached[0] == ff and cached[1] is model:
            return cached[2]
        params = model if ff == 0.0 else dataclasses.replace(model, feedforward_torque=model.feedforward_torque + ff)
        self._params_cache = (ff, model, params)
        return params

    def build_model(self, params):
        self._table = None
        if params.steering_mode == "table":
            path = Path(params.steer_table_file)
            if not path.is_absolute():
                path = Path(self.data_dir) / path
            try:
                self._table = dv.read_driver_table(path)
            except FileNotFoundError:
                raise ModelError(f"parameter 'steer_table_file': file not found: {path}") from None
        return params

    def _driver_inputs(self, inputs):
        return dv.DriverInputs(*inputs[:6])

    def _rebuild(self):
        self._model = self.build_model(self.current_parameters())
        inputs = self.current_inputs()
        self._state = dv.driver_initial_state(self._model, self._driver_inputs(inputs))
        self.update_outputs()
        self._outputs_fresh = True

    # Outputs follow the inputs, the time and the driver's state: computed when read after a change.
    def update_outputs(self):
        self._values = dv.driver_outputs(self._time, self._driver_inputs(self.current_inputs()), self._state,
                                         self._params(self._model), self._table)

    def _step(self, t, h):
        if not (h > 0.0 and math.isfinite(h)):
            raise ModelError(f"step size must be positive and finite, got {h}")
        inputs = self.current_inputs()
        self._state = dv.driver_step(t, h, self._driver_inputs(inputs), self._state, self._params(self._model))
        self._time = t + h
        self._outputs_fresh = False

    def extra_state(self):
        return {"_driver_state": self._state.as_dict()}

    def restore_extra_state(self, extra):
        self._state = dv.DriverState(**extra["_driver_state"])
        if self._initialised and self._error is None:
            self._try(lambda: setattr(self, "_model", self.build_model(self.current_parameters())))

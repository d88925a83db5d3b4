"""pythonfmu script of the tow-ball link FMU (instance `towball`); physics in vehicle_physics.towball.

The link is pure feedthrough: its outputs are computed from the current
inputs whenever they are read. Until its first step the rest offset follows
the inputs, so the link starts unloaded but for the nose load; at the first
step it freezes, unless the two vehicles start too far apart in place or
speed to be coupled (vehicle_physics.towball.start_mismatch): then the step
is refused with the reason.
"""
from __future__ import annotations

import math


from fmus.fmu_settings import FMU_SETTINGS
from fmus.slave_base import FeedthroughSlave, ModelError
from vehicle_physics import towball as tb



class TowballSlave(FeedthroughSlave):
    """Compliant tow-ball link with friction stabiliser (LINK02)."""

    parameter_record = tb.TowballParameters
    own_parameters = FMU_SETTINGS["towball"]
    inputs = tb.LINK_INPUTS
    outputs = tb.LINK_OUTPUTS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = ("Compliant tow-ball link with friction stabiliser (Fratila 1994, LINK02). Its first "
                            "step refuses two vehicles whose ball and coupling head start more than "
                            f"{tb.START_OFFSET_LIMIT:g} m or {tb.START_SPEED_LIMIT:g} m/s apart (they cannot be "
                            "coupled as they are: set their initial positions, yaw and speed alike)")
        self.author = "caravan-cosim authors"
        self.license = "MIT"
        self._rest = [0.0, 0.0, 0.0]
        self._rest_frozen = False

    def update_outputs(self):
        inputs = self.current_inputs()
        kin = tb.LinkKinematics(*inputs[:16])
        if not self._rest_frozen:
            self._rest = list(tb.relative_position(kin))
        f = tb.link_forces(kin, self._model, tuple(self._rest), inputs[16])
        self._values = tb.link_outputs(f)

    def build_model(self, params):
        tb.validate_towball(params)
        return params

    def _rebuild(self):
        self._model = self.build_model(self.current_parameters())
        self.update_outputs()
        self._outputs_fresh = True

    def _step(self, t, h):
        if not (h > 0.0 and math.isfinite(h)):
            raise ModelError(f"step size must be positive and finite, got {h}")
        if not self._rest_frozen:         # the start: two vehicles that can be coupled as they are
            why = tb.start_mismatch(tb.LinkKinematics(*self.current_inputs()[:16]))
            if why:
                raise ModelError(why)
        if not self._outputs_fresh:
            self.update_outputs()
        self._rest_frozen = True
        self._outputs_fresh = False
        self._time = t + h

    def extra_state(self):
        return {"_rest": list(self._rest), "_rest_frozen": self._rest_frozen}

    def restore_extra_state(self, extra):
        self._rest = list(extra["_rest"])
        self._rest_frozen = bool(extra["_rest_frozen"])

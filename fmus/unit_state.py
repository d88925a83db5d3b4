"""A unit's FMU state: fmi2GetFMUstate/SetFMUstate and their serialised form, for PhysicsSlave.

A state is one snapshot of references (arrays and dicts are replaced, never mutated), so saving
it reads no variable and costs the same whatever the unit holds; restoring it is exact. A state
that is not this unit's (unreadable bytes, another unit's) is refused with the reason, never
raised into pythonfmu.
"""
from __future__ import annotations

import json
from typing import Any

import numpy as np

from vehicle_physics.integrators import FrozenJacobianRosenbrock

from .errors import ModelError, printable


class _ForeignState(ModelError):
    """A state a host passed that is none of this unit's (unreadable bytes, another unit's)."""


class UnitState:
    """The state methods of PhysicsSlave (a mixin ahead of pythonfmu's Fmi2Slave, whose hooks these
    are); they work on the slave's own attributes (fmus/slave_base.py)."""

    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            return self._collect_state()
        except Exception as exc:   # never into pythonfmu
            self._fail(f"{self.instance_name}: cannot save the FMU state: {type(exc).__name__}: {exc}")
            return {"__broken": True}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            broken = state.get("__broken")
            if broken:
                raise _ForeignState(broken if isinstance(broken, str) else "the saved state is incomplete "
                                                                            "(saving it failed)")
            # another unit's state (a host's mix-up) is refused before anything of it is applied
            own = self._collect_state()
            x, own_x = state.get("__x"), own.get("__x")
            if set(state) - {"__model"} != set(own) - {"__model"} or (   # (a serialised state has no model)
                    x is not None and own_x is not None and len(x) != len(own_x)):
                raise _ForeignState(f"the state is not one of this unit's ({type(self).__name__}: its entries "
                                    "differ)")
            self._apply_state(state)
        except _ForeignState as exc:   # the host's mistake: an error that stands until a good state or a reset
            self._fail(f"{self.instance_name}: cannot restore the FMU state: {exc}", host=True)
        except Exception as exc:   # never into pythonfmu
            self._fail(f"{self.instance_name}: cannot restore the FMU state: {type(exc).__name__}: {exc}")

    def _collect_state(self) -> dict[str, Any]:
        state = {
            "__x": self._x, "__time": self._time, "__error": self._error, "__host_error": self._host_error,
            "__initialised": self._initialised, "__values": self._values,
            "__inputs": tuple(getattr(self, n) for n in self._input_names),
            "__step_inputs": self._step_inputs, "__h_sub": self._h_sub, "__model": self._model,
            "__h_explicit": self._h_explicit, "__unloaded_below": self._unloaded_below,
            "__implicit": self._implicit,
            "__last_inputs": self._last_inputs,
            "__built_for": self._built_for,
            # parameters are fixed once initialised: only a state from before needs them
            "__parameters": None if self._initialised else
            tuple(getattr(self, n) for n in self._parameter_names),
        }
        state.update(self.extra_state())
        return state

    def _apply_state(self, state: dict[str, Any]) -> None:
        x = state["__x"]
        self._x = None if x is None else np.asarray(x, dtype=float)
        self._time = state["__time"]
        self._error = state["__error"]
        self._host_error = state["__host_error"]
        self._initialised = state["__initialised"]
        self._values = dict(state["__values"])
        for name, value in zip(self._input_names, state["__inputs"]):
            setattr(self, name, value)
        self._inputs = None
        self._step_inputs = tuple(state["__step_inputs"])
        self._h_sub = state["__h_sub"]
        self._h_explicit = state.get("__h_explicit")          # absent from states of earlier builds
        self._unloaded_below = state.get("__unloaded_below")
        implicit = state.get("__implicit")
        if isinstance(implicit, dict):      # from a serialised state: rebuilt from its Jacobian
            implicit = FrozenJacobianRosenbrock.from_plain(implicit)
        self._implicit = implicit
        last = state["__last_inputs"]
        self._last_inputs = None if last is None else (float(last[0]), tuple(last[1]))
        self._built_for = None if state["__built_for"] is None else tuple(state["__built_for"])
        # once initialised, the parameters are those the model was built from (the key's head), so
        # a state restored into another instance (or rebuilt from bytes) carries them too
        parameters = state["__parameters"] if state["__parameters"] is not None else self._built_for
        for name, value in zip(self._parameter_names, parameters or ()):
            setattr(self, name, value)
        self._model = state.get("__model")
        self.restore_extra_state({k: v for k, v in state.items() if not k.startswith("__")})
        self._inputs_changed()
        if self._model is None and self._error is None and self._initialised:
            self._try(lambda: setattr(self, "_model", self._built_model()))

    # Serialised states (fmi2SerializeFMUstate) leave the model out; it is rebuilt on restore.
    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        plain = {k: v for k, v in state.items() if k != "__model"}
        if isinstance(plain.get("__x"), np.ndarray):
            plain["__x"] = plain["__x"].tolist()
        implicit = plain.get("__implicit")
        if isinstance(implicit, FrozenJacobianRosenbrock):   # as its Jacobian (exact in JSON); a state
            plain["__implicit"] = implicit.to_plain()         # read back from bytes holds that already
        return json.dumps(plain).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
        # never raises: pythonfmu makes any exception here fmi2Fatal and releases the instance's Python
        # objects (a host that frees it then, or goes on, crashes the process later). Bytes that are no
        # state of this FMU become a state that fmi2SetFMUstate refuses, with the reason.
        try:
            state = json.loads(bytes(data).decode("utf-8"))
            if isinstance(state, dict) and "__x" in state:
                return state
            reason = "it holds no state of this FMU"
        except Exception as exc:
            reason = f"{type(exc).__name__}: {printable(str(exc))[:200]}"
        return {"__broken": f"the serialised state cannot be read ({reason})"}

    def extra_state(self) -> dict[str, Any]:
        """Unit-specific internal state (keys without a leading '__')."""
        return {}

    def restore_extra_state(self, extra: dict[str, Any]) -> None:
        pass

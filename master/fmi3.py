""":class:`Fmi3CoSimulationUnit`: an FMI 3.0 co-simulation FMU as the master's unit.

The master speaks FMI 2.0's variable types (Real, Integer, Boolean, String, Enumeration; an SSP 1.0
connector's and parameter's types too); FMI 3.0 has a type per width. The unit reads its model
description in the master's terms (Float64 and Float32 are Real, the eight integer widths are
Integer) and makes each call in the FMU's own type, so an SSP binds, connects and records an FMI 3.0
FMU as it does an FMI 2.0 one, and a value that does not fit the FMU's width is refused by name. An
array variable (FMI 3.0 `Dimension`), a Binary or a Clock is the FMU's own: the master neither sets,
connects nor records it.

What FMI 3.0 changes in the life cycle, and how the unit meets it:

* no fmi3SetupExperiment: the start, stop and tolerance go to fmi3EnterInitializationMode;
* fmi3InstantiateCoSimulation without event mode and without early return (the master steps from
  communication point to communication point); the log callback is routed by the instance
  environment, as FMI 2.0's by the component environment (master.fmi_log), and its message is the
  text itself, not a printf format;
* fmi3DoStep says itself that the FMU wants to end the run (terminateSimulation): with fmi3OK or
  fmi3Discard that ends the run (:attr:`StepStatus.TERMINATE`); fmi3Discard without it is a step to
  be retried shorter (:attr:`StepStatus.DISCARD`);
* every get and set call carries the number of values as well as of value references.
"""
from __future__ import annotations

import copy
import math
import os
import time
from ctypes import (POINTER, byref, c_bool, c_char_p, c_double, c_float, c_int8, c_int16, c_int32, c_int64,
                    c_uint, c_uint8, c_uint16, c_uint32, c_uint64, c_void_p)
from types import SimpleNamespace
from typing import Any, Sequence

import numpy as np

from .fmi_log import fmi3_logger_callback
from .model_exchange import ModelExchangeUnit
from .unit_interface import MasterError, StepStatus, VariableInfo
from .units import _INIT, _INSTANTIATED, _SETUP, _STEP, FmuUnit, _noop

#: each FMI 3.0 variable type: the master's type, the C type of its values, the numpy type of a
#: buffer of them
_TYPES = {
    "Float64": ("Real", c_double, np.float64),
    "Float32": ("Real", c_float, np.float32),
    "Int8": ("Integer", c_int8, np.int8),
    "UInt8": ("Integer", c_uint8, np.uint8),
    "Int16": ("Integer", c_int16, np.int16),
    "UInt16": ("Integer", c_uint16, np.uint16),
    "Int32": ("Integer", c_int32, np.int32),
    "UInt32": ("Integer", c_uint32, np.uint32),
    "Int64": ("Integer", c_int64, np.int64),
    "UInt64": ("Integer", c_uint64, np.uint64),
    "Boolean": ("Boolean", c_bool, np.bool_),
    "String": ("String", c_char_p, None),
    "Enumeration": ("Enumeration", c_int64, np.int64),     # (moved by fmi3Get/SetInt64)
}


FLOAT32_MAX = float(np.finfo(np.float32).max)


def _call_type(fmi3_type: str) -> str:
    """The type in the name of the get/set functions that move a variable of `fmi3_type`."""
    return "Int64" if fmi3_type == "Enumeration" else fmi3_type


class _Group:
    """The variables of one FMI 3.0 type in a block: their value references, a C buffer of their
    values and its numpy view, and where they sit in the block's float64 buffer."""

    def __init__(self, unit: "Fmi3CoSimulationUnit", fmi3_type: str, positions: list[int], vrs: list[int]):
        _, ctype, dtype = _TYPES[fmi3_type]
        call = _call_type(fmi3_type)
        self.n = len(positions)
        self.pos = np.array(positions, dtype=np.intp)
        self.vr = (c_uint * self.n)(*vrs)
        self.c = (ctype * self.n)()
        self.np = np.frombuffer(self.c, dtype=dtype)
        self.get_name, self.set_name = f"fmi3Get{call}", f"fmi3Set{call}"
        self.get, self.set = unit._functions[self.get_name], unit._functions[self.set_name]
        self.boolean = fmi3_type == "Boolean"


class _Block3:
    """A list of variables mirrored in a float64 buffer, one FMI 3.0 call per type (one
    fmi3GetFloat64 straight into the buffer where all are Float64, the common case)."""

    def __init__(self, unit: "Fmi3CoSimulationUnit", names: Sequence[str], buf: np.ndarray, role: str):
        if buf.dtype != np.float64 or buf.ndim != 1 or not buf.flags.c_contiguous or len(buf) != len(names):
            raise MasterError(f"unit '{unit.name}': {role} buffer must be a contiguous float64 "
                              f"array of length {len(names)}")
        self.buf, self.n = buf, len(names)
        by_type: dict[str, tuple[list[int], list[int]]] = {}
        for i, name in enumerate(names):
            v = unit.variable(name)
            if v.type not in ("Real", "Integer", "Boolean", "Enumeration"):
                raise MasterError(f"unit '{unit.name}': variable '{name}' has type {unit.fmi3_type(name)}, "
                                  f"which cannot be used as a {role} signal (numeric scalars only)")
            positions, vrs = by_type.setdefault(unit.fmi3_type(name), ([], []))
            positions.append(i)
            vrs.append(v.value_reference)
        self.all_float64 = list(by_type) == ["Float64"]
        if self.all_float64:        # one call straight into the buffer: no group of its own
            self.vr = (c_uint * self.n)(*by_type["Float64"][1])
            self.ptr = buf.ctypes.data_as(POINTER(c_double))
        self.groups = [] if self.all_float64 else [_Group(unit, t, p, vr) for t, (p, vr) in by_type.items()]


class Fmi3CoSimulationUnit(FmuUnit):
    """An FMI 3.0 co-simulation FMU driven through fmpy's FMU3Slave (its C functions called directly)."""

    _fmpy_class = "FMU3Slave"
    _fn_name = dict(instantiate="fmi3InstantiateCoSimulation", get_state="fmi3GetFMUState",
                    set_state="fmi3SetFMUState", free_state="fmi3FreeFMUState", terminate="fmi3Terminate",
                    free="fmi3FreeInstance", fatal="fmi3Fatal")

    def __init__(self, *args, **kwargs):
        self._experiment = (0.0, None, None)
        # fmi3DoStep's out arguments, made once (the step is the hot path). lastSuccessfulTime is not
        # read: a step that ends short (fmi3Discard) is retried from the saved state or ends the run
        self._event_needed, self._terminate_asked = c_bool(False), c_bool(False)
        self._early_return, self._last_time = c_bool(False), c_double(0.0)
        self._step_out = tuple(byref(x) for x in (self._event_needed, self._terminate_asked,
                                                  self._early_return, self._last_time))
        super().__init__(*args, **kwargs)

    # -- what differs from FMI 2.0 -------------------------------------------------------
    @staticmethod
    def _check_version(md) -> None:
        if not md.fmiVersion.startswith("3."):
            raise MasterError(f"FMI version {md.fmiVersion!r}: this unit runs FMI 3.0 FMUs")

    def _in_master_terms(self, md):
        """A copy of the model description whose variables carry the master's types; the FMU's own
        are kept for the calls (fmi3_type)."""
        self._fmi3_types: dict[str, str] = {}
        md = copy.copy(md)
        variables = []
        for v in md.modelVariables:
            own = str(v.type)
            self._fmi3_types[v.name] = own
            v = copy.copy(v)
            if v.dimensions:
                v.type = f"{own} array"
            elif own in _TYPES:
                v.type = _TYPES[own][0]
            variables.append(v)
        md.modelVariables = variables
        return md

    def fmi3_type(self, name: str) -> str:
        """The variable's type in the FMU (Float32, UInt16, ...), where `variable(name).type` is the
        master's (Real, Integer, ...)."""
        self.variable(name)                 # (an unknown name: the master's error, with its suggestions)
        own = self._fmi3_types[name]
        return f"{own} array" if self._vars[name].type.endswith(" array") else own

    @staticmethod
    def _fmpy_module():
        import fmpy.fmi3
        return fmpy.fmi3

    def _instantiate(self, visible: bool, logging_on: bool) -> None:
        from fmpy.fmi3 import fmi3IntermediateUpdateCallback, fmi3ValueReference
        fmu = self._fmu
        self._log_callback = fmi3_logger_callback()
        self._intermediate_update = fmi3IntermediateUpdateCallback()     # (none: no intermediate update)
        self._no_intermediate = (fmi3ValueReference * 0)()
        resources = os.path.join(fmu.unzipDirectory, "resources") + os.path.sep
        fmu.component = fmu.fmi3InstantiateCoSimulation(
            self.name.encode("utf-8"), (self.model_description.guid or "").encode("utf-8"),
            resources.encode("utf-8"), visible, logging_on, False, False, self._no_intermediate, 0,
            c_void_p(self._env_id), self._log_callback, self._intermediate_update)
        if not fmu.component:
            raise MasterError("the FMU gave no instance")

    def _bind_functions(self, fn: dict) -> None:
        self._functions = fn
        self._c_doStep = fn["fmi3DoStep"]
        self._c_getFMUstate = fn[self._fn_name["get_state"]]
        self._c_setFMUstate = fn[self._fn_name["set_state"]]
        self._c_freeFMUstate = fn[self._fn_name["free_state"]]

    # -- values ---------------------------------------------------------------------------
    def _check_range(self, v: VariableInfo, value: Any) -> None:
        own = self._fmi3_types[v.name]
        if v.type in ("Integer", "Enumeration"):
            info = np.iinfo(_TYPES[own][2])
            if not info.min <= value <= info.max:
                raise ValueError(f"out of the range of the FMU's {own}, {info.min} to {info.max}")
        elif own == "Float32" and math.isfinite(value) and abs(value) > FLOAT32_MAX:   # (C would store an infinity)
            raise ValueError(f"out of the range of the FMU's Float32, +-{FLOAT32_MAX:.4g}")

    def _set_value(self, v: VariableInfo, value: Any) -> None:
        own = self._fmi3_types[v.name]
        _, ctype, _ = _TYPES[own]
        values = (ctype * 1)(value.encode("utf-8") if v.type == "String" else value)
        self._call(f"fmi3Set{_call_type(own)}", (c_uint * 1)(v.value_reference), 1, values, 1)

    def _get_value(self, v: VariableInfo) -> Any:
        own = self._fmi3_types[v.name]
        _, ctype, _ = _TYPES[own]
        out = (ctype * 1)()
        self._call(f"fmi3Get{_call_type(own)}", (c_uint * 1)(v.value_reference), 1, out, 1)
        if v.type == "String":
            return out[0].decode("utf-8") if out[0] is not None else ""
        return bool(out[0]) if v.type == "Boolean" else out[0]

    # -- life cycle -------------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        """Kept for fmi3EnterInitializationMode, which takes them (FMI 3.0 has no setup call)."""
        if self._state != _INSTANTIATED:
            raise MasterError(f"unit '{self.name}' has already been initialised or used; "
                              f"create a new unit for a new run")
        self._experiment = (float(start_time), stop_time, tolerance)
        self._state = _SETUP

    def enter_initialization_mode(self) -> None:
        start, stop, tolerance = self._experiment
        self._call("fmi3EnterInitializationMode", tolerance is not None,
                   0.0 if tolerance is None else float(tolerance), start,
                   stop is not None, 0.0 if stop is None else float(stop))
        self._state = _INIT

    def exit_initialization_mode(self) -> None:
        self._call("fmi3ExitInitializationMode")
        self._state = _STEP

    def do_step(self, t: float, h: float, no_set_state_prior: bool = True) -> StepStatus:
        mark = self._log_count
        t0 = time.perf_counter()
        status = self._c_doStep(self._comp, t, h, no_set_state_prior, *self._step_out)
        self.step_time += time.perf_counter() - t0
        self.step_calls += 1
        if status <= 1 and not self._terminate_asked.value:
            return StepStatus.OK
        return self._step_failed(status, mark)

    def _step_failed(self, status: int, mark: int) -> StepStatus:
        self._last_step_message = self._recent_messages(mark)
        if status <= 2 and self._terminate_asked.value:
            return StepStatus.TERMINATE
        if status == 2:
            return StepStatus.DISCARD
        if status >= 4:
            self._fatal = True
            return StepStatus.FATAL
        return StepStatus.ERROR

    # -- fast I/O (FmuUnit.bind_io with these blocks) ------------------------------------------
    _block_class = _Block3

    def _make_setter(self, b: _Block3):
        if b.n == 0:
            return _noop
        comp, unit = self._comp, self
        if b.all_float64:
            setFloat64, vr, n, ptr = self._functions["fmi3SetFloat64"], b.vr, b.n, b.ptr

            def set_inputs():
                st = setFloat64(comp, vr, n, ptr, n)
                if st > 1:
                    unit._io_failed("fmi3SetFloat64", st)
            return set_inputs

        def set_inputs_mixed():
            for g in b.groups:
                if g.boolean:
                    g.np[:] = b.buf[g.pos] != 0.0
                else:
                    g.np[:] = np.rint(b.buf[g.pos]) if g.np.dtype.kind in "iu" else b.buf[g.pos]
                unit._io_status(g.set_name, g.set(comp, g.vr, g.n, g.c, g.n))
        return set_inputs_mixed

    def _make_getter(self, b: _Block3, role: str):
        if b.n == 0:
            return _noop
        comp, unit = self._comp, self
        if b.all_float64:
            getFloat64, vr, n, ptr = self._functions["fmi3GetFloat64"], b.vr, b.n, b.ptr

            def get_values():
                st = getFloat64(comp, vr, n, ptr, n)
                if st > 1:
                    unit._io_failed("fmi3GetFloat64", st)
            return get_values

        def get_values_mixed():
            for g in b.groups:
                unit._io_status(g.get_name, g.get(comp, g.vr, g.n, g.c, g.n))
                b.buf[g.pos] = g.np
        return get_values_mixed




class Fmi3ModelExchangeUnit(ModelExchangeUnit, Fmi3CoSimulationUnit):
    """An FMI 3.0 model-exchange FMU, integrated by the unit over each co-simulation step as an FMI 2.0
    one is (master.model_exchange), its calls and values FMI 3.0's (Fmi3CoSimulationUnit's)."""

    _interface = "modelExchange"
    _interface_label = "model exchange"
    _fmpy_class = "FMU3Model"
    _flag_type = c_bool
    _fn_name = dict(Fmi3CoSimulationUnit._fn_name, instantiate="fmi3InstantiateModelExchange")
    #: FMI 2.0's model-exchange functions that FMI 3.0 names otherwise (the rest: fmi2 -> fmi3)
    _RENAMED = {"fmi2GetDerivatives": "fmi3GetContinuousStateDerivatives",
                "fmi2NewDiscreteStates": "fmi3UpdateDiscreteStates"}

    def _me_name(self, fname: str) -> str:
        return fname if fname.startswith("fmi3") else self._RENAMED.get(fname, "fmi3" + fname.removeprefix("fmi2"))

    def _instantiate(self, visible: bool, logging_on: bool) -> None:
        fmu = self._fmu
        self._log_callback = fmi3_logger_callback()
        resources = os.path.join(fmu.unzipDirectory, "resources") + os.path.sep
        fmu.component = fmu.fmi3InstantiateModelExchange(
            self.name.encode("utf-8"), (self.model_description.guid or "").encode("utf-8"),
            resources.encode("utf-8"), visible, logging_on, c_void_p(self._env_id), self._log_callback)
        if not fmu.component:
            raise MasterError("the FMU gave no instance")

    def _bind_functions(self, fn: dict) -> None:
        self._functions = fn
        self._c_doStep = None
        self._c_getFMUstate = fn[self._fn_name["get_state"]]
        self._c_setFMUstate = fn[self._fn_name["set_state"]]
        self._c_freeFMUstate = fn[self._fn_name["free_state"]]

    def _new_discrete_states(self):
        """fmi3UpdateDiscreteStates, said in FMI 2.0's event info's terms (the iteration is FMI 2.0's)."""
        need, terminate, nominals, values, defined = (c_bool(False) for _ in range(5))
        next_time = c_double(0.0)
        self._me("fmi2NewDiscreteStates", byref(need), byref(terminate), byref(nominals), byref(values),
                 byref(defined), byref(next_time))
        return SimpleNamespace(newDiscreteStatesNeeded=need.value, terminateSimulation=terminate.value,
                               nextEventTimeDefined=defined.value, nextEventTime=next_time.value)


__all__ = ["Fmi3CoSimulationUnit", "Fmi3ModelExchangeUnit"]

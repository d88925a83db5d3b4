""":class:`FmuUnit`: an FMI 2.0 co-simulation FMU loaded through fmpy, as the
:class:`~master.unit_interface.Unit` the master algorithms drive (that module states the
interface; the names are exported here too).

pythonfmu/fmpy facts this module works around (see also
/work/shared/reference/cosimulation.md):

* fmpy's ``addLoggerProxy`` formats the message with ``vsnprintf`` and keeps
  ONE process-wide target logger.  pythonfmu passes the Python message as the
  *format string*, so a ``%s`` in an FMU log message crashes the process
  (segfault) through the proxy, and with several units the last registered
  logger receives everybody's messages.  We therefore install our own ctypes
  logger directly (no proxy) and route messages by ``componentEnvironment``.
  Messages of FMUs that use printf-style arguments arrive unformatted.
* A pythonfmu instance that returned fmi2Fatal must not be called again, not
  even ``fmi2FreeInstance`` (it releases the instance's Python objects a
  second time, and the process segfaults later): :meth:`FmuUnit.terminate`
  and :meth:`FmuUnit.free` skip the calls and leak the instance.
* pythonfmu's ``fmi2GetFMUstate`` ignores a passed-in state to reuse and
  allocates a new one each time: every state must be freed.
* After ``do_step`` returns False, pythonfmu reports fmi2Discard and
  ``fmi2GetBooleanStatus(fmi2Terminated)`` is true: that is a request to end
  the run (:attr:`StepStatus.TERMINATE`).
* Crash at process exit: see master.pythonfmu_exit, whose workaround is registered with
  ``atexit`` as this module is imported.
"""
from __future__ import annotations

import logging
import os
import shutil
import tempfile
import time
import weakref
from collections import deque
from ctypes import POINTER, byref, c_char_p, c_double, c_int, c_uint, c_void_p
from typing import Any, Mapping, Sequence

import numpy as np

from .fmi_log import (MODEL_WARNING_CATEGORY, fmpy_call_logger, fmu_log, logger_callback, register_log_target,
                      say_model_warning, trace_fmi_calls, traced_functions, unregister_log_target)
from .pythonfmu_exit import neutralise_pythonfmu_exit_crash
from .unit_interface import (LogMessage, MasterError, StepStatus, Unit, UnitFailure,
                             UnknownVariableError, VariableInfo)

__all__ = [
    "MasterError",
    "UnknownVariableError",
    "UnitFailure",
    "StepStatus",
    "VariableInfo",
    "LogMessage",
    "Unit",
    "FmuUnit",
    "MODEL_WARNING_CATEGORY",
    "say_model_warning",
    "trace_fmi_calls",
    "neutralise_pythonfmu_exit_crash",
]


# ---------------------------------------------------------------------------
# FMI 2.0 co-simulation FMU through fmpy
# ---------------------------------------------------------------------------

# lifecycle states of FmuUnit
_INSTANTIATED, _SETUP, _INIT, _STEP, _TERMINATED, _FREED = range(6)


class _Block:
    """A list of variables mirrored in a float64 buffer; one FMI call per type.

    For an all-Real block the ctypes value pointer aliases the numpy buffer,
    so ``fmi2GetReal`` writes straight into it (no copies).  Integer/Boolean/
    Enumeration variables go through small ctypes buffers and are converted.
    """

    def __init__(self, unit: "FmuUnit", names: Sequence[str], buf: np.ndarray, role: str):
        if buf.dtype != np.float64 or buf.ndim != 1 or not buf.flags.c_contiguous or len(buf) != len(names):
            raise MasterError(f"unit '{unit.name}': {role} buffer must be a contiguous float64 "
                              f"array of length {len(names)}")
        self.buf = buf
        self.n = len(names)
        real_pos, real_vr, int_pos, int_vr, bool_pos, bool_vr = [], [], [], [], [], []
        for i, name in enumerate(names):
            v = unit.variable(name)
            if v.type == "Real":
                real_pos.append(i); real_vr.append(v.value_reference)
            elif v.type in ("Integer", "Enumeration"):
                int_pos.append(i); int_vr.append(v.value_reference)
            elif v.type == "Boolean":
                bool_pos.append(i); bool_vr.append(v.value_reference)
            else:
                raise MasterError(f"unit '{unit.name}': variable '{name}' has type {v.type}, "
                                  f"which cannot be used as a {role} signal (numeric types only)")
        self.all_real = len(real_pos) == self.n
        self.nr = len(real_pos)
        self.real_vr = (c_uint * max(1, self.nr))(*real_vr)
        if self.all_real:
            self.real_ptr = buf.ctypes.data_as(POINTER(c_double))
            self.real_np = buf
        else:
            self.real_c = (c_double * max(1, self.nr))()
            self.real_ptr = self.real_c
            self.real_np = np.frombuffer(self.real_c, dtype=np.float64)[: self.nr]
            self.real_pos = np.array(real_pos, dtype=np.intp)
        self.ni = len(int_pos)
        self.int_vr = (c_uint * max(1, self.ni))(*int_vr)
        self.int_c = (c_int * max(1, self.ni))()
        self.int_np = np.frombuffer(self.int_c, dtype=np.int32)[: self.ni]
        self.int_pos = np.array(int_pos, dtype=np.intp)
        self.nb = len(bool_pos)
        self.bool_vr = (c_uint * max(1, self.nb))(*bool_vr)
        self.bool_c = (c_int * max(1, self.nb))()
        self.bool_np = np.frombuffer(self.bool_c, dtype=np.int32)[: self.nb]
        self.bool_pos = np.array(bool_pos, dtype=np.intp)


def variable_unit(v) -> str | None:
    """A model variable's unit: its own, else its declared type's (FMI 2.0, which fmpy does not copy)."""
    return getattr(v, "unit", None) or getattr(getattr(v, "declaredType", None), "unit", None)


def _needed_on_this_platform(member: str) -> bool:
    """Whether an FMU's member is extracted here: all but other platforms' binaries (each of this
    project's FMUs carries a Windows DLL, a fifth of its bytes, that a Linux host never loads)."""
    from fmpy import platform, platform_tuple
    parts = member.split("/")
    return not (len(parts) > 2 and parts[0] == "binaries" and parts[1] not in (platform, platform_tuple))


def _check_binary_for_this_platform(path: str, model_identifier: str, fmi_version: str = "2.0") -> None:
    """A MasterError saying which platforms an FMU carries binaries for where this one's is missing
    (fmpy's own error names the scratch folder it unpacked into, gone when the user reads it). FMI 2.0
    names a platform's folder `linux64`, FMI 3.0 by its tuple, `x86_64-linux`."""
    import zipfile
    from fmpy import platform, platform_tuple, sharedLibraryExtension
    folder = platform_tuple if fmi_version.startswith("3.") else platform
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    except zipfile.BadZipFile:
        return                          # (fmpy's reading of it says what is wrong)
    if f"binaries/{folder}/{model_identifier}{sharedLibraryExtension}" in names:
        return
    carried = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                      and n.split("/")[1] and n.split("/")[2]})
    has_sources = any(n.startswith("sources/") and n.endswith((".c", ".cpp")) for n in names)
    what = (f"binaries for {', '.join(carried)} only" if carried else "no binaries") + (
        " and its C sources (this master does not compile an FMU)" if has_sources else "")
    raise MasterError(f"{path}: no binary for this platform ({folder}: binaries/{folder}/"
                      f"{model_identifier}{sharedLibraryExtension}); the FMU carries {what}")


def read_fmu_description(path: str):
    """An FMU's model description (fmpy's), refused in one line where it is neither FMI 2.0 nor 3.0."""
    from fmpy import read_model_description
    try:
        md = read_model_description(path, validate=False)
    except Exception as exc:
        raise MasterError(f"cannot read the model description of {path}: {exc}") from exc
    if not md.fmiVersion or not md.fmiVersion.startswith(("2.", "3.")):
        raise MasterError(f"{path}: FMI version {md.fmiVersion!r} (this master runs FMI 2.0 and FMI 3.0 FMUs)")
    return md


def open_fmu_unit(path: str | os.PathLike, instance_name: str | None = None, implementation: str | None = None,
                  **options) -> "FmuUnit":
    """The unit that runs an FMI 2.0 or 3.0 FMU: through the interface `implementation` names (an SSP
    component's: "CoSimulation", "ModelExchange", or "any"/None), where it is None or "any" through
    co-simulation if the FMU has it, else through model exchange, integrated by the unit
    (master.model_exchange; master.fmi3 for FMI 3.0). An interface asked for that the FMU lacks is
    refused saying so (model exchange asked of an FMI 2.0 FMU without it runs co-simulation, warned
    by the SSP's loader)."""
    md = read_fmu_description(os.fspath(path)) if os.path.isfile(path) else None
    if md is not None and md.fmiVersion.startswith("3."):
        from .fmi3 import Fmi3CoSimulationUnit, Fmi3ModelExchangeUnit
        if md.coSimulation is None and md.modelExchange is None:
            raise MasterError(f"{os.fspath(path)}: an FMI 3.0 FMU runs here through co-simulation or model "
                              f"exchange; it offers " + ("scheduled execution only" if md.scheduledExecution
                                                         else "neither"))
        if md.modelExchange is not None and (implementation == "ModelExchange" or (
                md.coSimulation is None and implementation != "CoSimulation")):
            return Fmi3ModelExchangeUnit(path, instance_name, model_description=md, **options)
        return Fmi3CoSimulationUnit(path, instance_name, model_description=md, **options)
    exchange = md is not None and md.modelExchange is not None and (
        implementation == "ModelExchange" or (implementation in (None, "any") and md.coSimulation is None))
    if exchange:
        from .model_exchange import ModelExchangeUnit
        return ModelExchangeUnit(path, instance_name, model_description=md, **options)
    return FmuUnit(path, instance_name, model_description=md, **options)


class FmuUnit(Unit):
    """An FMI 2.0 co-simulation FMU (e.g. built by pythonfmu) driven through fmpy.

    Parameters
    ----------
    path:
        The ``.fmu`` file.  It is extracted once into a temporary directory that
        :meth:`free` / :meth:`close` removes (also at interpreter exit).
    instance_name:
        Instance name passed to fmi2Instantiate and used in messages
        (default: the model identifier).
    logging_on:
        Passed to fmi2Instantiate; pythonfmu only forwards log messages if true.
    feedthrough:
        Override the direct-feedthrough flag.  By default it is False only if
        the model structure declares dependencies for every output and none of
        them is an input (pythonfmu declares none, so its FMUs count as
        feedthrough).
    max_messages:
        How many log messages to keep (oldest are dropped).
    """

    #: the model description's element this class runs the FMU through, and fmpy's class for it
    _interface = "coSimulation"
    _interface_label = "co-simulation"
    _fmpy_class = "FMU2Slave"

    def __init__(self, path: str | os.PathLike, instance_name: str | None = None, *,
                 logging_on: bool = True, feedthrough: bool | None = None,
                 max_messages: int = 1000, visible: bool = False, model_description=None):
        self.path = os.fspath(path)
        self._state = _FREED
        self._fatal = False
        # what the master set before initialization mode, where an FMU may not be asked (get())
        self._set_before_initialisation: dict[str, Any] = {}
        self._fmu = None
        self._tmpdir = None
        self.messages: deque[LogMessage] = deque(maxlen=max_messages)
        self._log_count = 0
        self._last_step_message = ""
        self.step_time = 0.0
        self.step_calls = 0
        if not os.path.isfile(self.path):
            raise MasterError(f"FMU file not found: {self.path}")
        md = model_description or read_fmu_description(self.path)
        self._check_version(md)
        md = self._in_master_terms(md)
        interface = getattr(md, self._interface)
        if interface is None:
            raise MasterError(f"{self.path}: the FMU does not support {self._interface_label}")
        self.model_description = md
        self.model_identifier = interface.modelIdentifier
        self.name = instance_name or self.model_identifier
        self._can_state = bool(interface.canGetAndSetFMUstate)
        # (a model-exchange FMU is integrated by its unit, so any step suits it)
        self.can_handle_variable_step = bool(getattr(interface, "canHandleVariableCommunicationStepSize", True))

        vars_: dict[str, VariableInfo] = {}
        for v in md.modelVariables:
            vars_[v.name] = VariableInfo(
                name=v.name, value_reference=int(v.valueReference), type=str(v.type),
                causality=str(v.causality), variability=str(v.variability),
                initial=None if v.initial is None else str(v.initial), start=v.start,
                unit=variable_unit(v), description=v.description,
                nominal=None if getattr(v, "nominal", None) is None else float(v.nominal))
        self._vars = vars_
        if feedthrough is None:
            feedthrough = True
            outs = list(md.outputs)
            if outs and all(u.dependencies is not None for u in outs):
                feedthrough = any(dep.causality == "input" for u in outs for dep in u.dependencies)
        self.feedthrough = bool(feedthrough)
        _check_binary_for_this_platform(self.path, self.model_identifier, md.fmiVersion)

        # extract once
        self._tmpdir = tempfile.mkdtemp(prefix=f"cosim_{self.model_identifier}_")
        self._cleanup = weakref.finalize(self, shutil.rmtree, self._tmpdir, True)
        try:
            from fmpy import extract

            extract(self.path, self._tmpdir, include=_needed_on_this_platform)
            self._fmu = getattr(self._fmpy_module(), self._fmpy_class)(
                guid=md.guid, unzipDirectory=self._tmpdir, modelIdentifier=self.model_identifier,
                instanceName=self.name, fmiCallLogger=fmpy_call_logger(self.name))
        except Exception as exc:
            self._cleanup()
            # named by the FMU's member, not the scratch folder, which is gone when the user reads it
            said = str(exc).replace(self._tmpdir + os.sep, "")
            if "undefined symbol" in said:
                said += f" (a function of {self._interface_label}, which its model description declares)"
            raise MasterError(f"cannot load the binary of {self.path}: {said}") from exc

        self._env_id = register_log_target(self)
        try:
            self._instantiate(visible, logging_on)
        except Exception as exc:
            msg = self._recent_messages()
            try:
                self._fmu.freeLibrary()
            except Exception:
                pass
            self._cleanup()
            raise MasterError(f"unit '{self.name}': {self._fn_name['instantiate']} failed ({exc})"
                              + (f": {msg}" if msg else "")) from exc
        self._state = _INSTANTIATED
        fn = self._traced = traced_functions(self.name, self._fmu._functions)
        self._comp = self._fmu.component
        self._bind_functions(fn)
        self._in = self._out = self._ext = None

    # -- what differs between FMI versions (master.fmi3 overrides these) ----------
    #: the FMI functions by what they do, for messages and the calls made by name
    _fn_name = dict(instantiate="fmi2Instantiate", get_state="fmi2GetFMUstate", set_state="fmi2SetFMUstate",
                    free_state="fmi2FreeFMUstate", terminate="fmi2Terminate", free="fmi2FreeInstance",
                    fatal="fmi2Fatal")

    @staticmethod
    def _check_version(md) -> None:
        if not md.fmiVersion.startswith("2."):
            raise MasterError(f"FMI version {md.fmiVersion!r}: this unit runs FMI 2.0 FMUs "
                              f"(master.units.open_fmu_unit chooses the unit for a version)")

    def _in_master_terms(self, md):
        """The model description as the master reads it (FMI 2.0's variable types are the master's)."""
        return md

    @staticmethod
    def _fmpy_module():
        import fmpy.fmi2
        return fmpy.fmi2

    def _instantiate(self, visible: bool, logging_on: bool) -> None:
        from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions
        from fmpy import calloc, free
        cb = fmi2CallbackFunctions()
        cb.logger = logger_callback()  # directly, NOT through fmpy's addLoggerProxy (see module doc)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        cb.componentEnvironment = self._env_id
        self._callbacks = cb
        self._fmu.instantiate(visible=visible, callbacks=cb, loggingOn=logging_on)

    def _bind_functions(self, fn: dict) -> None:
        self._c_doStep = fn.get("fmi2DoStep")
        self._c_getReal = fn["fmi2GetReal"]
        self._c_setReal = fn["fmi2SetReal"]
        self._c_getInteger = fn["fmi2GetInteger"]
        self._c_setInteger = fn["fmi2SetInteger"]
        self._c_getBoolean = fn["fmi2GetBoolean"]
        self._c_setBoolean = fn["fmi2SetBoolean"]
        self._c_getBooleanStatus = fn.get("fmi2GetBooleanStatus")
        self._c_getFMUstate = fn[self._fn_name["get_state"]]
        self._c_setFMUstate = fn[self._fn_name["set_state"]]
        self._c_freeFMUstate = fn[self._fn_name["free_state"]]

    # -- logging ------------------------------------------------------------
    def _on_log(self, status: int, category: str, message: str) -> None:
        self.messages.append(LogMessage(status, category, message))
        self._log_count += 1
        if category == MODEL_WARNING_CATEGORY:
            say_model_warning(message.removeprefix(f"{self.name}: "), self.name)
            return
        fmu_log.log(logging.DEBUG if status == 0 else (logging.WARNING if status == 1 else logging.ERROR),
                    "%s [%s] %s", self.name, category, message)

    def _messages_since(self, mark: int) -> list[LogMessage]:
        n = min(self._log_count - mark, len(self.messages))
        return list(self.messages)[len(self.messages) - n:] if n > 0 else []

    def _recent_messages(self, mark: int | None = None) -> str:
        msgs = self._messages_since(mark) if mark is not None else list(self.messages)[-3:]
        # prefer warnings and worse
        bad = [m for m in msgs if m.status >= 1] or msgs
        return " | ".join(m.message for m in bad)

    @property
    def last_step_message(self) -> str:
        return self._last_step_message

    # -- introspection --------------------------------------------------------
    @property
    def variables(self) -> Mapping[str, VariableInfo]:
        return self._vars

    @property
    def can_get_set_state(self) -> bool:
        return self._can_state

    def __repr__(self) -> str:
        return f"FmuUnit({self.name!r}, {os.path.basename(self.path)!r})"

    # -- checked slow-path calls ----------------------------------------------
    def _require_alive(self, what: str) -> None:
        if self._state == _FREED:
            raise MasterError(f"unit '{self.name}': {what} after the instance was freed")
        if self._fatal:
            raise MasterError(f"unit '{self.name}': {what} after an {self._fn_name['fatal']} error")

    def _check(self, fname: str, status: int, mark: int) -> None:
        if status > 1:
            if status >= 4:
                self._fatal = True
            raise UnitFailure(self.name, fname, status, self._recent_messages(mark))

    def _call(self, fname: str, *args) -> int:
        """Call an FMI function of this instance with a status check."""
        self._require_alive(fname)
        mark = self._log_count
        f = self._fmu._functions[fname]
        status = f(self._comp, *args)
        self._check(fname, status, mark)
        return status

    def set(self, name: str, value: Any) -> None:
        v = self.variable(name)
        if v.variability == "constant":
            raise MasterError(f"unit '{self.name}': variable '{name}' is a constant and cannot be set")
        if v.causality not in ("parameter", "input") and v.initial not in ("exact", "approx"):
            raise MasterError(f"unit '{self.name}': variable '{name}' (causality {v.causality}) "
                              f"cannot be set")
        try:
            value = _as_type(v.type, value)
            self._check_range(v, value)
        except (TypeError, ValueError) as exc:
            raise MasterError(f"unit '{self.name}': invalid value {value!r} for {v.type} "
                              f"variable '{name}' ({exc})") from None
        self._set_value(v, value)
        if self._state in (_INSTANTIATED, _SETUP):
            self._set_before_initialisation[name] = value

    def _check_range(self, v: VariableInfo, value: Any) -> None:
        """ValueError where `value` does not fit the variable's type in the FMU (FMI 2.0's Integer is
        a C int)."""
        if v.type in ("Integer", "Enumeration") and not -2**31 <= value < 2**31:
            raise ValueError("out of the range of a 32-bit Integer")

    def _set_value(self, v: VariableInfo, value: Any) -> None:
        vr = (c_uint * 1)(v.value_reference)
        if v.type == "Real":
            self._call("fmi2SetReal", vr, 1, (c_double * 1)(value))
        elif v.type in ("Integer", "Enumeration"):
            self._call("fmi2SetInteger", vr, 1, (c_int * 1)(value))
        elif v.type == "Boolean":
            self._call("fmi2SetBoolean", vr, 1, (c_int * 1)(1 if value else 0))
        else:
            self._call("fmi2SetString", vr, 1, (c_char_p * 1)(value.encode("utf-8")))

    def get(self, name: str) -> Any:
        v = self.variable(name)
        if v.type not in ("Real", "Integer", "Enumeration", "Boolean", "String"):
            raise MasterError(f"unit '{self.name}': variable '{name}' has type {v.type}, which this master "
                              f"does not read")
        if self._state in (_INSTANTIATED, _SETUP):
            return self._value_before_initialisation(v)
        return self._get_value(v)

    def _get_value(self, v: VariableInfo) -> Any:
        vr = (c_uint * 1)(v.value_reference)
        if v.type == "Real":
            out = (c_double * 1)()
            self._call("fmi2GetReal", vr, 1, out)
            return out[0]
        if v.type in ("Integer", "Enumeration"):
            out = (c_int * 1)()
            self._call("fmi2GetInteger", vr, 1, out)
            return out[0]
        if v.type == "Boolean":
            out = (c_int * 1)()
            self._call("fmi2GetBoolean", vr, 1, out)
            return bool(out[0])
        out = (c_char_p * 1)()
        self._call("fmi2GetString", vr, 1, out)
        return out[0].decode("utf-8") if out[0] is not None else ""

    def _value_before_initialisation(self, v: VariableInfo) -> Any:
        """A variable's value before initialization mode, where an FMU gives none (FMI 2.0 4.2.4): the
        one the master set, else the model description's start value. A calculated one has none yet."""
        if v.name in self._set_before_initialisation:
            return self._set_before_initialisation[v.name]
        if v.start is None:
            raise MasterError(f"unit '{self.name}': variable '{v.name}' ({v.causality}) has no value before "
                              f"initialization mode: the unit calculates it as it initialises (FMI 2.0 4.2.4)")
        text = str(v.start)
        if v.type == "Real":
            return float(text)
        if v.type in ("Integer", "Enumeration"):
            return int(text)
        if v.type == "Boolean":
            return text.strip().lower() in ("true", "1")
        return text

    # -- life cycle -------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        if self._state != _INSTANTIATED:
            raise MasterError(f"unit '{self.name}' has already been initialised or used; "
                              f"create a new FmuUnit for a new run")
        self._call("fmi2SetupExperiment", 0 if tolerance is None else 1,
                   0.0 if tolerance is None else float(tolerance), float(start_time),
                   0 if stop_time is None else 1, 0.0 if stop_time is None else float(stop_time))
        self._state = _SETUP

    def enter_initialization_mode(self) -> None:
        self._call("fmi2EnterInitializationMode")
        self._state = _INIT

    def exit_initialization_mode(self) -> None:
        self._call("fmi2ExitInitializationMode")
        self._state = _STEP

    def do_step(self, t: float, h: float, no_set_state_prior: bool = True) -> StepStatus:
        mark = self._log_count
        t0 = time.perf_counter()
        status = self._c_doStep(self._comp, t, h, no_set_state_prior)
        self.step_time += time.perf_counter() - t0
        self.step_calls += 1
        if status <= 1:
            return StepStatus.OK
        return self._step_failed(status, mark)

    def _step_failed(self, status: int, mark: int) -> StepStatus:
        self._last_step_message = self._recent_messages(mark)
        if status == 2:
            flag = c_int(0)
            try:
                st = self._c_getBooleanStatus(self._comp, 3, byref(flag))  # fmi2Terminated
            except Exception:  # pragma: no cover
                st = 3
            # FMUs that cannot tell (status call unsupported) asked to stop as well
            if st > 1 or flag.value:
                return StepStatus.TERMINATE
            return StepStatus.DISCARD
        if status >= 4:
            self._fatal = True
            return StepStatus.FATAL
        return StepStatus.ERROR

    # state functions: per-step hot path of the adaptive master (direct calls)
    def get_state(self) -> c_void_p:
        if not self._can_state:
            raise MasterError(f"unit '{self.name}' cannot get/set its FMU state "
                              f"(canGetAndSetFMUstate=false; build pythonfmu FMUs with --handle-state)")
        if self._fatal or self._state == _FREED:
            self._require_alive(self._fn_name["get_state"])
        state = c_void_p()
        mark = self._log_count
        st = self._c_getFMUstate(self._comp, byref(state))
        if st > 1:
            self._check(self._fn_name["get_state"], st, mark)
        return state

    def set_state(self, state: c_void_p) -> None:
        if self._fatal or self._state == _FREED:
            self._require_alive(self._fn_name["set_state"])
        mark = self._log_count
        st = self._c_setFMUstate(self._comp, state)
        if st > 1:
            self._check(self._fn_name["set_state"], st, mark)

    def free_state(self, state: c_void_p) -> None:
        if state is None or self._state == _FREED or self._fatal:
            return
        if state.value:
            self._c_freeFMUstate(self._comp, byref(state))

    def terminate(self) -> None:
        """fmi2Terminate if the instance was initialised; errors are only logged."""
        if self._state in (_INIT, _STEP) and not self._fatal:
            name = self._fn_name["terminate"]
            try:
                status = self._fmu._functions[name](self._comp)
                if status > 1:
                    self._on_log(status, "master", f"{name} failed")
            except Exception as exc:  # pragma: no cover
                self._on_log(3, "master", f"{name} raised {exc!r}")
            self._state = _TERMINATED

    def free(self) -> None:
        """fmi2FreeInstance, unload the library, remove the extracted files. Idempotent.

        After an fmi2Fatal the instance is deliberately leaked: pythonfmu 0.7.0
        already released its Python objects when the exception was caught and
        fmi2FreeInstance would release them a second time (the destructor does
        not null the pointers), corrupting reference counts; the process then
        crashes later, e.g. at the next instantiation of the same FMU.
        """
        if self._state != _FREED and self._fmu is not None:
            self._state = _FREED
            if not self._fatal:
                try:
                    getattr(self._fmu, self._fn_name["free"])(self._comp)
                except Exception:  # pragma: no cover
                    pass
            # pythonfmu exit-crash workaround (module docstring): no live instance
            # of this unit's private copy of the binary references the static now
            fin = getattr(self._fmu.dll, "finalizePythonInterpreter", None) \
                if hasattr(self._fmu, "dll") else None
            if fin is not None:
                try:
                    fin.restype = None
                    fin.argtypes = []
                    fin()
                except Exception:  # pragma: no cover
                    pass
            if not self._fatal:
                try:
                    self._fmu.freeLibrary()
                except Exception:  # pragma: no cover
                    pass
        self._state = _FREED
        self.set_inputs = self.get_outputs = self.get_extras = _freed_io
        unregister_log_target(getattr(self, "_env_id", -1))
        if self._tmpdir is not None:
            self._cleanup()

    @property
    def freed(self) -> bool:
        return self._state == _FREED

    @property
    def failed_fatally(self) -> bool:
        return self._fatal

    # -- fast I/O -------------------------------------------------------------
    # bind_io replaces these three by closures stored on the instance.
    def set_inputs(self) -> None:
        pass

    def get_outputs(self) -> None:
        pass

    def get_extras(self) -> None:
        pass

    _block_class = _Block    # (how a buffer's variables are moved: one FMI call per type of the version)

    def bind_io(self, inputs: Sequence[str], outputs: Sequence[str], extras: Sequence[str],
                u: np.ndarray, y: np.ndarray, x: np.ndarray) -> None:
        for name in inputs:
            v = self.variable(name)
            if v.causality != "input":
                raise MasterError(f"unit '{self.name}': variable '{name}' is not an input "
                                  f"(causality {v.causality})")
        block = self._block_class
        self._in = block(self, inputs, u, "input")
        self._out = block(self, outputs, y, "output")
        self._ext = block(self, extras, x, "recorded")
        self.set_inputs = self._make_setter(self._in)
        self.get_outputs = self._make_getter(self._out, "output")
        self.get_extras = self._make_getter(self._ext, "recorded")

    def _make_setter(self, b: _Block):
        if b.n == 0:
            return _noop
        comp, setReal, unit = self._comp, self._c_setReal, self
        vr, n, ptr = b.real_vr, b.nr, b.real_ptr
        if b.all_real:
            def set_inputs():
                st = setReal(comp, vr, n, ptr)
                if st > 1:
                    unit._io_failed("fmi2SetReal", st)
            return set_inputs

        def set_inputs_mixed():
            if b.nr:
                np.take(b.buf, b.real_pos, out=b.real_np)
                unit._io_status("fmi2SetReal", setReal(comp, vr, n, ptr))
            if b.ni:
                b.int_np[:] = np.rint(b.buf[b.int_pos])
                unit._io_status("fmi2SetInteger", unit._c_setInteger(comp, b.int_vr, b.ni, b.int_c))
            if b.nb:
                b.bool_np[:] = b.buf[b.bool_pos] != 0.0
                unit._io_status("fmi2SetBoolean", unit._c_setBoolean(comp, b.bool_vr, b.nb, b.bool_c))
        return set_inputs_mixed

    def _make_getter(self, b: _Block, role: str):
        if b.n == 0:
            return _noop
        comp, getReal, unit = self._comp, self._c_getReal, self
        vr, n, ptr = b.real_vr, b.nr, b.real_ptr
        if b.all_real:
            def get_values():
                st = getReal(comp, vr, n, ptr)
                if st > 1:
                    unit._io_failed("fmi2GetReal", st)
            return get_values

        def get_values_mixed():
            if b.nr:
                unit._io_status("fmi2GetReal", getReal(comp, vr, n, ptr))
                b.buf[b.real_pos] = b.real_np
            if b.ni:
                unit._io_status("fmi2GetInteger", unit._c_getInteger(comp, b.int_vr, b.ni, b.int_c))
                b.buf[b.int_pos] = b.int_np
            if b.nb:
                unit._io_status("fmi2GetBoolean", unit._c_getBoolean(comp, b.bool_vr, b.nb, b.bool_c))
                b.buf[b.bool_pos] = b.bool_np != 0
        return get_values_mixed

    def _io_status(self, fname: str, status: int) -> None:
        if status > 1:
            self._io_failed(fname, status)

    def _io_failed(self, fname: str, status: int) -> None:
        if status >= 4:
            self._fatal = True
        raise UnitFailure(self.name, fname, status, self._recent_messages())


def _as_type(typ: str, value: Any) -> Any:
    """`value` as a Python value of the master's variable type `typ`; ValueError where it is none."""
    if typ == "Real":
        return float(value)
    if typ in ("Integer", "Enumeration"):
        if isinstance(value, float) and not float(value).is_integer():
            raise ValueError("not an integer")
        return int(value)
    if typ == "Boolean":
        if isinstance(value, str):
            low = value.strip().lower()
            if low not in ("true", "false", "1", "0"):
                raise ValueError("not a boolean")
            value = low in ("true", "1")
        return bool(value)
    if typ == "String":
        return str(value)
    raise ValueError(f"this master does not set a variable of type {typ}")


def _noop() -> None:
    return None


def _freed_io() -> None:
    raise MasterError("unit I/O after the instance was freed")

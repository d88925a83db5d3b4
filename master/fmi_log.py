"""The FMUs' log messages and the FMI call trace: the one logger callback every FmuUnit gives its
FMU, routing each message to its unit by ``componentEnvironment`` (fmpy's ``addLoggerProxy``
cannot: master.units says why), the model warnings said once, and `trace_fmi_calls`."""
from __future__ import annotations

import logging
import weakref
from typing import TYPE_CHECKING

from .unit_interface import STATUS_LABEL

if TYPE_CHECKING:
    from .units import FmuUnit

fmu_log = logging.getLogger("caravan_cosim.fmu")      # the FMUs' own log messages
# An FMU's warnings about its settings, in the log category the project's FMUs declare for them in
# their model descriptions: shown as the master's own warnings, not among the FMUs' chatter
MODEL_WARNING_CATEGORY = "logModelWarning"
_model_log = logging.getLogger("caravan_cosim.model")
_MODEL_WARNINGS_SAID: set[str] = set()


def say_model_warning(text: str, unit: str | None = None) -> None:
    """A model's warning about its settings, once per process: the same text from another instance
    of the unit, or from the physics built in this process (an analysis), is not said again."""
    if text in _MODEL_WARNINGS_SAID:
        return
    _MODEL_WARNINGS_SAID.add(text)
    _model_log.warning("%s", f"{unit}: {text}" if unit else text)
_fmi_log = logging.getLogger("caravan_cosim.fmi")     # the FMI call trace (trace_fmi_calls)
_TRACE_FMI_CALLS = [False]


def _traced(unit: str, fname: str, f):
    """The raw FMI function `f` with every call logged (the master calls most of them directly)."""
    def listed(vals):
        return "[" + ", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in vals[:12]) + \
            (", ...]" if len(vals) > 12 else "]")

    def shown(a, n):
        if hasattr(a, "_length_"):                   # a ctypes array: its values (after the call)
            return listed(list(a))
        if hasattr(a, "contents") and isinstance(n, int):   # a value pointer after its count
            try:
                return listed([a[i] for i in range(n)])
            except (ValueError, TypeError):
                return "<pointer>"
        return repr(getattr(a, "value", a))

    def call(*args):
        status = f(*args)
        rest = args[1:]
        _fmi_log.debug("%s: %s(%s) -> %s", unit, fname,
                       ", ".join(shown(a, rest[i - 1] if i else None) for i, a in enumerate(rest)), status)
        return status
    return call


def trace_fmi_calls(on: bool = True) -> None:
    """Log every FMI call of FMUs loaded from now on at DEBUG on 'caravan_cosim.fmi' (fmpy's call logger)."""
    _TRACE_FMI_CALLS[0] = bool(on)


# componentEnvironment id -> unit (weak), for the shared logger callback
_LOG_TARGETS: "weakref.WeakValueDictionary[int, FmuUnit]" = weakref.WeakValueDictionary()
_NEXT_ENV_ID = [1]


def _dispatch_log(env, instance_name, status, category, message, printf_format=True):  # C callback: never raise
    try:
        unit = _LOG_TARGETS.get(int(env or 0))
        # FMI 2.0's message is a printf format (2.1.5), read here as text: a literal '%' is '%%';
        # FMI 3.0's is the text itself
        msg = message.decode("utf-8", "replace") if message else ""
        if printf_format:
            msg = msg.replace("%%", "%")
        cat = category.decode("utf-8", "replace") if category else ""
        if unit is not None:
            unit._on_log(int(status), cat, msg)
        else:  # someone else's FMU using our callback: print like fmpy does
            label = STATUS_LABEL.get(int(status), str(status))
            name = instance_name.decode("utf-8", "replace") if instance_name else "?"
            fmu_log.warning("[%s] %s: %s", label, name, msg)
    except Exception:  # pragma: no cover - must never propagate into C
        pass


_LOGGER_CALLBACK = {}  # the ctypes callback object of each FMI version, kept alive for the process lifetime


def logger_callback():
    """The one ctypes logger callback every FmuUnit gives its FMU (messages routed by componentEnvironment)."""
    if "fmi2" not in _LOGGER_CALLBACK:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _LOGGER_CALLBACK["fmi2"] = fmi2CallbackLoggerTYPE(_dispatch_log)
    return _LOGGER_CALLBACK["fmi2"]


def fmi3_logger_callback():
    """The one ctypes fmi3LogMessageCallback every FMI 3.0 unit gives its FMU (routed by its
    instanceEnvironment, as FMI 2.0's are by componentEnvironment)."""
    if "fmi3" not in _LOGGER_CALLBACK:
        from fmpy.fmi3 import fmi3LogMessageCallback

        _LOGGER_CALLBACK["fmi3"] = fmi3LogMessageCallback(
            lambda env, status, category, message: _dispatch_log(env, None, status, category, message, False))
    return _LOGGER_CALLBACK["fmi3"]


def register_log_target(unit: "FmuUnit") -> int:
    """The componentEnvironment under which `unit`'s FMU reports to logger_callback (held weakly)."""
    env_id = _NEXT_ENV_ID[0]
    _NEXT_ENV_ID[0] += 1
    _LOG_TARGETS[env_id] = unit
    return env_id


def unregister_log_target(env_id: int) -> None:
    _LOG_TARGETS.pop(env_id, None)


def fmpy_call_logger(unit: str):
    """fmpy's fmiCallLogger for a unit's FMU: its calls at DEBUG when tracing is on, else None."""
    return (lambda msg: _fmi_log.debug("%s: %s", unit, msg)) if _TRACE_FMI_CALLS[0] else None


def traced_functions(unit: str, functions: dict) -> dict:
    """The raw FMI functions the master calls directly, each logged when tracing is on."""
    return {k: _traced(unit, k, f) for k, f in functions.items()} if _TRACE_FMI_CALLS[0] else functions

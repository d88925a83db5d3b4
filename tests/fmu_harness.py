"""A thin fmpy harness for FMU tests: instantiate, set, step, collect log messages."""
from __future__ import annotations

import atexit
import shutil
import tempfile

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from ctypes import byref, c_char_p, c_double, c_int, c_uint

from fmpy import calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)


# Every FMU a test process extracts goes under one folder, removed when the process
# ends: Python FMUs in one process share imported modules, which may load files from
# an FMU's folder after that FMU is freed, so no folder can go earlier.
_EXTRACTED = tempfile.mkdtemp(prefix="fmutest_")
atexit.register(shutil.rmtree, _EXTRACTED, True)


class FmuHandle:
    def __init__(self, path, instance_name):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path), unzipdir=tempfile.mkdtemp(dir=_EXTRACTED))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.messages: list[str] = []
        self.categories: list[str] = []      # each message's log category, beside it

        def logger(component, instance, status, category, message):
            self.messages.append(message.decode(errors="replace"))
            self.categories.append(category.decode(errors="replace") if category else "")

        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(callbacks))
        except Exception:
            pass
        self._callbacks = callbacks   # keep alive while the FMU lives
        self.fmu.instantiate(loggingOn=True, callbacks=callbacks)

    def set(self, **values):
        for name, value in values.items():
            if self.types[name] == "String":
                self.fmu.setString([self.vr[name]], [value])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def init(self, t0=0.0, **values):
        self.set(**values)
        self.fmu.setupExperiment(startTime=t0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def init_status(self, t0=0.0, **values) -> int:
        """init, returning fmi2ExitInitializationMode's status (0 fmi2OK, 3 fmi2Error) instead of raising."""
        try:
            self.init(t0, **values)
            return 0
        except FMICallException as exc:
            return exc.status

    _C_TYPES = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p}

    def get_status(self, kind: str, vrs) -> tuple[int, list]:
        """fmi2Get<kind> called directly: (its status, the values it wrote), never raising."""
        values = (self._C_TYPES[kind] * len(vrs))()
        status = getattr(self.fmu.dll, f"fmi2Get{kind}")(self.fmu.component, (c_uint * len(vrs))(*vrs),
                                                         len(vrs), values)
        return status, list(values)

    def set_real_status(self, vrs, values) -> int:
        """fmi2SetReal called directly: its status, never raising."""
        return self.fmu.dll.fmi2SetReal(self.fmu.component, (c_uint * len(vrs))(*vrs), len(vrs),
                                        (c_double * len(vrs))(*values))

    def step(self, t, h):
        """doStep; returns True on ok, False on discard/error (the message is in self.messages)."""
        try:
            self.fmu.doStep(t, h)
            return True
        except FMICallException:
            return False

    def close(self):
        try:
            self.fmu.terminate()
        except FMICallException:
            pass
        self.fmu.freeInstance()

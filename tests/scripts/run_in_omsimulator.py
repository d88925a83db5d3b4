"""Run an .ssp in OMSimulator's Python API (its SSP reader and master), for tests/test_external_hosts.py.

    python run_in_omsimulator.py SSP STOP STEP RESULT.csv [component.name=value ...]

Needs OMSimulator's Python package and library on PYTHONPATH and LD_LIBRARY_PATH (its install's
lib folder). Each value is set as its variable's type (a String stays text: OMSimulator's SSP import
of a String start value goes through this API, where its command line drops them)."""
import ctypes
import sys

from OMSimulator import SSP, CRef
from OMSimulator import capi as _capi
from OMSimulator.capi import Status

_set_string = type(_capi.Capi).setString


def _set_string_as_bytes(self, cref, value):
    """(OMSimulator before 2026 passed the value as a str where ctypes wants bytes.)"""
    try:
        return _set_string(self, cref, value)
    except ctypes.ArgumentError:
        return Status(self.obj.oms_setString(cref.encode(), value.encode()))


type(_capi.Capi).setString = _set_string_as_bytes


def main(argv):
    ssp, stop, step, result, *settings = argv
    model = SSP(ssp)
    root = model.activeVariant.system.name
    inst = model.instantiate()
    for item in settings:
        key, value = item.split("=", 1)
        component, name = key.split(".", 1)
        inst.setValue(CRef(root, component, name), value)
    inst.setResultFile(result)
    inst.setStopTime(float(stop))
    inst.setFixedStepSize(float(step))
    inst.initialize()
    inst.simulate()
    inst.terminate()
    inst.delete()


if __name__ == "__main__":
    main(sys.argv[1:])

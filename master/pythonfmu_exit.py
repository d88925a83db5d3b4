"""pythonfmu's crash at process exit, and its workaround.

The pythonfmu 0.7.0 binary keeps a namespace-scope
``std::shared_ptr<PyState>`` and also resets it from an ELF destructor
(``finalizePythonInterpreter``).  At exit the static destructor runs first,
then the ELF destructor releases the already destroyed pointer again: a
double free that valgrind shows as an invalid read in
``finalizePythonInterpreter`` and that aborts the process now and then
("corrupted double-linked list", exit code 134) *after* all work is done,
e.g. after pytest has reported success.  dlclose does not unload the
library (its worker thread pins it), so freeing the FMU does not help.
Workaround (:func:`neutralise_pythonfmu_exit_crash`, registered with
``atexit`` when this module is imported (master.units imports it)): call the exported
``finalizePythonInterpreter`` of every loaded pythonfmu binary before the
C exit handlers run; the static pointer is then null and both destructors
are no-ops.  Live instances keep their own reference, so this is safe.
"""
from __future__ import annotations

import atexit
import ctypes
import os


def _loaded_shared_objects() -> list[str]:
    paths = []
    try:
        with open("/proc/self/maps") as fh:
            for line in fh:
                parts = line.split(None, 5)
                if len(parts) == 6:
                    path = parts[5].strip()
                    if path.endswith(" (deleted)"):  # extracted FMU removed already
                        path = path[: -len(" (deleted)")]
                    if path.endswith(".so") and path not in paths:
                        paths.append(path)
    except OSError:  # not Linux
        pass
    return paths


def neutralise_pythonfmu_exit_crash() -> int:
    """Reset pythonfmu's static interpreter-state pointer in every loaded FMU binary.

    See the module docstring.  Returns how many
    libraries were treated.  Safe to call more than once; does nothing for
    libraries that are not pythonfmu binaries (no ``finalizePythonInterpreter``).
    """
    n = 0
    mode = getattr(os, "RTLD_NOLOAD", 0) | getattr(os, "RTLD_NOW", 0)
    for path in _loaded_shared_objects():
        try:
            lib = ctypes.CDLL(path, mode=mode)  # RTLD_NOLOAD: only if already loaded
            fn = lib.finalizePythonInterpreter
        except (OSError, AttributeError):
            continue
        try:
            fn.restype = None
            fn.argtypes = []
            fn()
            n += 1
        except Exception:  # pragma: no cover
            pass
    return n


atexit.register(neutralise_pythonfmu_exit_crash)

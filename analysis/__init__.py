"""Stability analysis on simulated time histories (damping, zero-damping speed)."""

import sys as _sys

if _sys.argv[:1] == ["-m"]:
    # `python -m analysis.<module>`: the data files are read as the physics and the scenarios load,
    # which happens in the module's imports, before its main() could say a broken one in a line
    # (Python sets argv[0] to "-m" while it imports the package of the module to run)
    from master.data_file_errors import load_data_files_or_exit
    _argv = _sys.orig_argv
    _module = _argv[_argv.index("-m") + 1] if "-m" in _argv[:-1] else "analysis"
    load_data_files_or_exit(f"python -m {_module}")

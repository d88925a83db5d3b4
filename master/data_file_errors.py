"""A broken data file is a user's edit, said in one line.

The vehicles' and the driver's data files (`vehicle_physics/data/*.toml`) are read as the code
loads: the physics' records take their defaults from them and the scenarios take the thesis'
impulse from the driver's file. Their errors can therefore come before any command's own
handling, from an import, and by then their classes may not be importable (the module that
defines one is the one that failed to load), so they are told apart by name."""
from __future__ import annotations

import sys


def is_data_file_error(exc: BaseException) -> bool:
    """A data file's error: the scenarios' ScenarioError (the driver's file), or a ParameterError of
    the physics, from the package or from an FMU's packed copy of it (`vehicle_physics_<hash>`, whose
    class is another object). Each names the file and, where TOML says one, the line."""
    cls = type(exc)
    if cls.__name__ == "ScenarioError":
        return cls.__module__ == "master.scenarios"
    return cls.__name__ == "ParameterError" and cls.__module__.split(".")[0].startswith("vehicle_physics")


DATA_READING_MODULES = ("master.scenarios", "vehicle_physics")


def load_data_files_or_exit(program: str, modules: tuple[str, ...] = DATA_READING_MODULES) -> None:
    """Import `modules`, which read data files as they load; a broken file ends the program here in
    one line, `<program>: error: <the file, the line, what is wrong>`, exit 2 (a user's mistake), not
    in a traceback from whichever import met it first."""
    import importlib
    try:
        for module in modules:
            importlib.import_module(module)
    except ValueError as exc:
        if not is_data_file_error(exc):
            raise
        print(f"{program}: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None

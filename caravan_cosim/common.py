"""What the commands of `caravan-cosim` share: the build, the user's changes (--set, --parameters),
the one-line refusal of a user mistake (UserError, exit code 2), the exit codes. (Their progress
bars: master.progress.)"""
from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path


from master.interrupts import interrupted_exit_code


# relative to the current folder: an installed caravan-cosim builds and finds its FMUs where it is run
DEFAULT_BUILD = Path("build")


class UserError(Exception):
    """A mistake in what the user asked for: reported in one line, exit code 2."""


# ----------------------------------------------------------------------------- build
def build(out: Path, quiet: bool = False) -> dict[str, Path]:
    """Build the four FMUs into out/fmus and pack out/CarCaravan.ssp and out/CarAlone.ssp."""
    from fmus.build import build_all
    from master.ssp_write import pack_ssp, write_ssp_sources
    from master.system_description import SYSTEMS
    if out.exists() and not out.is_dir():
        raise UserError(f"cannot build into {out}: it is a file, not a folder")
    fmu_dir = out / "fmus"
    fmus = build_all(fmu_dir)
    missing = [n for n in dict.fromkeys(c for d in SYSTEMS.values() for c in d.components) if n not in fmus]
    if missing:
        raise UserError(f"cannot build the SSP: FMU script(s) missing for {', '.join(missing)}")
    src = out / "ssp"
    write_ssp_sources(fmu_dir, src)
    archives = {}
    for system in SYSTEMS:
        archives[system] = pack_ssp(system, fmu_dir, out / f"{system}.ssp", src)
        if not quiet:
            print(f"{system}: {archives[system]}")
    return archives


def _ssp_path(option: str | None, system: str = "CarCaravan", check_build: bool = False) -> Path:
    """The .ssp to run: the one named (which must exist), or build/<system>.ssp, built if missing.
    `check_build`: warn where the build folder it lies in was built from other sources (not for
    `run`, whose start it would slow)."""
    ssp = Path(option) if option else DEFAULT_BUILD / f"{system}.ssp"
    if check_build and ssp.exists() and (ssp.parent / "fmus").is_dir():
        _warn_stale_build(ssp.parent, [ssp])
    if option and ssp.is_dir():
        inside = sorted(p.name for p in ssp.glob("*.ssp"))
        raise UserError(f"--ssp {ssp}: a folder, not an .ssp file"
                        + (f" (it holds {', '.join(inside)})" if inside else ""))
    if not ssp.exists():
        if option:
            raise UserError(f"SSP file not found: {ssp}")
        print(f"building FMUs and SSP into {DEFAULT_BUILD} ...", file=sys.stderr)
        build(DEFAULT_BUILD, quiet=True)
    return ssp


# ----------------------------------------------------------------------------- run
def _parse_sets(items: list[str]) -> dict[str, object]:
    from analysis.cli_args import parse_sets
    try:
        return parse_sets(items)
    except ValueError as exc:
        raise UserError(str(exc)) from None


PARAMETERS_HELP = ("a TOML file describing the combination: [caravan] (and [car], [towball]) tables of "
                   "parameter = value, over the parameter set; --set goes over it (examples/caravan_1200kg.toml)")


def _names_listed(items: list[str]) -> list[str]:
    """--only's names, given as "a b", "a,b", or one quoted item "a, b" or "a b" (a CI variable)."""
    return [n for item in items for n in item.replace(",", " ").split()]


def _parameter_file(path: str | None, fmu_settings: bool = False) -> tuple[dict[str, object], dict[str, str]]:
    """--parameters FILE's values and where each was given (the file and line); none without one."""
    if not path:
        return {}, {}
    from analysis.cli_args import read_parameter_file
    from vehicle_physics.parameters import ParameterError
    try:
        return read_parameter_file(path, fmu_settings)
    except ParameterError as exc:
        raise UserError(str(exc)) from None


def _as_meant(values: dict[str, object], base: Path, origin) -> dict[str, object]:
    """`values` with their text parameters as the user meant them (analysis.cli_args.text_as_meant:
    a relative file beside `base`); a file found nowhere is one line naming `origin(key)`."""
    from analysis.cli_args import text_as_meant
    from vehicle_physics.parameters import ParameterError
    try:
        return {k: text_as_meant(k, v, base, origin(k)) for k, v in values.items()}
    except ParameterError as exc:
        raise UserError(str(exc)) from None


def _set_values(items: list[str] | None) -> dict[str, object]:
    """--set's values, a relative file among them the working folder's."""
    return _as_meant(_parse_sets(items), Path.cwd(), lambda k: f"--set {k}")


def _changes(args: argparse.Namespace, *, fmu_settings: bool = False, under: dict | None = None,
             under_origin: str = "", under_base: Path | None = None) -> tuple[dict[str, object], dict[str, str]]:
    """The combination's changes: `under` (a run config's [parameters]), --parameters FILE's values
    over them and each --set over those; and where each was given (`under_origin`, the file and
    line, or "--set") for the messages about them. `fmu_settings`: the file may hold the FMUs' own
    settings too (run); `under_base` is the folder a relative file name of `under`'s is beside."""
    from_file, where = _parameter_file(args.parameters, fmu_settings=fmu_settings)
    under = _as_meant(under or {}, under_base or Path.cwd(), lambda k: f"{under_origin} {k}")
    sets = _set_values(args.set)
    values = {**under, **from_file, **sets}
    origins = {**{k: under_origin for k in under}, **where, **{k: "--set" for k in sets}}
    _warn_atypical(values, origins)
    return values, origins


def _refused(exc: Exception, origins: dict[str, str]) -> "UserError":
    """A refusal of a value, in one line, saying where the value was given when the physics' message
    names only the parameter ("parameter 'sprung_mass' must be > 0 kg", "... check 'sprung_mass' and
    'tyre_vertical_stiffness'": the one of those the user set)."""
    import re
    message = " ".join(str(exc).split())
    named = set(re.findall(r"'(\w+)'", message))
    given = [k for k in origins if k.partition(".")[2] in named]
    component = re.match(r"(\w+): ", message)         # "car: parameter ...": that component's alone
    if component and any(k.partition(".")[0] == component[1] for k in given):
        given = [k for k in given if k.partition(".")[0] == component[1]]
    if len(given) == 1 and given[0] not in message:
        key = given[0]
        where = origins[key]
        message += f" (set in --set {key})" if where == "--set" else f" (set in {where}: {key})"
    return UserError(message)


def _resumed(out: Path | str, what: str):
    """What a command started again on its own --out says of the work it finds done there."""
    def say(kept: int, total: int) -> None:
        print(f"resuming {out}: {kept} of {total} {what} an earlier run of the same job finished there "
              "are kept, not run again")
    return say


def _warn_atypical(values: dict[str, object], origins: dict[str, str] | None = None) -> None:
    """A warning for each value far outside what a car or caravan has (a unit slip, most likely), once
    per command: each command calls this where it has read its changes."""
    if not values:
        return
    from analysis.cli_args import atypical_settings
    for line in atypical_settings(values):
        key = line.split(" =", 1)[0]
        where = (origins or {}).get(key, "--set")
        logging.getLogger("caravan_cosim").warning("%s", line if where == "--set" else f"{where}: {line}")




# above this a speed [m/s] is more likely meant in km/h: said, not refused
FAST_SPEED = 60.0


def _say_if_kmh_meant(speeds) -> None:
    fast = [v for v in speeds if v > FAST_SPEED]
    if fast:
        logging.getLogger("caravan_cosim").warning("speeds are in m/s: %s", ", ".join(
            f"{v:g} m/s is {3.6 * v:.0f} km/h" for v in fast))


# Exit codes of every command (documented in --help and the README).
INTERNAL_ERROR = 70     # (BSD's EX_SOFTWARE)


EXIT_CODES = {0: "completed", 2: "user error (bad option, parameter or file)",
              3: "ended early by the model (a roll-over, a discarded step), results kept",
              4: "a unit failed (fmi2Error/fmi2Fatal), results up to then kept",
              130: "interrupted (Ctrl-C), results so far kept", 143: "stopped by SIGTERM, results so far kept",
              141: "the reader of the output went away (| head), files written",
              INTERNAL_ERROR: "internal error (a bug in the tool), with its traceback"}


def exit_code(completed: bool, unit_failed: bool, interrupted: bool = False) -> int:
    """EXIT_CODES' number for a run's end (a unit's own message cannot change it)."""
    if interrupted:
        return interrupted_exit_code()
    if completed:
        return 0
    return 4 if unit_failed else 3


# ----------------------------------------------------------------------------- speeds and parameter sets
def _set_names() -> str:
    """The parameter sets' names for a help text, from ssp/parameter_sets.toml (their one source)."""
    from master.ssp_archive import SspError
    from master.ssp_sets import parameter_sets
    try:
        return ", ".join(parameter_sets())
    except SspError:
        return "see ssp/parameter_sets.toml"


def _parameter_sets(name: str) -> dict:
    """Every parameter set of the SSP sources, after checking that `name` is one of them."""
    from master.ssp_archive import SspError
    from master.ssp_sets import parameter_sets
    try:
        sets = parameter_sets()
    except SspError as exc:
        raise UserError(str(exc)) from None
    if name not in sets:
        raise UserError(f"unknown parameter set {name!r} (choose from {', '.join(sets)})")
    return sets


def _speed_list(text: str) -> list[float]:
    parts = [part.strip() for part in text.split(",")]
    if len(parts) > 1 and "" in parts:      # "15,,20": a speed left out, not one to skip
        raise UserError(f"--speeds {text!r}: an empty item (two commas together, or one at an end); "
                        f"expected numbers separated by commas, e.g. 15,20,25,30")
    try:
        speeds = [float(x) for part in parts for x in part.split()]
    except ValueError:
        raise UserError(f"--speeds {text!r}: expected numbers separated by commas, e.g. 15,20,25,30") from None
    bad = [v for v in speeds if not (math.isfinite(v) and v > 0.0)]
    if bad:
        raise UserError(f"--speeds: every speed must be a finite number > 0 m/s, got {bad[0]:g}")
    twice = sorted({v for v in speeds if speeds.count(v) > 1})
    if twice:
        raise UserError(f"--speeds: {twice[0]:g} m/s is given twice")
    if len(speeds) < 2:
        raise UserError("--speeds: at least two speeds are needed for the straight-line fit")
    _say_if_kmh_meant(speeds)
    return speeds


def _build_is_stale(build_dir: Path) -> bool:
    from fmus.build import stale_fmus
    from master.system_description import SYSTEMS
    return bool(stale_fmus(build_dir / "fmus")) or any(
        stale_fmus(build_dir / f"{name}.ssp") for name in SYSTEMS if (build_dir / f"{name}.ssp").exists())


def _warn_stale_build(build_dir: Path, ssps: list | None = None) -> tuple[str, bool]:
    """A warning where the build's FMUs were made from other sources than this checkout's: a run
    would check or study that build, not the code beside it. The FMUs looked at are those in its
    fmus/ and those packed in the .ssp files that run (`ssps`, else the project's systems');
    returns (the warning's text, '' where none; whether an FMU that runs is among them)."""
    from fmus.build import stale_fmus
    from master.system_description import SYSTEMS
    build_dir = Path(build_dir)
    stale = stale_fmus(build_dir / "fmus")
    running = []
    for ssp in ssps if ssps is not None else [build_dir / f"{name}.ssp" for name in SYSTEMS]:
        if Path(ssp).exists():
            running += [f"{Path(ssp).name}: {name}" for name in stale_fmus(Path(ssp))]
    if not stale and not running:
        return "", False
    said = f"{build_dir} holds FMUs built from other sources than this checkout's ({', '.join(stale + running)})"
    logging.getLogger("caravan_cosim").warning("%s: the results are that build's; rebuild with caravan-cosim "
                                               "build --out %s", said, build_dir)
    return said, bool(running)



def _warn_table_in_degrees(path: str) -> None:
    """A steering table whose angles lie beyond what a driver's input takes (degrees typed for radians,
    most likely), said as the steering amplitude's slip is; an unreadable table is the driver FMU's to refuse."""
    import dataclasses
    from vehicle_physics.driver import DriverParameters, read_driver_table
    from vehicle_physics.parameters import ParameterError
    try:
        table = read_driver_table(path)
    except ParameterError:
        return
    lo, hi = next(f for f in dataclasses.fields(DriverParameters) if f.name == "steer_amplitude").metadata["typical"]
    worst = max(table.steering, key=abs)
    if not lo <= worst <= hi:
        logging.getLogger("caravan_cosim").warning(
            "%s", f"{path}: a steering-wheel angle of {worst:g} rad is outside what a driver's input takes "
                  f"({lo:g} to {hi:g} rad)" + (": a value in deg?" if lo <= math.radians(worst) <= hi else ""))

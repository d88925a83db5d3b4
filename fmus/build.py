"""Build the project's FMUs with pythonfmu.

Each FMU carries in its resources the project code it runs (vehicle_physics
with its data files, and this package's slave base), so it needs from the host
only a Python with numpy. The packed packages are renamed with a digest of
their code (`vehicle_physics_<digest>`, `fmus_<digest>`, imports rewritten),
and so is the slave script (`caravan_slave_<digest>.py`: pythonfmu imports it
by module name): FMUs of different builds in one Python process each run
their own code.

On Linux the FMU's binary is `fmus/host_shim/fmi2_python_host.c`, compiled
here with the system compiler, in front of pythonfmu's binary: it loads and
initialises libpython when the host is not a Python process (C/C++ hosts:
the FMU Checker, libcosim's `cosim`, OMSimulator), using
`resources/python_host.txt` (the building Python's library and the folder its
numpy is in), and forwards every FMI call. Without a compiler the FMU keeps
pythonfmu's binary and loads in Python hosts only (a warning says so).
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import importlib
import platform
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
import zipfile
from pathlib import Path

# The project's FMUs (instance name -> pythonfmu script, the FMU file the capitalised name) and
# the zip entries they are written with: in fmus.layout, which a run imports without the build's cost
from fmus.layout import FMU_FILE_NAMES, FMU_SCRIPTS, ROOT, readable_member  # noqa: F401

BUILD_OPTIONS = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True, "needsExecutionTool": False}


PACKED_PACKAGES = ("vehicle_physics", "fmus")
_IMPORT = re.compile(r"^(\s*)(from|import)(\s+)(" + "|".join(PACKED_PACKAGES) + r")\b", re.MULTILINE)


def _clean_copy(src: Path, dst: Path) -> None:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


def code_digest(sources: list[Path]) -> str:
    """A short digest of the code an FMU packs (file names and contents)."""
    digest = hashlib.sha256()
    for root in sources:
        for f in sorted(root.rglob("*") if root.is_dir() else [root]):
            if f.is_file() and "__pycache__" not in f.parts:
                digest.update(f.relative_to(root.parent).as_posix().encode())
                digest.update(f.read_bytes())
    return digest.hexdigest()[:10]


# what every FMU packs besides its slave script (their digest names the packed packages)
# the fmus package's modules an FMU runs (the build, its shim and this layout stay behind)
PACKED_FMUS_MODULES = ("__init__.py", "slave_base.py", "errors.py", "model_description.py", "stepping.py",
                       "unit_state.py", "vehicle_checks.py", "units.py", "fmu_settings.py", "experiment.py")
PACKED_SOURCES = [ROOT / "vehicle_physics", *(ROOT / "fmus" / m for m in PACKED_FMUS_MODULES)]


def stale_fmus(fmu_dir: Path) -> list[str]:
    """The FMUs of a build folder, or packed in an .ssp, that were not built from this checkout's
    sources: the digest in their packed slave script's name (`car_slave_<digest>.py`) is not that
    of the sources now ([] where every FMU matches). About 10 ms: not for `run`'s start."""
    fmu_dir = Path(fmu_dir)
    stale = []
    try:
        if fmu_dir.is_file():                       # an .ssp: its resources/<Name>.fmu members
            with zipfile.ZipFile(fmu_dir) as ssp:
                for name, file_name in FMU_FILE_NAMES.items():
                    member = f"resources/{file_name}"
                    if member in ssp.namelist():
                        with ssp.open(member) as inner, zipfile.ZipFile(io.BytesIO(inner.read())) as zf:
                            if not _built_from_here(name, zf.namelist()):
                                stale.append(file_name)
            return stale
    except (OSError, zipfile.BadZipFile):
        return ["(unreadable)"]
    for name, file_name in FMU_FILE_NAMES.items():
        fmu = fmu_dir / file_name
        if not fmu.exists():
            continue
        try:
            with zipfile.ZipFile(fmu) as zf:
                if not _built_from_here(name, zf.namelist()):
                    stale.append(file_name)
        except (OSError, zipfile.BadZipFile):
            stale.append(file_name)
    return stale


def _built_from_here(name: str, members: list[str]) -> bool:
    script = FMU_SCRIPTS[name]
    return f"resources/{script.stem}_{code_digest([*PACKED_SOURCES, script])}.py" in members


def packed_names(tag: str) -> dict[str, str]:
    """The packages' names inside an FMU: the project's names with the digest of the packed code.

    Several FMUs share one interpreter in a Python host; under their plain names the
    first `vehicle_physics` imported would serve every FMU of every build. With the
    digest each FMU imports the code it carries (identical code may be shared)."""
    return {pkg: f"{pkg}_{tag}" for pkg in PACKED_PACKAGES}


def _rename_imports(folder: Path, names: dict[str, str]) -> None:
    """Point every absolute import of a packed package at its packed name."""
    for f in [folder] if folder.is_file() else folder.rglob("*.py"):
        text = f.read_text()
        new = _IMPORT.sub(lambda m: f"{m.group(1)}{m.group(2)}{m.group(3)}{names[m.group(4)]}", text)
        if new != text:
            f.write_text(new)


def build_fmu(name: str, out_dir: Path) -> Path:
    """Build one FMU (`caravan`, `towball`, `car`, `driver`) into out_dir; return its path.

    Each build runs in a fresh interpreter: the builder imports the FMU's
    code, and a second build in the same process would reuse the modules
    (and data paths) of the first.
    """
    out_dir = Path(out_dir).resolve()
    proc = subprocess.run([sys.executable, "-m", "fmus.build", "--single", name, "--out", str(out_dir)],
                          cwd=str(ROOT), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"building the {name} FMU failed:\n{proc.stderr.strip()[-2000:]}")
    return out_dir / FMU_FILE_NAMES[name]


def _build_in_process(name: str, out_dir: Path) -> Path:
    from pythonfmu.builder import FmuBuilder

    script = FMU_SCRIPTS[name]
    if not script.exists():
        raise FileNotFoundError(f"FMU script missing: {script}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    # the packages' digest covers the packages alone, so that the four FMUs of one build carry
    # identically named, identical packages: a Python host imports them once, not four times
    library = PACKED_SOURCES
    names = packed_names(code_digest(library))
    tag = code_digest([*library, script])
    with tempfile.TemporaryDirectory(prefix=f"build_{name}_") as tmp:
        tmp = Path(tmp)
        physics, base = tmp / names["vehicle_physics"], tmp / names["fmus"]
        _clean_copy(ROOT / "vehicle_physics", physics)
        base.mkdir()
        for module in PACKED_FMUS_MODULES:
            shutil.copy2(ROOT / "fmus" / module, base / module)
        # the slave script too: pythonfmu imports it by module name, and a module of that name
        # already imported (another build's FMU) would be used instead of this one
        packed_script = tmp / f"{script.stem}_{tag}.py"
        shutil.copy2(script, packed_script)
        for packed in (physics, base, packed_script):
            _rename_imports(packed, names)
        # The builder imports the script: make the copied project importable first.
        sys.path.insert(0, str(tmp))
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                fmu = FmuBuilder.build_FMU(packed_script, dest=out_dir / FMU_FILE_NAMES[name],
                                           project_files=[physics, base],
                                           **BUILD_OPTIONS)
        finally:
            sys.path.remove(str(tmp))
        if platform.system() == "Linux":
            shim = compile_host_shim(tmp / "host_shim.so")
            if shim is not None:
                install_host_shim(Path(fmu), shim)
    add_bytecode(Path(fmu))
    return Path(fmu)


def add_bytecode(fmu: Path) -> None:
    """Add the compiled modules of every resources/**.py, for the building Python's version.

    A host extracts the FMU into a new folder each time, where no bytecode cache exists
    yet: without these, each instantiation compiles its ~25 modules again (about a tenth
    of a second per run of four FMUs). The files are hash-checked (PEP 552): a Python of
    this version uses them only while the source is unchanged, whatever the files' times
    after extraction; other versions look for their own tag and compile as before."""
    import importlib.util
    import marshal
    with zipfile.ZipFile(fmu) as zin:
        entries = [(i.filename, zin.read(i.filename)) for i in zin.infolist()]
    flags = (0b11).to_bytes(4, "little")          # hash-based, checked against the source
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for name, data in entries:
            if "/__pycache__/" in name:
                continue
            zout.writestr(readable_member(name) if not name.endswith("/") else name, data)
            if name.startswith("resources/") and name.endswith(".py"):
                code = compile(data, name, "exec", dont_inherit=True)
                pyc = (importlib.util.MAGIC_NUMBER + flags + importlib.util.source_hash(data)
                       + marshal.dumps(code))
                zout.writestr(readable_member(importlib.util.cache_from_source(name)), pyc)
    tmp.replace(fmu)


HOST_SHIM_SOURCE = ROOT / "fmus" / "host_shim" / "fmi2_python_host.c"
PYTHON_HOST_FILE = "python_host.txt"


def python_host_lines() -> list[str]:
    """resources/python_host.txt: where a C host's FMU finds a Python like the building one."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    names = [n for n in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")) if n]
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    libraries = [str(Path(libdir) / n) for n in names if (Path(libdir) / n).exists()]
    libraries += [f"libpython{version}.so.1.0", f"libpython{version}.so"]
    import numpy
    paths = [str(Path(numpy.__file__).resolve().parent.parent)]
    lines = [f"# Python for C hosts (fmus/host_shim): needs Python {version} with numpy",
             f"home={sys.base_prefix}",
             *(f"library={lib}" for lib in dict.fromkeys(libraries)),
             *(f"path={p}" for p in dict.fromkeys(paths))]
    return lines


def compile_host_shim(out: Path) -> Path | None:
    """Compile the C-host binary; None (with a warning) where there is no compiler."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        warnings.warn("no C compiler: the FMUs keep pythonfmu's binary and load in Python hosts only")
        return None
    cmd = [cc, "-shared", "-fPIC", "-O2", "-Wall", "-Wno-format-truncation", "-o", str(out), str(HOST_SHIM_SOURCE), "-ldl", "-lpthread"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        warnings.warn(f"compiling {HOST_SHIM_SOURCE.name} failed, the FMUs load in Python hosts only:\n"
                      f"{proc.stderr.strip()[-1500:]}")
        return None
    return out


def install_host_shim(fmu: Path, shim: Path) -> None:
    """Put the shim in front of pythonfmu's linux64 binary and add resources/python_host.txt."""
    with zipfile.ZipFile(fmu) as zin:
        entries = [(i, zin.read(i.filename)) for i in zin.infolist()]
    binaries = [i.filename for i, _ in entries
                if i.filename.startswith("binaries/linux64/") and i.filename.endswith(".so")]
    if len(binaries) != 1:
        return
    binary = binaries[0]
    model = Path(binary).stem
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for info, data in entries:
            name = f"binaries/linux64/pythonfmu_{model}.so" if info.filename == binary else info.filename
            if name.endswith("/"):
                zout.writestr(info, data)                 # a folder entry, as it was
            else:
                zout.writestr(readable_member(name, info.date_time), data)
        zout.writestr(readable_member(binary), shim.read_bytes())
        zout.writestr(readable_member(f"resources/{PYTHON_HOST_FILE}"), "\n".join(python_host_lines()) + "\n")
    tmp.replace(fmu)


def build_all(out_dir: Path, names: list[str] | None = None) -> dict[str, Path]:
    # The physics reads its data files as it loads: a broken one fails here, named by its own path
    # (a ParameterError), rather than inside a build from the build's temporary copy of it.
    importlib.import_module("vehicle_physics")
    names = names or [n for n, s in FMU_SCRIPTS.items() if s.exists()]
    return {n: build_fmu(n, out_dir) for n in names}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Build the project's FMUs")
    ap.add_argument("--out", default=str(ROOT / "build" / "fmus"), help="output directory")
    ap.add_argument("names", nargs="*", help="FMUs to build (default: all)")
    ap.add_argument("--single", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.single:
        _build_in_process(args.single, Path(args.out))
        return 0
    try:
        built = build_all(Path(args.out), args.names or None)
    except ValueError as exc:
        if type(exc).__name__ != "ParameterError":
            raise
        # a broken data file of the physics, named with its line (the class is not importable here:
        # importing it loads the physics, which reads the broken file)
        print(f"fmus.build: error: {exc}", file=sys.stderr)
        return 2
    for name, path in built.items():
        print(f"{name}: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

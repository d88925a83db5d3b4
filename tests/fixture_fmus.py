"""FMUs written in C for the tests (tests/fixtures/*), compiled where a C compiler exists on Linux:
the model-exchange lag (FMI 2.0) and the co-simulation lag (FMI 3.0)."""
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

CC = shutil.which("cc") or shutil.which("gcc")
FIXTURES = Path(__file__).parent / "fixtures"
needs_a_c_compiler = pytest.mark.skipif(not CC or not sys.platform.startswith("linux"),
                                        reason="the fixture FMU is compiled here, on Linux with a C compiler")


def build_fixture_fmu(out_dir: Path, fixture: str, model_identifier: str, sources: list[str],
                      platform_folder: str, model_description: str | None = None) -> Path:
    """`out_dir`/<model_identifier>.fmu from tests/fixtures/<fixture>: its C `sources` compiled against
    the FMI headers fmpy ships, under binaries/<platform_folder>/, with its modelDescription.xml (or
    the text `model_description`)."""
    import fmpy
    headers = Path(fmpy.__file__).parent / "c-code"
    library = out_dir / f"{model_identifier}.so"
    subprocess.run([CC, "-shared", "-fPIC", "-O1", "-I", str(headers), "-o", str(library),
                    *(str(FIXTURES / fixture / s) for s in sources), "-lm"],
                   check=True, capture_output=True, timeout=120)
    fmu = out_dir / f"{model_identifier}.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        if model_description is None:
            zf.write(FIXTURES / fixture / "modelDescription.xml", "modelDescription.xml")
        else:
            zf.writestr("modelDescription.xml", model_description)
        zf.write(library, f"binaries/{platform_folder}/{model_identifier}.so")
    return fmu

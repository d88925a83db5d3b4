"""Where the four FMUs come from and what their files are called: light to import (a run's start
reads these, and the build's own imports cost it about 10 ms)."""
from __future__ import annotations

import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FMU_SCRIPTS = {name: ROOT / f"{name}_fmu" / f"{name}_slave.py" for name in ("car", "caravan", "towball", "driver")}
FMU_FILE_NAMES = {name: f"{name.capitalize()}.fmu" for name in FMU_SCRIPTS}


def readable_member(name: str, date_time: tuple | None = None) -> zipfile.ZipInfo:
    """A zip entry as a regular file everyone may read (a binary also run, 0755; else 0644): the
    default of `writestr` with a name, 0600 and no file type, leaves files that a service extracting
    an FMU or an .ssp as one user cannot read as another."""
    import time
    info = zipfile.ZipInfo(name, date_time=date_time or time.localtime()[:6])
    info.external_attr = (0o100755 if name.endswith((".so", ".dll", ".dylib")) else 0o100644) << 16
    info.compress_type = zipfile.ZIP_DEFLATED
    return info

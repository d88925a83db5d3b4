"""Reading a TOML file (the project's data, a user's scenario) with one kind of message: a file
that is missing, unreadable or malformed is the caller's error, naming the file and, where TOML
says them, the line and column."""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def read_toml(path: Path | str, error: type[Exception], what: str) -> dict[str, Any]:
    """The file's tables; `what` names the file in the messages ("scenario file")."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise error(f"{what} not found: {path}") from None
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:           # TOML is UTF-8 text; say where it stops being so
        raise error(f"{path}: not a UTF-8 text file (byte {exc.start} is {exc.object[exc.start:exc.start + 1]!r}); "
                    f"a {what} is TOML, UTF-8 encoded") from None
    except tomllib.TOMLDecodeError as exc:      # its message holds the line and column
        raise error(f"{path}: malformed TOML: {exc}") from None

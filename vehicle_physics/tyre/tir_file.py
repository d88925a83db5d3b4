"""Reader for Magic Formula tyre property files (``.tir``).

Format: ``[SECTION]`` headers over ``KEY = value`` lines. ``$`` starts an
inline comment (outside quotes), lines starting with ``!`` (or ``$``) are
comments. Values are numbers or strings (quoted or bare). Keys and section
names are case-insensitive and stored upper-case. Some sections (e.g.
``[SHAPE]``) hold a table introduced by a ``{column names}`` line; such rows
are kept in ``TirData.tables``.

Only the standard library is used: this runs inside FMUs.
"""

from __future__ import annotations

import os
import re

from ..parameters import ParameterError   # a bad tyre file is a bad parameter (tyre_file): one error kind

__all__ = ["TirData", "TirFormatError", "read_tir"]

_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_SECTION_RE = re.compile(r"^\[\s*([A-Za-z0-9_ ]+?)\s*\]$")
_FORTRAN_EXP_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)[dD][+-]?\d+$")


class TirFormatError(ParameterError):
    """A tyre property file is missing, malformed or incomplete.

    The message always names the file and, where one applies, the line.
    """


class TirData:
    """Parsed content of a ``.tir`` file.

    ``sections``: {SECTION: {KEY: float or str}}; ``lines``: {KEY: line
    number of its first definition}; ``tables``: {SECTION: [row, ...]} for
    tabular sections. Lookup by key alone searches all sections (MF
    coefficient names are unique across sections).
    """

    def __init__(self, path: str, sections: dict, lines: dict | None = None,
                 tables: dict | None = None):
        self.path = str(path)
        self.sections = sections
        self.lines = dict(lines or {})
        self.tables = dict(tables or {})
        flat: dict = {}
        for sec in sections.values():
            for key, value in sec.items():
                flat.setdefault(key, value)
        self._flat = flat

    @property
    def name(self) -> str:
        return os.path.basename(self.path)

    def __contains__(self, key: str) -> bool:
        return key.upper() in self._flat

    def keys(self):
        return self._flat.keys()

    def get(self, key: str, default=None):
        return self._flat.get(key.upper(), default)

    def _where(self, key: str) -> str:
        line = self.lines.get(key)
        return f"{self.name} line {line}" if line else self.name

    def number(self, key: str, default: float | None = None) -> float:
        """Coefficient as float; ``default`` if absent (None: required)."""
        key = key.upper()
        if key not in self._flat:
            if default is None:
                raise TirFormatError(
                    f"{self.path}: required key {key} is missing")
            return float(default)
        value = self._flat[key]
        if isinstance(value, str):
            raise TirFormatError(
                f"{self._where(key)}: {key} must be a number, got {value!r}")
        return value

    def string(self, key: str, default: str | None = None) -> str | None:
        value = self._flat.get(key.upper(), default)
        return None if value is None else str(value)

    def require(self, *keys: str) -> None:
        """Raise TirFormatError naming the first absent key."""
        for key in keys:
            self.number(key)

    def with_values(self, **values: float) -> "TirData":
        """A copy with these coefficients set (each must exist in the file): a what-if tyre."""
        sections = {name: dict(sec) for name, sec in self.sections.items()}
        for key, value in values.items():
            key = key.upper()
            home = next((name for name, sec in sections.items() if key in sec), None)
            if home is None:
                raise TirFormatError(f"{self.path}: no coefficient {key} to change")
            sections[home][key] = float(value)
        return TirData(self.path, sections, self.lines, self.tables)

    def __repr__(self) -> str:
        return f"TirData({self.path!r}, {len(self._flat)} keys)"


def _strip_comment(text: str) -> str:
    """Cut at the first ``$`` that is not inside quotes."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "$":
            return text[:i]
    return text


def _parse_value(raw: str, where: str):
    raw = raw.strip()
    if not raw:
        raise TirFormatError(f"{where}: missing value after '='")
    if raw[0] in "'\"":
        q = raw[0]
        end = raw.find(q, 1)
        if end < 0:
            raise TirFormatError(f"{where}: unterminated quoted string {raw!r}")
        if raw[end + 1:].strip():
            raise TirFormatError(
                f"{where}: unexpected text after quoted string: {raw!r}")
        return raw[1:end]
    try:
        return float(raw)
    except ValueError:
        pass
    if _FORTRAN_EXP_RE.match(raw):  # Fortran-style 1.0D+03
        return float(raw.replace("d", "e").replace("D", "E"))
    if len(raw.split()) > 1:
        raise TirFormatError(f"{where}: expected a single value, got {raw!r}")
    return raw  # bare word, e.g. TYRESIDE = LEFT


def read_tir(path) -> TirData:
    """Parse a ``.tir`` file. Raises TirFormatError (file and line named)."""
    path = os.fspath(path)
    name = os.path.basename(path)
    try:
        with open(path, "r", encoding="utf-8", errors="replace") as fh:
            text_lines = fh.read().splitlines()
    except OSError as exc:
        raise TirFormatError(
            f"{path}: cannot read tyre property file ({exc.strerror or exc})"
        ) from exc

    sections: dict = {}
    lines: dict = {}
    tables: dict = {}
    current = None
    in_table = False
    for lineno, original in enumerate(text_lines, start=1):
        stripped = original.strip()
        if not stripped or stripped[0] in "!$":
            continue
        text = _strip_comment(stripped).strip()
        if not text:
            continue
        where = f"{name} line {lineno}"
        m = _SECTION_RE.match(text)
        if m:
            current = m.group(1).strip().upper().replace(" ", "_")
            sections.setdefault(current, {})
            in_table = False
            continue
        if text.startswith("{"):
            # column header of a tabular section such as [SHAPE]
            if current is None:
                raise TirFormatError(f"{where}: table header outside a [SECTION]")
            tables.setdefault(current, [])
            in_table = True
            continue
        if "=" not in text:
            if in_table:
                try:
                    tables[current].append([float(v) for v in text.split()])
                    continue
                except ValueError:
                    pass
            raise TirFormatError(
                f"{where}: expected KEY = value, got {original.strip()!r}")
        key, _, raw = text.partition("=")
        key = key.strip()
        if not _KEY_RE.match(key):
            raise TirFormatError(
                f"{where}: expected KEY = value, got {original.strip()!r}")
        if current is None:
            raise TirFormatError(f"{where}: {key} appears before any [SECTION]")
        key = key.upper()
        if key in sections[current]:
            raise TirFormatError(
                f"{where}: duplicate key {key} in [{current}] "
                f"(first defined on line {lines.get(key)})")
        sections[current][key] = _parse_value(raw, where)
        lines.setdefault(key, lineno)
        in_table = False
    if not sections:
        raise TirFormatError(f"{path}: no [SECTION] found; not a .tir file")
    return TirData(path, sections, lines, tables)

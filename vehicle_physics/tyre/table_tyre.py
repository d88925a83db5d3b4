"""Measured-data tyre: the thesis' first tyre option (section 2.4.7 b).

Lateral force F_y and aligning moment M_z are tabulated over load x slip
angle x camber (CSV ``fz_N,alpha_deg,gamma_deg,fy_N,mz_Nm``, SAE J670 signs
like the rest of the interface: positive alpha gives negative fy) and
interpolated trilinearly, clamped at the grid edges. Below the lowest
tabulated load F_y and M_z fall linearly to zero at F_z = 0.

Longitudinal force, thesis eq. 2.15 (the Bakker/Pacejka 1987 form with the
shape factor 1.65 and no curvature term):

    F_x = D_x sin(1.65 atan(C_x kappa / (1.65 D_x))),
    D_x = (mu_x + mu_x_per_load F_z) F_z,  C_x = cx_per_load F_z,

so C_x is the slope at zero slip and D_x the peak. (The thesis' b_2 is
mu_x, its b_1 is mu_x_per_load; Appendix F's "longitudinal stiffness
factor 30" is cx_per_load.)

Combined slip, Bakker, Nyborg & Pacejka (1987) as in thesis eq. 2.16-2.18:
theoretical slips sigma_x = kappa/(1+kappa), sigma_y = tan(alpha - alpha_0)
/(1+kappa), sigma = hypot(sigma_x, sigma_y); each pure-slip characteristic
is evaluated at the practical slip whose theoretical slip equals sigma, and
scaled by |sigma_i|/sigma. Two choices made here and not in the thesis:

* alpha_0 (the slip angle of zero F_y at this load and camber; conicity,
  ply-steer, camber thrust) is the origin of the lateral slip, and the
  lateral characteristic is weighted about its value there:
  F_y = F_y(alpha_0) + w_y (F_y(alpha_e) - F_y(alpha_0)). Without it the
  forces jump where sigma -> 0 if the table has camber thrust.
* the equivalent longitudinal slip inverts sigma_x = kappa/(1+kappa) on
  the branch of the sign of kappa (driving or braking), so the model
  reduces exactly to pure slip along both axes.

Only ``math`` and ``bisect`` run per call (FMU run time).
"""

from __future__ import annotations

import bisect
import math
import os

from ..parameters import ParameterError   # a bad tyre file is a bad parameter (tyre_file): one error kind

__all__ = ["TableTyre", "TableFormatError", "write_table_csv"]

_atan = math.atan
_atan2 = math.atan2
_sin = math.sin
_tan = math.tan
_hypot = math.hypot
_DEG = math.pi / 180.0
_HALF_PI = 0.5 * math.pi

COLUMNS = ("fz_N", "alpha_deg", "gamma_deg", "fy_N", "mz_Nm")


class TableFormatError(ParameterError):
    """A tyre table CSV is missing or malformed (file and line named)."""


def _axis_cell(axis, x):
    """Lower index and weight of x in the sorted axis, clamped at the ends."""
    n = len(axis)
    if x <= axis[0] or n == 1:
        return 0, 0.0
    if x >= axis[-1]:
        return n - 2, 1.0
    i = bisect.bisect_right(axis, x) - 1
    return i, (x - axis[i]) / (axis[i + 1] - axis[i])


class TableTyre:
    """Tabulated F_y, M_z with the thesis' F_x function and Bakker combined slip."""

    def __init__(self, path, cx_per_load: float = 30.0, mu_x: float = 1.0,
                 mu_x_per_load: float = 0.0, lateral_scale: float = 1.0):
        """``lateral_scale`` multiplies F_y and M_z, as the thesis did to vary
        cornering stiffness (section 6.6.9); 1 = the table as measured."""
        self.path = os.fspath(path)
        if cx_per_load <= 0.0 or mu_x <= 0.0:
            raise ValueError("cx_per_load and mu_x must be > 0")
        self.cx_per_load = float(cx_per_load)
        self.mu_x = float(mu_x)
        self.mu_x_per_load = float(mu_x_per_load)
        self.lateral_scale = float(lateral_scale)
        self._load(self.path)
        self._find_alpha0()

    # ------------------------------------------------------------------
    # reading
    # ------------------------------------------------------------------
    def _load(self, path):
        name = os.path.basename(path)
        try:
            with open(path, "r", encoding="utf-8") as fh:
                lines = fh.read().splitlines()
        except OSError as exc:
            raise TableFormatError(
                f"{path}: cannot read tyre table ({exc.strerror or exc})") from exc
        header = None
        rows = []
        for lineno, line in enumerate(lines, start=1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            cells = [c.strip() for c in text.split(",")]
            if header is None:
                header = cells
                missing = [c for c in COLUMNS if c not in header]
                if missing:
                    raise TableFormatError(
                        f"{name} line {lineno}: missing column(s) {', '.join(missing)} "
                        f"in header {text!r} (need {','.join(COLUMNS)})")
                idx = [header.index(c) for c in COLUMNS]
                continue
            if len(cells) != len(header):
                raise TableFormatError(
                    f"{name} line {lineno}: expected {len(header)} values, got {len(cells)}")
            try:
                values = [float(cells[i]) for i in idx]
            except ValueError:
                bad = next(c for c in (cells[i] for i in idx) if not _is_float(c))
                raise TableFormatError(
                    f"{name} line {lineno}: non-numeric value {bad!r}") from None
            if not all(math.isfinite(v) for v in values):
                raise TableFormatError(f"{name} line {lineno}: non-finite value")
            rows.append((lineno, values))
        if header is None:
            raise TableFormatError(f"{path}: empty tyre table (no header line)")
        if not rows:
            raise TableFormatError(f"{path}: tyre table has a header but no data")

        fzs = sorted({r[1][0] for r in rows})
        als = sorted({r[1][1] for r in rows})
        gas = sorted({r[1][2] for r in rows})
        if fzs[0] <= 0.0:
            raise TableFormatError(f"{name}: loads must be > 0 (got {fzs[0]} N)")
        if len(als) < 2:
            raise TableFormatError(f"{name}: need at least two slip angles")
        na, ng = len(als), len(gas)
        ia = {v: i for i, v in enumerate(als)}
        ig = {v: i for i, v in enumerate(gas)}
        ifz = {v: i for i, v in enumerate(fzs)}
        n = len(fzs) * ng * na
        fy = [None] * n
        mz = [None] * n
        seen = {}
        for lineno, (f, a, g, y, m) in rows:
            k = (ifz[f] * ng + ig[g]) * na + ia[a]
            if fy[k] is not None:
                raise TableFormatError(
                    f"{name} line {lineno}: duplicate grid point fz={f}, alpha={a}, "
                    f"gamma={g} (first on line {seen[k]})")
            seen[k] = lineno
            fy[k] = y * self.lateral_scale
            mz[k] = m * self.lateral_scale
        if len(rows) != n:
            k = fy.index(None)
            f, rest = divmod(k, ng * na)
            g, a = divmod(rest, na)
            raise TableFormatError(
                f"{name}: grid is not rectangular: {len(rows)} rows for "
                f"{len(fzs)} loads x {na} slip angles x {ng} cambers = {n}; e.g. "
                f"fz={fzs[f]}, alpha={als[a]}, gamma={gas[g]} is missing")
        self.fz_values = fzs
        self.alpha_deg_values = als
        self.gamma_deg_values = gas
        self._fy = fy
        self._mz = mz
        self._na = na
        self._ng = ng

    def _find_alpha0(self):
        """Zero-F_y slip angle [rad] at each (load, camber) node: the root of
        the piecewise-linear F_y(alpha) nearest to alpha = 0 (0 if none)."""
        als = self.alpha_deg_values
        na, ng = self._na, self._ng
        a0 = []
        for i in range(len(self.fz_values)):
            for j in range(ng):
                base = (i * ng + j) * na
                col = self._fy[base:base + na]
                best = None
                for k in range(na - 1):
                    y0, y1 = col[k], col[k + 1]
                    if y0 == 0.0:
                        root = als[k]
                    elif (y0 < 0.0) != (y1 < 0.0) and y1 != 0.0:
                        root = als[k] + (als[k + 1] - als[k]) * y0 / (y0 - y1)
                    else:
                        continue
                    if best is None or abs(root) < abs(best):
                        best = root
                if col[-1] == 0.0 and (best is None or abs(als[-1]) < abs(best)):
                    best = als[-1]
                a0.append((best or 0.0) * _DEG)
        self._alpha0 = a0

    # ------------------------------------------------------------------
    # interpolation
    # ------------------------------------------------------------------
    def _cells(self, fz, gamma_deg):
        """Load/camber cell (indices, weights) and the fz -> 0 factor."""
        fzs = self.fz_values
        scale = 1.0
        if fz < fzs[0]:
            scale = fz / fzs[0]     # linear to zero below the lowest load
            fz = fzs[0]
        i, wf = _axis_cell(fzs, fz)
        j, wg = _axis_cell(self.gamma_deg_values, gamma_deg)
        return i, wf, j, wg, scale

    def _lookup(self, i, wf, j, wg, scale, alpha_deg):
        """Trilinear F_y, M_z (already including the low-load factor)."""
        na, ng = self._na, self._ng
        k, wa = _axis_cell(self.alpha_deg_values, alpha_deg)
        i1 = i + 1 if wf > 0.0 else i
        j1 = j + 1 if wg > 0.0 else j
        fy, mz = self._fy, self._mz
        b00 = (i * ng + j) * na + k
        b01 = (i * ng + j1) * na + k
        b10 = (i1 * ng + j) * na + k
        b11 = (i1 * ng + j1) * na + k
        ua = 1.0 - wa
        y00 = fy[b00] * ua + fy[b00 + 1] * wa
        y01 = fy[b01] * ua + fy[b01 + 1] * wa
        y10 = fy[b10] * ua + fy[b10 + 1] * wa
        y11 = fy[b11] * ua + fy[b11 + 1] * wa
        m00 = mz[b00] * ua + mz[b00 + 1] * wa
        m01 = mz[b01] * ua + mz[b01 + 1] * wa
        m10 = mz[b10] * ua + mz[b10 + 1] * wa
        m11 = mz[b11] * ua + mz[b11 + 1] * wa
        ug, uf = 1.0 - wg, 1.0 - wf
        y = (y00 * ug + y01 * wg) * uf + (y10 * ug + y11 * wg) * wf
        m = (m00 * ug + m01 * wg) * uf + (m10 * ug + m11 * wg) * wf
        return y * scale, m * scale

    def _alpha0_at(self, i, wf, j, wg):
        a0, ng = self._alpha0, self._ng
        i1 = i + 1 if wf > 0.0 else i
        j1 = j + 1 if wg > 0.0 else j
        ug = 1.0 - wg
        return ((a0[i * ng + j] * ug + a0[i * ng + j1] * wg) * (1.0 - wf)
                + (a0[i1 * ng + j] * ug + a0[i1 * ng + j1] * wg) * wf)

    # ------------------------------------------------------------------
    # public evaluation (SAE)
    # ------------------------------------------------------------------
    def pure_lateral_and_moment(self, fz, alpha, gamma=0.0):
        """Interpolated pure-slip (F_y, M_z) at kappa = 0 (angles in rad)."""
        if fz <= 0.0:
            return (0.0, 0.0)
        cells = self._cells(fz, gamma / _DEG)
        return self._lookup(*cells, alpha / _DEG)

    def pure_lateral(self, fz, alpha, gamma=0.0):
        return self.pure_lateral_and_moment(fz, alpha, gamma)[0]

    def pure_longitudinal(self, fz, kappa, gamma=0.0):
        """Thesis eq. 2.15 (gamma has no effect)."""
        if fz <= 0.0:
            return 0.0
        dx = (self.mu_x + self.mu_x_per_load * fz) * fz
        return dx * _sin(1.65 * _atan(self.cx_per_load * fz * kappa / (1.65 * dx)))

    def forces(self, fz, kappa, alpha, gamma):
        """Combined-slip (fx, fy, mz) in SAE wheel axes; zeros if fz <= 0."""
        if fz <= 0.0:
            return (0.0, 0.0, 0.0)
        i, wf, j, wg, scale = self._cells(fz, gamma / _DEG)
        a0 = self._alpha0_at(i, wf, j, wg)
        fy0, mz0 = self._lookup(i, wf, j, wg, scale, a0 / _DEG)
        ty = _tan(alpha - a0)
        h = _hypot(kappa, ty)           # = sigma (1 + kappa)
        if h == 0.0:
            return (0.0, fy0, mz0)
        d = 1.0 + kappa
        if d < 0.0:                     # wheel spinning backwards: treat as locked
            d = 0.0
        # equivalent slip angle: tan(alpha_e - a0) = sigma
        ae = _atan2(h, d)
        if ty < 0.0:
            ae = -ae
        fye, mze = self._lookup(i, wf, j, wg, scale, (a0 + ae) / _DEG)
        wy = abs(ty) / h                # |sigma_y| / sigma
        fy = fy0 + wy * (fye - fy0)
        mz = mz0 + wy * (mze - mz0)
        if kappa == 0.0:
            return (0.0, fy, mz)
        # equivalent practical slip kappa_e with |kappa_e/(1+kappa_e)| = sigma
        dx = (self.mu_x + self.mu_x_per_load * fz) * fz
        b = self.cx_per_load * fz / (1.65 * dx)
        if kappa > 0.0:                 # driving: kappa_e = h/(d-h), >= inf past sigma=1
            phi = _atan2(b * h, d - h)
            if phi > _HALF_PI:
                phi = _HALF_PI
        else:                           # braking: kappa_e = -h/(d+h)
            phi = -_atan(b * h / (d + h))
        fx = (abs(kappa) / h) * dx * _sin(1.65 * phi)
        return (fx, fy, mz)

    def cornering_stiffness(self, fz, gamma=0.0):
        """-dF_y/dalpha at alpha = 0 of the interpolant [N/rad] (positive).

        If alpha = 0 is a grid node, the central slope over its neighbours
        (the interpolant has a kink there)."""
        if fz <= 0.0:
            return 0.0
        cells = self._cells(fz, gamma / _DEG)
        als = self.alpha_deg_values
        k, wa = _axis_cell(als, 0.0)
        if wa == 0.0 and 0 < k:
            lo, hi = als[k - 1], als[k + 1]
        elif wa == 1.0 and k + 2 < len(als):
            lo, hi = als[k], als[k + 2]
        else:
            lo, hi = als[k], als[k + 1]
        ylo = self._lookup(*cells, lo)[0]
        yhi = self._lookup(*cells, hi)[0]
        return -(yhi - ylo) / ((hi - lo) * _DEG)

    def longitudinal_stiffness(self, fz):
        return self.cx_per_load * fz if fz > 0.0 else 0.0

    def __repr__(self) -> str:
        return f"TableTyre({self.path!r})"


def _is_float(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def write_table_csv(tyre, path, fz_values, alpha_deg_values, gamma_deg_values,
                    comment: str | None = None) -> None:
    """Sample ``tyre.forces(fz, 0, alpha, gamma)`` (free rolling) on a grid
    into a TableTyre CSV (SAE signs)."""
    path = os.fspath(path)
    lines = []
    if comment:
        lines.extend("# " + c for c in str(comment).splitlines())
    lines.append(",".join(COLUMNS))
    for fz in fz_values:
        for g in gamma_deg_values:
            for a in alpha_deg_values:
                _, fy, mz = tyre.forces(float(fz), 0.0, float(a) * _DEG, float(g) * _DEG)
                lines.append(f"{float(fz)!r},{float(a)!r},{float(g)!r},{fy!r},{mz!r}")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")

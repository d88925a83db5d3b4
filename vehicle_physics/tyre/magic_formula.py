"""Magic Formula 6.1 steady-state tyre model (Pacejka, *Tire and Vehicle
Dynamics*, 3rd ed., ch. 4, eq. 4.E1-4.E78).

Interface in SAE J670 wheel axes (x forward, y right, z down):
``forces(fz, kappa, alpha, gamma) -> (fx, fy, mz)``. The coefficient files
use ISO axes (y left, z up); the conversion is done here:
alpha_ISO = -alpha_SAE, fy_SAE = -fy_ISO, mz_SAE = -mz_ISO, fx and gamma
unchanged. All MF equations below are written in ISO quantities.

Included: pure and combined slip (cosine weighting functions G_xa, G_yk),
load dependence, camber, inflation-pressure terms (evaluated once, the
pressure is a constant of the file: INFLPRES vs NOMPRES), the scaling
factors of [SCALING_COEFFICIENTS], and M_z = -t F'_y + M_zr + s F_x.
Not included: turn slip (zeta_i = 1), speed-dependent friction (LMUV),
low-speed smoothing (the vehicle models guard slip at low speed), M_x, M_y.
Forward rolling is assumed (sgn V_cx = 1; alpha is defined with |V_x|).

Performance: this runs millions of times per simulation, so every
coefficient-only product is formed once in the constructor and the per-call
code uses scalar ``math`` only.
"""

from __future__ import annotations

import math
import warnings

from .tir_file import TirData, TirFormatError, read_tir

__all__ = ["MagicFormulaTyre", "SCALING_FACTORS"]

_atan = math.atan
_sin = math.sin
_cos = math.cos
_sqrt = math.sqrt
_exp = math.exp
_tan = math.tan

# MF 6.1 scaling factors (all default to 1). Unused ones are accepted so a
# file or a caller may set them without error.
SCALING_FACTORS = (
    "LFZO", "LCX", "LMUX", "LEX", "LKX", "LHX", "LVX", "LCY", "LMUY", "LEY",
    "LKY", "LKYC", "LKZC", "LHY", "LVY", "LTR", "LRES", "LXAL", "LYKA",
    "LVYKA", "LS", "LMX", "LVMX", "LMY", "LMP", "LMUV", "LCZ", "LGAX",
    "LGAY", "LGAZ", "LSGKP", "LSGAL", "LGYR", "LKY_", "LMPHI",
)

# Without these the model is degenerate (zero stiffness or zero friction).
REQUIRED_KEYS = ("FNOMIN", "UNLOADED_RADIUS", "PCX1", "PDX1", "PKX1",
                 "PCY1", "PDY1", "PKY1", "PKY2", "PKY4")

_EPS_X = 1e-6   # guards B = K/(C D + eps) at D -> 0 (book 4.E16, 4.E26)
_EPS_Y = 1e-6
_EPS_K = 1e-6   # guards divisions by K_ya (4.E39)
_A_MU = 10.0    # digressive friction factor of LMU' (4.E8)


def _sgn(x: float) -> float:
    return 1.0 if x >= 0.0 else -1.0


# [UNITS] values this implementation reads as they are: the coefficients are evaluated in SI.
_SI_UNITS = {"LENGTH": ("meter", "metre", "m"), "FORCE": ("newton", "n"), "ANGLE": ("radian", "radians", "rad"),
             "MASS": ("kg", "kilogram"), "TIME": ("second", "s", "sec")}


def _check_si_units(tir: TirData) -> None:
    """Refuse a file whose [UNITS] are not SI (its lengths or angles would be misread)."""
    for key, accepted in _SI_UNITS.items():
        value = tir.string(key)
        if value is not None and value.strip().lower() not in accepted:
            raise TirFormatError(f"{tir._where(key)}: [UNITS] {key} = {value!r} is not supported: "
                                 f"convert the file to SI ({accepted[0]})")


def _tyre_side(tir: TirData) -> str:
    """The side the file's tyre is mounted on (TYRESIDE): 'left' (also SYMMETRIC or absent) or 'right'."""
    side = (tir.string("TYRESIDE") or "LEFT").strip().upper()
    if side not in ("LEFT", "RIGHT", "SYMMETRIC"):
        raise TirFormatError(f"{tir._where('TYRESIDE')}: TYRESIDE = {side!r}: expected LEFT, RIGHT or SYMMETRIC")
    return "right" if side == "RIGHT" else "left"


class MagicFormulaTyre:
    """MF 6.1 tyre from a TirData; see module docstring for conventions."""

    def __init__(self, tir: TirData, scaling: dict | None = None):
        if not isinstance(tir, TirData):
            raise TypeError("MagicFormulaTyre needs a TirData; use from_tir(path)")
        self.tir = tir
        tir.require(*REQUIRED_KEYS)
        _check_si_units(tir)
        self.side = _tyre_side(tir)
        fittyp = tir.get("FITTYP")
        if isinstance(fittyp, float) and int(fittyp) not in (61, 62):
            warnings.warn(
                f"{tir.path}: FITTYP {int(fittyp)} is not MF 6.1/6.2; the "
                "MF 6.1 equations are applied to its coefficients",
                stacklevel=2)
        self._build(tir, scaling or {})

    @classmethod
    def from_tir(cls, path, scaling: dict | None = None) -> "MagicFormulaTyre":
        return cls(read_tir(path), scaling)

    # ------------------------------------------------------------------
    # construction: fold every coefficient-only product into one number
    # ------------------------------------------------------------------
    def _build(self, tir: TirData, scaling: dict) -> None:
        def p(key):
            return tir.number(key, 0.0)

        lam = {}
        for key in SCALING_FACTORS:
            lam[key] = tir.number(key, 1.0)
        for key, value in scaling.items():
            k = str(key).upper()
            if k not in lam:
                raise ValueError(f"unknown MF scaling factor {key!r}")
            lam[k] *= float(value)   # a run-time scale multiplies the file's (calibrated) factor
        self.scaling = lam
        if lam["LMUX"] <= 0.0 or lam["LMUY"] <= 0.0 or lam["LFZO"] <= 0.0:
            raise ValueError("LMUX, LMUY and LFZO must be > 0")

        self._r0 = r0 = p("UNLOADED_RADIUS")
        self._fnomin = fnomin = p("FNOMIN")
        if fnomin <= 0.0 or r0 <= 0.0:
            raise TirFormatError(f"{tir.path}: FNOMIN and UNLOADED_RADIUS must be > 0")
        self._cz = tir.number("VERTICAL_STIFFNESS", 0.0) or None

        fz0p = fnomin * lam["LFZO"]                       # 4.E1
        self._fz0p = fz0p
        self._inv_fz0p = 1.0 / fz0p
        nompres = p("NOMPRES")
        inflpres = tir.number("INFLPRES", nompres) if nompres > 0.0 else 0.0
        dpi = (inflpres - nompres) / nompres if nompres > 0.0 else 0.0  # 4.E2b
        self.pressure_increment = dpi

        lmux = lam["LMUX"]                                # no LMUV: LMU* = LMU
        lmuy = lam["LMUY"]
        lmux_p = _A_MU * lmux / (1.0 + (_A_MU - 1.0) * lmux)   # 4.E8
        lmuy_p = _A_MU * lmuy / (1.0 + (_A_MU - 1.0) * lmuy)

        # --- longitudinal, pure slip (4.E9-4.E18)
        self._cx = p("PCX1") * lam["LCX"]
        fpx = (1.0 + p("PPX3") * dpi + p("PPX4") * dpi * dpi) * lmux
        self._mux = (p("PDX1") * fpx, p("PDX2") * fpx, p("PDX3"))
        lex = lam["LEX"]
        self._ex = (p("PEX1") * lex, p("PEX2") * lex, p("PEX3") * lex, p("PEX4"))
        fkx = (1.0 + p("PPX1") * dpi + p("PPX2") * dpi * dpi) * lam["LKX"]
        self._kx = (p("PKX1") * fkx, p("PKX2") * fkx, p("PKX3"))
        self._hx = (p("PHX1") * lam["LHX"], p("PHX2") * lam["LHX"])
        fvx = lam["LVX"] * lmux_p
        self._vx = (p("PVX1") * fvx, p("PVX2") * fvx)

        # --- lateral, pure slip (4.E19-4.E30)
        self._cy = p("PCY1") * lam["LCY"]
        fpy = (1.0 + p("PPY3") * dpi + p("PPY4") * dpi * dpi) * lmuy
        self._muy = (p("PDY1") * fpy, p("PDY2") * fpy, p("PDY3"))
        ley = lam["LEY"]
        self._ey = (p("PEY1") * ley, p("PEY2") * ley, p("PEY3"), p("PEY4"), p("PEY5"))
        ky1 = p("PKY1") * fz0p * (1.0 + p("PPY1") * dpi) * lam["LKY"]
        kyd = 1.0 + p("PPY2") * dpi
        self._ky = (ky1, p("PKY2") * kyd, p("PKY5") * kyd, p("PKY3"), p("PKY4"))
        fkyg = (1.0 + p("PPY5") * dpi) * lam["LKYC"]
        self._kyg = (p("PKY6") * fkyg, p("PKY7") * fkyg)
        fsvg = lam["LKYC"] * lmuy_p
        self._svyg = (p("PVY3") * fsvg, p("PVY4") * fsvg)
        self._hy = (p("PHY1") * lam["LHY"], p("PHY2") * lam["LHY"])
        fvy = lam["LVY"] * lmuy_p
        self._vy = (p("PVY1") * fvy, p("PVY2") * fvy)

        # --- combined slip (4.E50-4.E67)
        lxal = lam["LXAL"]
        self._gxa = (p("RBX1") * lxal, p("RBX3") * lxal, p("RBX2"), p("RCX1"),
                     p("REX1"), p("REX2"), p("RHX1"))
        lyka = lam["LYKA"]
        self._gyk = (p("RBY1") * lyka, p("RBY4") * lyka, p("RBY2"), p("RBY3"),
                     p("RCY1"), p("REY1"), p("REY2"), p("RHY1"), p("RHY2"))
        self._gyk_shift = p("RHY1") != 0.0 or p("RHY2") != 0.0
        lvyka = lam["LVYKA"]
        self._svyk = (p("RVY1") * lvyka, p("RVY2") * lvyka, p("RVY3") * lvyka,
                      p("RVY4"), p("RVY5"), p("RVY6"))
        # S_Vyk only exists if some RVY1-3 and both RVY5, RVY6 are non-zero
        self._has_svyk = ((p("RVY1") != 0.0 or p("RVY2") != 0.0 or p("RVY3") != 0.0)
                          and p("RVY5") != 0.0 and p("RVY6") != 0.0 and lvyka != 0.0)

        # --- aligning moment (4.E31-4.E49, 4.E71-4.E78)
        self._ht = (p("QHZ1"), p("QHZ2"), p("QHZ3"), p("QHZ4"))
        fbt = lam["LKY"] / lmuy
        self._bt = (p("QBZ1") * fbt, p("QBZ2") * fbt, p("QBZ3") * fbt,
                    p("QBZ5"), p("QBZ6"))
        self._ct = p("QCZ1")
        fdt = r0 / fz0p * (1.0 - p("PPZ1") * dpi) * lam["LTR"]
        self._dt = (p("QDZ1") * fdt, p("QDZ2") * fdt, p("QDZ3"), p("QDZ4"))
        self._et = (p("QEZ1"), p("QEZ2"), p("QEZ3"), p("QEZ4"), p("QEZ5"))
        self._br = (p("QBZ9") * fbt, p("QBZ10"))
        fr = r0 * lmuy
        fres = fr * lam["LRES"]
        fkzc = fr * lam["LKZC"]
        fpz2 = 1.0 + p("PPZ2") * dpi
        self._dr = (p("QDZ6") * fres, p("QDZ7") * fres,
                    p("QDZ8") * fpz2 * fkzc, p("QDZ9") * fpz2 * fkzc,
                    p("QDZ10") * fkzc, p("QDZ11") * fkzc)
        fs = r0 * lam["LS"]
        self._s = (p("SSZ1") * fs, p("SSZ2") * fs / fz0p, p("SSZ3") * fs, p("SSZ4") * fs)

    # ------------------------------------------------------------------
    # properties
    # ------------------------------------------------------------------
    @property
    def unloaded_radius(self) -> float:
        return self._r0

    @property
    def vertical_stiffness(self) -> float | None:
        """VERTICAL_STIFFNESS [N/m] of the file (None if absent)."""
        return self._cz

    @property
    def vertical_damping(self) -> float | None:
        """VERTICAL_DAMPING [N s/m] of the file (None if absent)."""
        return self.tir.number("VERTICAL_DAMPING", 0.0) or None

    @property
    def nominal_load(self) -> float:
        """FNOMIN [N] as in the file (the MF reference load is FNOMIN*LFZO)."""
        return self._fnomin

    # ------------------------------------------------------------------
    # pure-slip building blocks (ISO quantities)
    # ------------------------------------------------------------------
    def _fx0(self, fz, dfz, kappa, g2):
        """Pure F_x (4.E9); returns (fx0, K_xk, Dx, Bx, Ex, kx)."""
        mu1, mu2, pdx3 = self._mux
        dx = (mu1 + mu2 * dfz) * (1.0 - pdx3 * g2) * fz
        k1, k2, pkx3 = self._kx
        kxk = fz * (k1 + k2 * dfz) * _exp(pkx3 * dfz)
        cx = self._cx
        bx = kxk / (cx * dx + _EPS_X * _sgn(dx))
        h1, h2 = self._hx
        kx = kappa + h1 + h2 * dfz
        e1, e2, e3, pex4 = self._ex
        ex = (e1 + (e2 + e3 * dfz) * dfz) * (1.0 - pex4 * _sgn(kx))
        if ex > 1.0:
            ex = 1.0
        v1, v2 = self._vx
        x = bx * kx
        fx0 = dx * _sin(cx * _atan(x - ex * (x - _atan(x)))) + fz * (v1 + v2 * dfz)
        return fx0, kxk, dx, bx, ex, kx

    def _fy0(self, fz, dfz, ta, g):
        """Pure F_y (4.E19) at alpha* = ta, gamma* = g.

        Returns (fy0, mu_y, K_ya, S_Hy, S_Vy, By, Dy, Ey, alpha_y)."""
        g2 = g * g
        ky1, ky2, ky5, pky3, pky4 = self._ky
        kya = (ky1 * (1.0 - pky3 * abs(g))
               * _sin(pky4 * _atan(fz * self._inv_fz0p / (ky2 + ky5 * g2))))
        kya_p = kya + _EPS_K * _sgn(kya)
        if g != 0.0:
            sg1, sg2 = self._svyg
            svyg = fz * (sg1 + sg2 * dfz) * g
            kg1, kg2 = self._kyg
            shg = (fz * (kg1 + kg2 * dfz) * g - svyg) / kya_p
        else:
            svyg = shg = 0.0
        h1, h2 = self._hy
        shy = h1 + h2 * dfz + shg
        v1, v2 = self._vy
        svy = fz * (v1 + v2 * dfz) + svyg
        ay = ta + shy
        m1, m2, pdy3 = self._muy
        muy = (m1 + m2 * dfz) * (1.0 - pdy3 * g2)
        dy = muy * fz
        e1, e2, pey3, pey4, pey5 = self._ey
        ey = (e1 + e2 * dfz) * (1.0 + pey5 * g2 - (pey3 + pey4 * g) * _sgn(ay))
        if ey > 1.0:
            ey = 1.0
        cy = self._cy
        by = kya / (cy * dy + _EPS_Y * _sgn(dy))
        x = by * ay
        fy0 = dy * _sin(cy * _atan(x - ey * (x - _atan(x)))) + svy
        return fy0, muy, kya, shy, svy, by, dy, ey, ay

    # ------------------------------------------------------------------
    # public evaluation (SAE)
    # ------------------------------------------------------------------
    def forces(self, fz, kappa, alpha, gamma):
        """Combined-slip (fx, fy, mz) in SAE wheel axes; zeros if fz <= 0."""
        if fz <= 0.0:
            return (0.0, 0.0, 0.0)
        ta = -_tan(alpha)          # alpha* of the ISO equations (4.E3)
        g = _sin(gamma)            # gamma* (4.E4)
        g2 = g * g
        dfz = (fz - self._fz0p) * self._inv_fz0p
        fx0, kxk = self._fx0(fz, dfz, kappa, g2)[:2]
        fy0, muy, kya, shy, svy, by = self._fy0(fz, dfz, ta, g)[:6]

        # F_x = G_xa F_x0 (4.E50-4.E57)
        b1, b3, rbx2, cxa, ex1, ex2, shxa = self._gxa
        bxa = (b1 + b3 * g2) / _sqrt(1.0 + rbx2 * rbx2 * kappa * kappa)
        exa = ex1 + ex2 * dfz
        if exa > 1.0:
            exa = 1.0
        x = bxa * (ta + shxa)
        gxa = _cos(cxa * _atan(x - exa * (x - _atan(x))))
        if shxa != 0.0:
            x = bxa * shxa
            gxa /= _cos(cxa * _atan(x - exa * (x - _atan(x))))
        fx = gxa * fx0

        # F_y = G_yk F_y0 + S_Vyk (4.E58-4.E67)
        b1, b4, rby2, rby3, cyk, ey1, ey2, rhy1, rhy2 = self._gyk
        d = rby2 * (ta - rby3)
        byk = (b1 + b4 * g2) / _sqrt(1.0 + d * d)
        eyk = ey1 + ey2 * dfz
        if eyk > 1.0:
            eyk = 1.0
        shyk = rhy1 + rhy2 * dfz
        x = byk * (kappa + shyk)
        gyk = _cos(cyk * _atan(x - eyk * (x - _atan(x))))
        if self._gyk_shift:
            x = byk * shyk
            gyk /= _cos(cyk * _atan(x - eyk * (x - _atan(x))))
        fy = gyk * fy0
        if self._has_svyk:
            v1, v2, v3, rvy4, rvy5, rvy6 = self._svyk
            d = rvy4 * ta
            dvyk = muy * fz * (v1 + v2 * dfz + v3 * g) / _sqrt(1.0 + d * d)
            fy += dvyk * _sin(rvy5 * _atan(rvy6 * kappa))

        # M_z = -t F'_y + M_zr + s F_x (4.E71-4.E78)
        ag = abs(g)
        q1, q2, q3, q4 = self._ht
        at = ta + q1 + q2 * dfz + (q3 + q4 * dfz) * g                  # 4.E34-35
        kya_p = kya + _EPS_K * _sgn(kya)
        ar = ta + shy + svy / kya_p                                     # 4.E37-38
        bt1, bt2, bt3, qbz5, qbz6 = self._bt
        bt = (bt1 + (bt2 + bt3 * dfz) * dfz) * (1.0 + qbz5 * ag + qbz6 * g2)
        ct = self._ct
        d1, d2, qdz3, qdz4 = self._dt
        dt = fz * (d1 + d2 * dfz) * (1.0 + qdz3 * ag + qdz4 * g2)
        e1, e2, e3, e4, e5 = self._et
        et = (e1 + (e2 + e3 * dfz) * dfz) * (1.0 + (e4 + e5 * g) * 0.6366197723675814
                                             * _atan(bt * ct * at))
        if et > 1.0:
            et = 1.0
        cosp = 1.0 / _sqrt(1.0 + ta * ta)                               # cos'(alpha)
        rk = kxk / kya_p * kappa
        rk2 = rk * rk
        at_eq = _sqrt(at * at + rk2)                                    # 4.E77
        if at < 0.0:
            at_eq = -at_eq
        ar_eq = _sqrt(ar * ar + rk2)                                    # 4.E78
        if ar < 0.0:
            ar_eq = -ar_eq
        x = bt * at_eq
        t = dt * _cos(ct * _atan(x - et * (x - _atan(x)))) * cosp       # 4.E73
        br9, qbz10 = self._br
        br = br9 + qbz10 * by * self._cy
        r1, r2, r3, r4, r5, r6 = self._dr
        dr = fz * ((r1 + r2 * dfz) + ((r3 + r4 * dfz) + (r5 + r6 * dfz) * ag) * g) * cosp
        x = br * ar_eq
        mzr = dr / _sqrt(1.0 + x * x)                                   # cos(atan x), C_r = 1
        # F'_y: lateral force without camber, weighted by G_yk (MF 6.1 4.E74)
        fy_p = gyk * (self._fy0(fz, dfz, ta, 0.0)[0] if g != 0.0 else fy0)
        s1, s2, s3, s4 = self._s
        s = s1 + s2 * fy + (s3 + s4 * dfz) * g                          # 4.E76
        mz = -t * fy_p + mzr + s * fx
        return (fx, -fy, -mz)

    def pure_longitudinal(self, fz, kappa, gamma=0.0):
        """Pure-slip F_x [N] (alpha = 0)."""
        if fz <= 0.0:
            return 0.0
        g = _sin(gamma)
        dfz = (fz - self._fz0p) * self._inv_fz0p
        return self._fx0(fz, dfz, kappa, g * g)[0]

    def pure_lateral(self, fz, alpha, gamma=0.0):
        """Pure-slip F_y [N] (kappa = 0), SAE sign."""
        if fz <= 0.0:
            return 0.0
        dfz = (fz - self._fz0p) * self._inv_fz0p
        return -self._fy0(fz, dfz, -_tan(alpha), _sin(gamma))[0]

    # ------------------------------------------------------------------
    # analytic derivatives and characteristic values
    # ------------------------------------------------------------------
    @staticmethod
    def _mf_slope(b, c, d, e, x):
        """d/dx of D sin(C atan(Bx - E(Bx - atan Bx)))."""
        bx = b * x
        u = bx - e * (bx - _atan(bx))
        du = b * (1.0 - e * (1.0 - 1.0 / (1.0 + bx * bx)))
        return d * _cos(c * _atan(u)) * c / (1.0 + u * u) * du

    def cornering_stiffness(self, fz, gamma=0.0):
        """-dF_y/dalpha at alpha = 0, kappa = 0 [N/rad] (SAE; positive).

        Analytic derivative of the pure-slip MF curve, including the
        horizontal shift (so it is the true slope also with camber)."""
        if fz <= 0.0:
            return 0.0
        dfz = (fz - self._fz0p) * self._inv_fz0p
        _, _, _, _, _, by, dy, ey, ay = self._fy0(fz, dfz, 0.0, _sin(gamma))
        # dFy_SAE/dalpha = dFy_ISO/dalpha* * sec^2(alpha) = dFy_ISO/dalpha* at 0
        return -self._mf_slope(by, self._cy, dy, ey, ay)

    def longitudinal_stiffness(self, fz):
        """dF_x/dkappa at kappa = 0, alpha = gamma = 0 [N per unit slip]."""
        if fz <= 0.0:
            return 0.0
        dfz = (fz - self._fz0p) * self._inv_fz0p
        _, _, dx, bx, ex, kx = self._fx0(fz, dfz, 0.0, 0.0)
        return self._mf_slope(bx, self._cx, dx, ex, kx)

    def friction_coefficients(self, fz, gamma=0.0):
        """Peak friction (|mu_x|, |mu_y|) = |D|/F_z at this load and camber."""
        dfz = (fz - self._fz0p) * self._inv_fz0p
        g = _sin(gamma)
        m1, m2, pdx3 = self._mux
        mux = (m1 + m2 * dfz) * (1.0 - pdx3 * g * g)
        muy = self._fy0(fz, dfz, 0.0, g)[1]
        return abs(mux), abs(muy)

    def __repr__(self) -> str:
        return f"MagicFormulaTyre({self.tir.path!r})"

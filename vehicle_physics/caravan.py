"""The towed caravan: 10 degrees of freedom plus tyre lag states (thesis ch. 2, app. B).

Pure physics, no FMI. `docs/model.md` derives every equation below; the
comments name the equation each block implements. State layout: the
`CaravanState` index constants. Inputs: `CaravanInputs` (link force and moment
on the caravan in caravan axes, total brake torque).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .integrators import check_integrator
from .planar_body import solve_body_rows, symmetric_inverse
from .parameters import (NUMERICS_FILE, defaults_from, numerics_fields, ParameterError, quantity, text,
                         validate_fields)
from .tyre import (Tyre, TyreScales, check_stated_properties, make_tyre, mounted_pair, relaxation_rate,
                   vertical_tyre_force)


_NUMERICS = numerics_fields()   # fields of this record; descriptions and defaults shared with the other vehicle


@dataclass(frozen=True)
@defaults_from("caravan_bailey.toml", NUMERICS_FILE)
class CaravanParameters:
    """Appendix F, test condition 1 (Bailey caravan on an AL-KO chassis)."""
    sprung_mass: float = quantity("kg", "sprung mass", positive=True, typical=(150, 3000))
    unsprung_mass: float = quantity("kg", "unsprung mass of one wheel station", positive=True, typical=(5, 150))
    yaw_inertia: float = quantity("kg m2", "yaw moment of inertia of the whole caravan about its CoG", positive=True, typical=(100, 10000))
    pitch_inertia: float = quantity("kg m2", "pitch moment of inertia of the sprung mass", positive=True, typical=(100, 12000))
    roll_inertia: float = quantity("kg m2", "roll moment of inertia of the sprung mass about its CoG", positive=True, typical=(30, 5000))
    cog_height: float = quantity("m", "sprung-mass CoG height above the road", positive=True, typical=(0.3, 2.5))
    roll_axis_height: float = quantity("m", "roll axis height above the road (cog_height - h1)", nonnegative=True, typical=(0, 1.5))
    hitch_to_axle: float = quantity("m", "tow-ball to axle distance L", positive=True, typical=(1.5, 8))
    hitch_to_cog: float = quantity("m", "tow-ball to whole-caravan CoG distance a_c", positive=True, typical=(1, 8))
    hitch_height: float = quantity("m", "coupling-head (tow-ball centre) height above the road", positive=True, typical=(0.2, 0.8))
    suspension_track: float = quantity("m", "secondary suspension track B", positive=True, typical=(0.5, 2.6))
    tyre_track: float = quantity("m", "tyre contact-patch track B_t", positive=True, typical=(0.8, 2.8))
    spring_rate: float = quantity("N/m", "suspension spring rate per side", positive=True, typical=(5000, 1e+06))
    damping_rate: float = quantity("N.s/m", "suspension damping rate per side", nonnegative=True, typical=(0, 20000))
    wheel_spin_inertia: float = quantity("kg m2", "wheel spin inertia", positive=True)
    tyre_vertical_stiffness: float = quantity("N/m", "tyre vertical stiffness", positive=True, typical=(50000, 1e+06))
    tyre_vertical_damping: float = quantity("N.s/m", "tyre vertical damping", nonnegative=True)
    tyre_free_radius: float = quantity("m", "tyre free (unloaded) radius", positive=True, typical=(0.15, 0.6))
    lateral_relaxation_length: float = quantity("m", "tyre lateral relaxation length (F_y, M_z)", positive=True, typical=(0.01, 3))
    longitudinal_relaxation_length: float = quantity("m", "tyre longitudinal relaxation length (F_x)", positive=True)
    cornering_stiffness_scale: float = quantity("1", "tyre cornering-stiffness scale (a .tir: LKY; a table: F_y and M_z)", positive=True)
    aligning_moment_scale: float = quantity("1", "tyre pneumatic-trail scale (a .tir: LTR; 1 for a table)", nonnegative=True)
    tyre_file: str = text("tyre property file (.tir or .csv), relative to the data folder or absolute")
    gravity: float = _NUMERICS["gravity"]
    min_slip_speed: float = _NUMERICS["min_slip_speed"]
    brake_smoothing_speed: float = _NUMERICS["brake_smoothing_speed"]
    max_substep: float = _NUMERICS["max_substep"]
    substep_stability_fraction: float = _NUMERICS["substep_stability_fraction"]
    unloaded_tyre_fraction: float = _NUMERICS["unloaded_tyre_fraction"]
    integrator: str = _NUMERICS["integrator"]
    formulation: str = text("equations of motion: 'consistent' (docs/model.md) or 'thesis' "
                            "(the thesis' printed roll and yaw equations, eq. 2.6/2.8)")
    hitch_roll_model: str = text("where the link acts in roll: 'roll-axis' (the thesis, eq. b49: the link does no "
                                 "work in roll), 'coupling-head' (at the ball's height above the roll axis) or "
                                 "'through-ball' (the roll axis inclined from the ball down to roll_axis_height "
                                 "below the CoG: roll yaws the body and steers the axle)")
    roll_stiffness_factor: float = quantity(
        "1", "multiplies the springs' roll (left-right antisymmetric) stiffness, not their bounce and pitch "
        "stiffness, as an anti-roll bar would: 1 is Appendix F (docs/validation.md, \"What the thesis' program computed\")",
        positive=True)

    @classmethod
    def baseline(cls) -> "CaravanParameters":
        return cls()   # the defaults are the data file's values (defaults_from)

    def replace(self, **changes: Any) -> "CaravanParameters":
        return dataclasses.replace(self, **changes)


class CaravanInputs(NamedTuple):
    hitch_fx: float = 0.0
    hitch_fy: float = 0.0
    hitch_fz: float = 0.0
    hitch_mz: float = 0.0
    brake_torque: float = 0.0


FORMULATIONS = ("consistent", "thesis")
HITCH_ROLL_MODELS = ("roll-axis", "coupling-head", "through-ball")

# State vector layout. Wheel 1 is right, wheel 2 left (thesis).
X, Y, YAW, U, V, YAW_RATE, PITCH, PITCH_RATE, ROLL, ROLL_RATE, Z, W = range(12)
ZW1, ZW2, ZWD1, ZWD2, OMEGA1, OMEGA2 = range(12, 18)
FX1, FX2, FY1, FY2, MZ1, MZ2 = range(18, 24)
N_STATES = 24
STATE_NAMES = ("x", "y", "yaw", "u", "v", "yaw_rate", "pitch", "pitch_rate", "roll", "roll_rate",
               "z", "w", "z_wheel_1", "z_wheel_2", "zdot_wheel_1", "zdot_wheel_2",
               "omega_1", "omega_2", "fx_1", "fx_2", "fy_1", "fy_2", "mz_1", "mz_2")


@dataclass(frozen=True)
class CaravanStatics:
    """Quantities that follow from the parameters (never stored in data files)."""
    total_mass: float
    sprung_cog_behind_hitch: float   # a_s
    cog_to_axle: float               # l_ax = L - a_c
    sprung_cog_to_axle: float        # l_s = L - a_s
    h1: float                        # sprung CoG above roll axis
    nose_load: float                 # static vertical load on the ball [N]
    suspension_preload: float        # per side [N]
    tyre_load: float                 # per tyre [N]
    z_sprung: float                  # static sprung CoG z [m]
    z_wheel: float                   # static wheel-centre z [m]
    loaded_radius: float


def caravan_statics(p: CaravanParameters) -> CaravanStatics:
    """Static equilibrium of the caravan on level ground with its ball held at hitch_height."""
    m_total = p.sprung_mass + 2.0 * p.unsprung_mass
    a_s = (m_total * p.hitch_to_cog - 2.0 * p.unsprung_mass * p.hitch_to_axle) / p.sprung_mass
    l_s = p.hitch_to_axle - a_s
    nose = p.sprung_mass * p.gravity * l_s / p.hitch_to_axle
    preload = 0.5 * (p.sprung_mass * p.gravity - nose)
    tyre_load = preload + p.unsprung_mass * p.gravity
    loaded_radius = p.tyre_free_radius - tyre_load / p.tyre_vertical_stiffness
    return CaravanStatics(
        total_mass=m_total, sprung_cog_behind_hitch=a_s,
        cog_to_axle=p.hitch_to_axle - p.hitch_to_cog, sprung_cog_to_axle=l_s,
        h1=p.cog_height - p.roll_axis_height, nose_load=nose, suspension_preload=preload,
        tyre_load=tyre_load, z_sprung=-p.cog_height, z_wheel=-loaded_radius,
        loaded_radius=loaded_radius)


def validate_caravan(p: CaravanParameters) -> None:
    """Raise ParameterError naming the first non-physical parameter."""
    validate_fields(p)
    check_integrator(p.integrator)
    if p.formulation not in FORMULATIONS:
        raise ParameterError(f"parameter 'formulation' must be one of {', '.join(FORMULATIONS)}, "
                             f"got {p.formulation!r}")
    if p.hitch_roll_model not in HITCH_ROLL_MODELS:
        raise ParameterError(f"parameter 'hitch_roll_model' must be one of {', '.join(HITCH_ROLL_MODELS)}, "
                             f"got {p.hitch_roll_model!r}")
    if p.roll_axis_height >= p.cog_height:
        raise ParameterError("parameter 'roll_axis_height' must be below 'cog_height'")
    if p.hitch_height >= p.cog_height:
        raise ParameterError("parameter 'hitch_height' must be below 'cog_height'")
    s = caravan_statics(p)
    if p.hitch_roll_model == "through-ball" and s.sprung_cog_behind_hitch <= 0.0:
        raise ParameterError("hitch_roll_model 'through-ball' needs the sprung CoG behind the ball (the roll axis "
                             "runs from the ball back to below it): check 'hitch_to_cog' and 'hitch_to_axle'")
    if s.suspension_preload <= 0.0:
        a_s = s.sprung_cog_behind_hitch
        raise ParameterError(f"the parameters give a non-positive suspension load ({s.suspension_preload:.0f} N "
                             f"per side: a sprung mass of {p.sprung_mass:g} kg with its CoG {abs(a_s):.3g} m "
                             f"{'behind' if a_s >= 0.0 else 'ahead of'} the ball, the axle {p.hitch_to_axle:g} m "
                             "behind it): check 'sprung_mass', 'unsprung_mass', 'hitch_to_cog' and 'hitch_to_axle'")
    if s.loaded_radius <= 0.0:
        raise ParameterError(f"the static tyre load ({s.tyre_load:.0f} N) flattens the tyre: check "
                             "'sprung_mass', 'hitch_to_cog' (ball load) and 'tyre_vertical_stiffness'")


class CaravanModel:
    """Parameters, statics and tyre bundled once; the derivative function reads it."""

    def __init__(self, p: CaravanParameters, tyre: Tyre | None = None, data_dir: Any = None):
        validate_caravan(p)
        self.p = p
        self.s = caravan_statics(p)
        if tyre is None:
            tyre = make_tyre(p.tyre_file, TyreScales(p.cornering_stiffness_scale, p.aligning_moment_scale),
                             data_dir)
            check_stated_properties(tyre, p)
        self.tyre_right, self.tyre = mounted_pair(tyre)   # wheel 1 right, 2 left
        self.thesis = p.formulation == "thesis"
        # The two places the formulations differ (docs/model.md): the roll equation's M_s h1 u r
        # and the yaw equation's M_s h1 u p, both as coefficients of u.
        ms_h1 = p.sprung_mass * self.s.h1
        self.roll_centrifugal_coeff = ms_h1 if self.thesis else 0.0
        self.yaw_roll_rate_coeff = ms_h1 if self.thesis else 0.0
        # T's -M_s h1 u r phi (the consistent formulation's, not the thesis'): besides the roll
        # equation's u r it puts second-order terms into the longitudinal and yaw equations
        self.forward_roll_coeff = 0.0 if self.thesis else ms_h1
        # The wheels move fore and aft with the pitching body, (h_s - R) theta (R the static loaded
        # radius): T's S u q + S v r theta + 1/2 (sum m_w (h_s - R)^2) q^2, in both formulations.
        arm = p.cog_height - self.s.loaded_radius
        self.wheel_pitch_moment = 2.0 * p.unsprung_mass * arm
        self.pitch_inertia_total = p.pitch_inertia + 2.0 * p.unsprung_mass * arm * arm
        # inverses of the longitudinal-pitch and lateral-roll inertia pairs (planar_body)
        self.inverse_pitch_pair = symmetric_inverse(self.s.total_mass, self.wheel_pitch_moment,
                                                    self.pitch_inertia_total)
        # 'through-ball' (docs/model.md): the body rolls about the axis from the ball down to
        # roll_axis_height below the sprung CoG, inclined by eps, so a roll rate p also yaws it (and
        # the axle) at -sin(eps) p. To first order in eps, T gets -sin(eps) I_rot r p, I_rot the
        # yaw inertia of what turns with the body (the sprung mass about its CoG, the axle about
        # its centre): a product of inertia of the roll and yaw rows.
        self.roll_axis_sin = self.roll_yaw_inertia = 0.0
        if p.hitch_roll_model == "through-ball":
            rise, run = p.hitch_height - p.roll_axis_height, self.s.sprung_cog_behind_hitch
            offset = self.s.sprung_cog_behind_hitch - p.hitch_to_cog
            i_rot = (p.yaw_inertia - p.sprung_mass * offset * offset
                     - 2.0 * p.unsprung_mass * self.s.cog_to_axle ** 2)
            self.roll_axis_sin = rise / math.hypot(rise, run)
            self.roll_yaw_inertia = -self.roll_axis_sin * i_rot
        self.roll_inertia_total = p.roll_inertia + ms_h1 * self.s.h1
        self.inverse_roll_pair = symmetric_inverse(self.s.total_mass, ms_h1, self.roll_inertia_total)
        # Height of the coupling head above the roll axis as the equations see it: in the thesis
        # the link does no work in roll (eq. b49), as if the head sat on the roll axis; through the
        # ball it does sit on it.
        self.hitch_roll_arm = (p.hitch_height - p.roll_axis_height if p.hitch_roll_model == "coupling-head"
                               else 0.0)
        self.roll_stiffness_extra = p.roll_stiffness_factor - 1.0   # 0.0 at Appendix F: no change at all


def _turned(a: float, b: float, c: float, s: float) -> tuple[float, float]:
    """The vector (a, b) turned by the angle whose cosine and sine are c, s (x towards y)."""
    return a * c - b * s, a * s + b * c


def caravan_derivatives(x: np.ndarray, inputs: CaravanInputs, m: CaravanModel,
                        wheel_results_out: list | None = None, lag_rates: bool = True) -> np.ndarray:
    """State derivative of the caravan (equations in docs/model.md).

    lag_rates=False leaves the tyre lag rates at 0 and skips the Magic Formula, which only they
    need: for the outputs (accelerations, tyre signals), which the lag states give."""
    p, s, tyre, tyre_r = m.p, m.s, m.tyre, m.tyre_right
    g = p.gravity
    M, Ms, mw = s.total_mass, p.sprung_mass, p.unsprung_mass
    h1, l_ax, l_s, a_s, a_c = s.h1, s.cog_to_axle, s.sprung_cog_to_axle, s.sprung_cog_behind_hitch, p.hitch_to_cog
    half_b, half_bt = 0.5 * p.suspension_track, 0.5 * p.tyre_track
    R0, kt, ct = p.tyre_free_radius, p.tyre_vertical_stiffness, p.tyre_vertical_damping

    (xx, yy, psi, u, v, r, theta, q, phi, pr, z, w,
     zw1, zw2, zwd1, zwd2, om1, om2, fx1, fx2, fy1, fy2, mz1, mz2) = x.tolist()
    fhx, fhy, fhz, mhz, brake = inputs
    sin_e = m.roll_axis_sin
    if sin_e:   # through the ball the link's force comes in the drawbar's axes (drawbar_yaw)
        c_d, s_d = math.cos(sin_e * phi), -math.sin(sin_e * phi)
        fhx, fhy = _turned(fhx, fhy, c_d, s_d)

    # Suspension (thesis 2.11-2.12): compression positive, preload at the static position.
    dz_body = z - s.z_sprung + l_s * theta
    d1 = dz_body + half_b * phi - (zw1 - s.z_wheel)
    d2 = dz_body - half_b * phi - (zw2 - s.z_wheel)
    dd_body = w + l_s * q
    dd1 = dd_body + half_b * pr - zwd1
    dd2 = dd_body - half_b * pr - zwd2
    # roll_stiffness_factor lam scales the springs' antisymmetric deflection only, as an anti-roll
    # bar would: potential k (d_sym^2 + lam d_anti^2), conservative; lam = 1: Appendix F.
    d_anti = m.roll_stiffness_extra * (half_b * phi - 0.5 * (zw1 - zw2))
    fs1 = s.suspension_preload + p.spring_rate * (d1 + d_anti) + p.damping_rate * dd1
    fs2 = s.suspension_preload + p.spring_rate * (d2 - d_anti) + p.damping_rate * dd2

    # Tyre vertical forces (2.14), compression only.
    fz1 = vertical_tyre_force(zw1 + R0, zwd1, kt, ct)
    fz2 = vertical_tyre_force(zw2 + R0, zwd2, kt, ct)
    rl1 = R0 - max(zw1 + R0, 0.0)
    rl2 = R0 - max(zw2 + R0, 0.0)

    # Contact-point velocities, slips (2.29-2.30) and steady-state tyre forces. Through the ball
    # the axle turns with the rolling body by delta = -sin(eps) phi (a roll steer): velocities
    # into its axes, and its wheel-axis forces back into the frame's below.
    vmin = p.min_slip_speed
    r_axle = r - sin_e * pr
    vx1 = u - r_axle * half_bt
    vx2 = u + r_axle * half_bt
    vy = vy1 = vy2 = v - r * l_ax
    if sin_e:
        vx1, vy1 = _turned(vx1, vy, c_d, -s_d)   # frame -> axle: turned back by delta
        vx2, vy2 = _turned(vx2, vy, c_d, -s_d)
    den1 = max(abs(vx1), vmin)
    den2 = max(abs(vx2), vmin)
    alpha1 = math.atan2(vy1, den1)
    alpha2 = math.atan2(vy2, den2)
    kappa1 = (om1 * rl1 - vx1) / den1
    kappa2 = (om2 * rl2 - vx2) / den2
    # The lag states (fx1_lag ...) relax towards the steady forces; the forces that act are
    # the lag states, or nothing while a wheel is off the ground (its lag then decays to 0).
    fx1_lag, fx2_lag, fy1_lag, fy2_lag, mz1_lag, mz2_lag = fx1, fx2, fy1, fy2, mz1, mz2
    if fz1 > 0.0:
        fx1_ss, fy1_ss, mz1_ss = (tyre_r.forces(fz1, kappa1, alpha1, phi) if lag_rates
                                  else (fx1_lag, fy1_lag, mz1_lag))
    else:
        fx1_ss = fy1_ss = mz1_ss = 0.0
        fx1 = fy1 = mz1 = 0.0
    if fz2 > 0.0:
        fx2_ss, fy2_ss, mz2_ss = (tyre.forces(fz2, kappa2, alpha2, phi) if lag_rates
                                  else (fx2_lag, fy2_lag, mz2_lag))
    else:
        fx2_ss = fy2_ss = mz2_ss = 0.0
        fx2 = fy2 = mz2 = 0.0
    if wheel_results_out is not None:
        wheel_results_out[:] = [fz1, fz2, alpha1, alpha2, kappa1, kappa2, fx1, fx2, fy1, fy2, mz1, mz2]
    fxw1, fxw2 = fx1, fx2   # along the wheels: what spins them
    if sin_e:   # wheel axes -> frame; the turning axle's tyre moments do work in roll
        fx1, fy1 = _turned(fx1, fy1, c_d, s_d)
        fx2, fy2 = _turned(fx2, fy2, c_d, s_d)

    # Translational and roll motion: lateral and roll are coupled through M_s h1.
    fx_tot = fx1 + fx2 + fhx
    fy_tot = fy1 + fy2 + fhy
    h_h_ra = m.hitch_roll_arm
    roll_moment = Ms * g * h1 * math.sin(phi) - half_b * (fs1 - fs2) + h_h_ra * fhy
    # Thesis (2.8): M_s h1 dv/dt, not M_s h1 (dv/dt + u r), on the left: its u r part moved right.
    roll_moment += m.roll_centrifugal_coeff * u * r
    if sin_e:   # a roll d(phi) turns the axle and the drawbar by -sin(eps) d(phi) about the axis
        roll_moment -= sin_e * (half_bt * (fx2 - fx1) + mz1 + mz2 + mhz)
    # Yaw of the whole caravan (2.6). In the consistent formulation the thesis' M_s h1 u p
    # term cancels against the change of the roll-displaced CoG's moment of momentum
    # (docs/model.md). The ball's arms include the pitch and roll shifts of the coupling
    # head (hitch_kinematics).
    dz_h = p.cog_height - p.hitch_height
    yaw_moment = ((a_c + dz_h * theta) * fhy - h_h_ra * phi * fhx - l_ax * (fy1 + fy2) + mz1 + mz2
                  + half_bt * (fx2 - fx1) + mhz)
    yaw_moment -= m.yaw_roll_rate_coeff * u * pr   # thesis (2.6): + M_s h1 u p on the left

    # Pitch of the sprung mass about its CoG: the moments of the springs, the link, the tyres'
    # longitudinal forces at the wheel centres and the brakes' reaction.
    tb = 0.5 * brake
    tb1 = tb * math.tanh(om1 / p.brake_smoothing_speed)
    tb2 = tb * math.tanh(om2 / p.brake_smoothing_speed)
    hs = p.cog_height
    pitch_moment = (-l_s * (fs1 + fs2) + (hs - p.hitch_height) * fhx - a_s * fhz
                    + (hs - rl1) * fx1 + (hs - rl2) * fx2 - tb1 - tb2)

    # Lagrange's equations of T (docs/model.md), with c the coefficient of its -c u r phi (M_s h1
    # consistent, 0 thesis) and S of its S u q + S v r theta (the wheels' fore-aft motion), the
    # velocity products on the right; the five body rows solved together (planar_body).
    c, S = m.forward_roll_coeff, m.wheel_pitch_moment
    bu = fx_tot + r * (M * v + (Ms * h1 + c) * pr + S * r * theta)
    bq = pitch_moment + S * v * r
    by = fy_tot - r * (2.0 * S * q - c * r * phi)
    bn = yaw_moment - c * v * r * phi
    du, dq, a_y, dp, dr = solve_body_rows(*m.inverse_pitch_pair, *m.inverse_roll_pair, p.yaw_inertia, c * phi,
                                          S * theta, bu, bq, by, roll_moment, bn, m.roll_yaw_inertia)
    dv = a_y - u * r

    # Bounce, wheels, spins.
    dw = g - (fs1 + fs2 - fhz) / Ms
    dzwd1 = g + (fs1 - fz1) / mw
    dzwd2 = g + (fs2 - fz2) / mw
    dom1 = (-fxw1 * rl1 - tb1) / p.wheel_spin_inertia
    dom2 = (-fxw2 * rl2 - tb2) / p.wheel_spin_inertia

    # Tyre lags (2.19): first order in distance rolled.
    sig_x, sig_y = p.longitudinal_relaxation_length, p.lateral_relaxation_length
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array((
        u * cpsi - v * spsi, u * spsi + v * cpsi, r, du, dv, dr, q, dq, pr, dp, w, dw,
        zwd1, zwd2, dzwd1, dzwd2, dom1, dom2,
        relaxation_rate(fx1_lag, fx1_ss, vx1, sig_x), relaxation_rate(fx2_lag, fx2_ss, vx2, sig_x),
        relaxation_rate(fy1_lag, fy1_ss, vx1, sig_y), relaxation_rate(fy2_lag, fy2_ss, vx2, sig_y),
        relaxation_rate(mz1_lag, mz1_ss, vx1, sig_y), relaxation_rate(mz2_lag, mz2_ss, vx2, sig_y)))


def hitch_kinematics(x: np.ndarray, m: CaravanModel) -> tuple[float, float, float, float, float, float]:
    """Inertial position and velocity of the coupling head (docs/model.md, tow-ball position)."""
    p, s = m.p, m.s
    psi, u, v, r = x[YAW], x[U], x[V], x[YAW_RATE]
    theta, q, phi, pr = x[PITCH], x[PITCH_RATE], x[ROLL], x[ROLL_RATE]
    dz_h = p.cog_height - p.hitch_height
    h_above_axis = m.hitch_roll_arm
    xb = p.hitch_to_cog + dz_h * theta
    yb = h_above_axis * phi
    vxb = u - r * yb + dz_h * q
    vyb = v + r * xb + h_above_axis * pr
    c, sn = math.cos(psi), math.sin(psi)
    return (x[X] + xb * c - yb * sn, x[Y] + xb * sn + yb * c,
            x[Z] + dz_h - s.sprung_cog_behind_hitch * theta,
            vxb * c - vyb * sn, vxb * sn + vyb * c, x[W] - s.sprung_cog_behind_hitch * q)


def caravan_initial_state(m: CaravanModel, speed: float, hitch_x: float = 0.0, hitch_y: float = 0.0,
                          yaw: float = 0.0) -> np.ndarray:
    """Steady straight running at `speed` with the ball at (hitch_x, hitch_y) and the static nose load.

    The caravan has no drag or rolling resistance, so the static loads hold at
    speed; the wheel spin is set so the tyre's longitudinal force is zero and
    the lag states start at their steady values (a tyre file with ply-steer or
    conicity offsets keeps those forces from t = 0 instead of building them up).
    """
    if not math.isfinite(speed) or speed < 0.0:
        raise ParameterError(f"initial speed must be finite and >= 0, got {speed!r}")
    p, s = m.p, m.s
    x = np.zeros(N_STATES)
    x[YAW] = yaw
    x[X] = hitch_x - p.hitch_to_cog * math.cos(yaw)
    x[Y] = hitch_y - p.hitch_to_cog * math.sin(yaw)
    x[U] = speed
    x[Z] = s.z_sprung
    x[ZW1] = x[ZW2] = s.z_wheel
    kappa = _free_rolling_slip(m.tyre, s.tyre_load)
    omega = speed * (1.0 + kappa) / s.loaded_radius
    x[OMEGA1] = x[OMEGA2] = omega
    x[FX1], x[FY1], x[MZ1] = m.tyre_right.forces(s.tyre_load, kappa, 0.0, 0.0)
    x[FX2], x[FY2], x[MZ2] = m.tyre.forces(s.tyre_load, kappa, 0.0, 0.0)
    return x


def _free_rolling_slip(tyre: Any, fz: float) -> float:
    """Slip at which the tyre's longitudinal force vanishes (0 for a tyre without offsets)."""
    lo, hi = -0.05, 0.05
    f_lo = tyre.forces(fz, lo, 0.0, 0.0)[0]
    if f_lo * tyre.forces(fz, hi, 0.0, 0.0)[0] > 0.0:
        return 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        f_mid = tyre.forces(fz, mid, 0.0, 0.0)[0]
        if f_mid == 0.0:
            return mid
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# The unit's inputs (name, unit, description), in the order of its input record.
CARAVAN_INPUTS = (
    ("hitch_fx", "N", "link force on the caravan at the coupling, caravan x"),
    ("hitch_fy", "N", "link force on the caravan at the coupling, caravan y"),
    ("hitch_fz", "N", "link force on the caravan at the coupling, caravan z (down)"),
    ("hitch_mz", "N.m", "link yaw moment on the caravan"),
    ("brake_torque", "N.m", "total caravan brake torque, split evenly"),
)

# The unit's outputs (name, unit, description): what the FMU publishes, computed below.
CARAVAN_OUTPUTS = (
    ("hitch_x", "m", "inertial X of the coupling head"),
    ("hitch_y", "m", "inertial Y of the coupling head"),
    ("hitch_z", "m", "inertial Z (down) of the coupling head"),
    ("hitch_vx", "m/s", "inertial X velocity of the coupling head"),
    ("hitch_vy", "m/s", "inertial Y velocity of the coupling head"),
    ("hitch_vz", "m/s", "inertial Z velocity of the coupling head"),
    ("yaw", "rad", "caravan yaw angle (its drawbar's heading)"),
    ("yaw_rate", "rad/s", "caravan yaw rate (its drawbar's)"),
    ("static_nose_load", "N", "static vertical load on the ball implied by the parameters"),
    ("x", "m", "inertial X of the CoG"),
    ("y", "m", "inertial Y of the CoG"),
    ("speed", "m/s", "forward velocity u"),
    ("lateral_velocity", "m/s", "lateral velocity v"),
    ("roll", "rad", "sprung-mass roll angle"),
    ("roll_rate", "rad/s", "roll rate"),
    ("pitch", "rad", "sprung-mass pitch angle"),
    ("pitch_rate", "rad/s", "pitch rate"),
    ("bounce", "m", "sprung CoG displacement from static (down)"),
    ("lateral_acceleration", "m/s2", "lateral acceleration of the CoG"),
    ("tyre_load_1", "N", "right tyre vertical load"),
    ("tyre_load_2", "N", "left tyre vertical load"),
    ("slip_angle_1", "rad", "right tyre slip angle"),
    ("slip_angle_2", "rad", "left tyre slip angle"),
    ("slip_ratio_1", "1", "right tyre longitudinal slip"),
    ("slip_ratio_2", "1", "left tyre longitudinal slip"),
    ("tyre_fx_1", "N", "right tyre longitudinal force"),
    ("tyre_fx_2", "N", "left tyre longitudinal force"),
    ("tyre_fy_1", "N", "right tyre lateral force"),
    ("tyre_fy_2", "N", "left tyre lateral force"),
    ("tyre_mz_1", "N.m", "right tyre aligning moment"),
    ("tyre_mz_2", "N.m", "left tyre aligning moment"),
)


def caravan_tyre_loads(x: np.ndarray, p: CaravanParameters) -> list[float]:
    """Vertical loads of the right and left tyre from the state (eq. 2.14, as in caravan_derivatives) [N]."""
    return [vertical_tyre_force(x[zw] + p.tyre_free_radius, x[zwd], p.tyre_vertical_stiffness,
                                p.tyre_vertical_damping) for zw, zwd in ((ZW1, ZWD1), (ZW2, ZWD2))]


def drawbar_yaw(x, m: CaravanModel) -> tuple[float, float]:
    """(yaw, yaw rate) of the drawbar, the body the link acts on: the frame's, less sin(eps) times
    the roll and its rate where the body rolls about the axis through the ball (docs/model.md)."""
    sin_e = m.roll_axis_sin
    return x[YAW] - sin_e * x[ROLL], x[YAW_RATE] - sin_e * x[ROLL_RATE]


def caravan_state_outputs(x: np.ndarray, m: CaravanModel) -> dict[str, float]:
    """The signals that follow from the state alone: the link's inputs and the motion."""
    x = x.tolist()   # Python floats: cheaper arithmetic than numpy scalars, and plain output values
    hx, hy, hz, hvx, hvy, hvz = hitch_kinematics(x, m)
    yaw, yaw_rate = drawbar_yaw(x, m)
    return {
        "hitch_x": hx, "hitch_y": hy, "hitch_z": hz,
        "hitch_vx": hvx, "hitch_vy": hvy, "hitch_vz": hvz,
        "yaw": yaw, "yaw_rate": yaw_rate, "x": x[X], "y": x[Y], "speed": x[U],
        "lateral_velocity": x[V], "roll": x[ROLL], "roll_rate": x[ROLL_RATE],
        "pitch": x[PITCH], "pitch_rate": x[PITCH_RATE], "bounce": x[Z] - m.s.z_sprung,
    }


def caravan_outputs(x: np.ndarray, inputs: CaravanInputs, m: CaravanModel) -> dict[str, float]:
    """Signals for the link, the driver and the user: caravan_state_outputs plus the
    acceleration and tyre signals of one derivative evaluation (no feedthrough to the link)."""
    tyre_data: list = []
    dx = caravan_derivatives(x, inputs, m, tyre_data, lag_rates=False)
    fz1, fz2, a1, a2, k1, k2, fx1, fx2, fy1, fy2, mz1, mz2 = tyre_data
    out = caravan_state_outputs(x, m)
    out.update({
        # Lateral acceleration of the whole caravan's CoG (rigid-body part).
        "lateral_acceleration": dx[V] + x[U] * x[YAW_RATE],
        "tyre_load_1": fz1, "tyre_load_2": fz2, "slip_angle_1": a1, "slip_angle_2": a2,
        "slip_ratio_1": k1, "slip_ratio_2": k2, "tyre_fx_1": fx1, "tyre_fx_2": fx2,
        "tyre_fy_1": fy1, "tyre_fy_2": fy2, "tyre_mz_1": mz1, "tyre_mz_2": mz2,
    })
    return out


def mechanical_energy(x: np.ndarray, m: CaravanModel) -> float:
    """Kinetic + gravity + spring energy about the static state (docs/model.md); for tests."""
    p, s = m.p, m.s
    g, Ms, mw, h1 = p.gravity, p.sprung_mass, p.unsprung_mass, s.h1
    u, v, r, q, pr, w = x[U], x[V], x[YAW_RATE], x[PITCH_RATE], x[ROLL_RATE], x[W]
    # the -M_s h1 phi u r term: the rolled CoG's forward velocity is u - r h1 phi (the thesis'
    # eq. b20 leaves it out, and its equations follow from the kinetic energy without it)
    forward_roll = 0.0 if m.thesis else Ms * h1 * x[ROLL] * u * r
    kinetic = (0.5 * s.total_mass * (u * u + v * v) + Ms * h1 * v * pr - forward_roll
               + m.wheel_pitch_moment * (u * q + v * r * x[PITCH])
               + 0.5 * m.roll_inertia_total * pr * pr + 0.5 * p.yaw_inertia * r * r + m.roll_yaw_inertia * r * pr
               + 0.5 * m.pitch_inertia_total * q * q + 0.5 * Ms * w * w
               + 0.5 * mw * (x[ZWD1] ** 2 + x[ZWD2] ** 2)
               + 0.5 * p.wheel_spin_inertia * (x[OMEGA1] ** 2 + x[OMEGA2] ** 2))
    gravity = (-Ms * g * (x[Z] - s.z_sprung) + Ms * g * h1 * (math.cos(x[ROLL]) - 1.0)
               - mw * g * (x[ZW1] + x[ZW2] - 2.0 * s.z_wheel))
    dz_body = x[Z] - s.z_sprung + s.sprung_cog_to_axle * x[PITCH]
    half_b = 0.5 * p.suspension_track
    springs = 0.0
    for d in (dz_body + half_b * x[ROLL] - (x[ZW1] - s.z_wheel),
              dz_body - half_b * x[ROLL] - (x[ZW2] - s.z_wheel)):
        springs += s.suspension_preload * d + 0.5 * p.spring_rate * d * d
    for zw in (x[ZW1], x[ZW2]):
        defl = zw + p.tyre_free_radius
        if defl > 0.0:
            springs += 0.5 * p.tyre_vertical_stiffness * defl * defl
    # roll_stiffness_factor: k (lam - 1) d_anti^2 more in the springs (an anti-roll bar's energy)
    extra = p.roll_stiffness_factor - 1.0
    springs += extra * p.spring_rate * (half_b * x[ROLL] - 0.5 * (x[ZW1] - x[ZW2])) ** 2
    return kinetic + gravity + springs

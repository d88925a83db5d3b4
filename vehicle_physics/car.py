"""The towing car: 14 degrees of freedom plus tyre lag states (thesis 2.4.11-2.4.18, app. C, F2).

A 1991 Ford Sierra 1.8 LX. Pure physics, no FMI. `docs/car.md` derives every
equation below in the style of the caravan in `docs/model.md`: a yaw-following
frame on the ground below the whole car's CoG; the sprung mass bounces,
pitches about its own CoG and rolls about the roll axis through the two
kinematic roll centres; the four wheel stations are point masses that move
with the body horizontally and vertically on their own; four wheel spins;
lagged tyre forces (thesis eq. 2.19).

Public API:
    CarParameters, CarInputs, CarDerived, derive_car(p), car_tyres(p, ...),
    CarModel(p, tyres=None)                 -- p, derived and tyres bundled (m below)
    car_derivatives(x, inputs, m, wheel_results_out=None) -> np.ndarray
    car_outputs(x, inputs, m) -> dict, car_state_outputs(x, m) -> dict (no derivative)
    hitch_kinematics(x, m) -> (x, y, z, vx, vy, vz) of the tow-ball centre
    car_initial_state(m, speed, *, hitch_fz=0, hitch_fx=0, ...) -> (x0, drive_torque)
    mechanical_energy(x, m) -> float
(the caravan's functions take the state and the model in the same order: vehicle_physics.caravan;
the car's trim takes its hitch loads and placement by keyword only)
State layout: the index constants below (N_STATES = 36). Wheels: 1 front
right, 2 front left, 3 rear right, 4 rear left.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Sequence

import numpy as np

from .equilibrium import EquilibriumError, newton_solve
from .integrators import check_integrator
from .planar_body import solve_body_rows, symmetric_inverse
from .parameters import (NUMERICS_FILE, defaults_from, numerics_fields, ParameterError, quantity, text,
                         validate_fields)
from .tyre import (Tyre, TyreScales, check_stated_properties, make_tyre, mounted_pair, relaxation_rate,
                   vertical_tyre_force)



def _q(unit: str, description: str, **kw: Any) -> Any:
    return quantity(unit, description, **kw)


_NUMERICS = numerics_fields()   # fields of this record; descriptions and defaults shared with the other vehicle


@dataclass(frozen=True)
@defaults_from("car_sierra.toml", NUMERICS_FILE)
class CarParameters:
    """Appendix F2 (and table 4.2) of the thesis: the Ford Sierra 1.8 LX."""
    # masses and inertias
    sprung_mass: float = _q("kg", "sprung mass", positive=True, typical=(400, 4000))
    unsprung_mass_front: float = _q("kg", "unsprung mass of one front wheel station", positive=True, typical=(10, 150))
    unsprung_mass_rear: float = _q("kg", "unsprung mass of one rear wheel station", positive=True, typical=(10, 150))
    yaw_inertia: float = _q("kg m2", "yaw moment of inertia of the whole car about its CoG", positive=True, typical=(300, 12000))
    pitch_inertia: float = _q("kg m2", "pitch moment of inertia of the sprung mass", positive=True, typical=(300, 12000))
    roll_inertia: float = _q("kg m2", "roll moment of inertia of the sprung mass about its CoG", positive=True, typical=(50, 3000))
    # geometry
    wheelbase: float = _q("m", "wheelbase", positive=True, typical=(1.8, 4.5))
    front_axle_to_cog: float = _q("m", "front axle to the whole car's CoG (horizontal)", positive=True, typical=(0.3, 3))
    track: float = _q("m", "nominal track width (moment arms of the wheel stations)", positive=True, typical=(1, 2.2))
    cog_height: float = _q("m", "whole car's CoG height above the road (table 4.2)", positive=True, typical=(0.2, 1.5))
    cog_to_hitch: float = _q("m", "whole car's CoG to the tow-ball centre (horizontal)", positive=True, typical=(1, 5))
    hitch_below_rear_eyebrow: float = _q("m", "tow-ball centre below the rear eyebrow", positive=True)
    eyebrow_z_front: float = _q("m", "front eyebrow height at the design state (z down)")
    eyebrow_z_rear: float = _q("m", "rear eyebrow height at the design state (z down)")
    eyebrow_front_minus_rear_at_zero_pitch: float = _q(
        "m", "front minus rear eyebrow z at zero pitch (front eyebrow 3 mm higher)")
    wheel_z_front: float = _q("m", "front wheel-centre height at the design state (z down)")
    wheel_z_rear: float = _q("m", "rear wheel-centre height at the design state (z down)")
    reference_ride_height_front: float = _q("m", "front ride height at which the polynomials are centred", positive=True)
    reference_ride_height_rear: float = _q("m", "rear ride height at which the polynomials are centred", positive=True)
    # suspension kinematics: polynomials in the ride-height change x (x > 0 rebound)
    # (the polynomials' constants are not parameters: the half track at the design state is track/2,
    # the springs' preload follows from the statics; car_sierra.toml keeps Appendix F's values)
    half_track_front_1: float = _q("m/m", "front half track, 1st coefficient")
    half_track_front_2: float = _q("1/m", "front half track, 2nd coefficient")
    half_track_rear_1: float = _q("m/m", "rear half track, 1st coefficient")
    half_track_rear_2: float = _q("1/m", "rear half track, 2nd coefficient")
    camber_front_0: float = _q("rad", "front camber to the body (top outward +), constant")
    camber_front_1: float = _q("rad/m", "front camber, 1st coefficient")
    camber_front_2: float = _q("rad/m2", "front camber, 2nd coefficient")
    camber_rear_0: float = _q("rad", "rear camber to the body (top outward +), constant")
    camber_rear_1: float = _q("rad/m", "rear camber, 1st coefficient")
    camber_rear_2: float = _q("rad/m2", "rear camber, 2nd coefficient (not in Appendix F)")
    toe_front_0: float = _q("rad", "front toe-in (bump steer), constant")
    toe_front_1: float = _q("rad/m", "front toe-in, 1st coefficient")
    toe_front_2: float = _q("rad/m2", "front toe-in, 2nd coefficient")
    toe_rear_0: float = _q("rad", "rear toe-in (bump steer), constant")
    toe_rear_1: float = _q("rad/m", "rear toe-in, 1st coefficient")
    toe_rear_2: float = _q("rad/m2", "rear toe-in, 2nd coefficient")
    # compliance steer
    steer_per_side_force_front: float = _q("rad/N", "front road-wheel steer per tyre side force")
    steer_per_side_force_rear: float = _q("rad/N", "rear road-wheel steer per tyre side force")
    toe_per_longitudinal_force_front: float = _q("rad/N", "front toe-in per tyre longitudinal force")
    toe_per_longitudinal_force_front_2: float = _q("rad/N2", "front toe-in, 2nd coefficient in the longitudinal force")
    toe_per_longitudinal_force_rear: float = _q("rad/N", "rear toe-in per tyre longitudinal force")
    toe_per_longitudinal_force_rear_2: float = _q("rad/N2", "rear toe-in, 2nd coefficient in the longitudinal force")
    # springs: single-wheel bounce force vs the axle's mean ride-height change
    spring_front_1: float = _q("N/m", "front bounce force, 1st coefficient")
    spring_front_2: float = _q("N/m2", "front bounce force, 2nd coefficient")
    spring_front_3: float = _q("N/m3", "front bounce force, 3rd coefficient")
    spring_rear_1: float = _q("N/m", "rear bounce force, 1st coefficient")
    spring_rear_2: float = _q("N/m2", "rear bounce force, 2nd coefficient")
    spring_rear_3: float = _q("N/m3", "rear bounce force, 3rd coefficient")
    roll_stiffness_front: float = _q("N/rad", "front roll (anti-roll) force per wheel per radian of ride-height difference", nonnegative=True)
    roll_stiffness_rear: float = _q("N/rad", "rear roll (anti-roll) force per wheel per radian of ride-height difference", nonnegative=True)
    # dampers: force vs damper velocity (compression > 0, rebound < 0, signed)
    damper_ratio_front: float = _q("1", "front damper to wheel movement ratio", positive=True)
    damper_ratio_rear: float = _q("1", "rear damper to wheel movement ratio", positive=True)
    damper_front_compression_1: float = _q("N.s/m", "front damper compression, 1st coefficient")
    damper_front_compression_2: float = _q("N.s2/m2", "front damper compression, 2nd coefficient")
    damper_front_compression_3: float = _q("N.s3/m3", "front damper compression, 3rd coefficient")
    damper_front_compression_4: float = _q("N.s4/m4", "front damper compression, 4th coefficient")
    damper_front_compression_5: float = _q("N.s5/m5", "front damper compression, 5th coefficient")
    damper_front_rebound_1: float = _q("N.s/m", "front damper rebound, 1st coefficient")
    damper_front_rebound_2: float = _q("N.s2/m2", "front damper rebound, 2nd coefficient")
    damper_front_rebound_3: float = _q("N.s3/m3", "front damper rebound, 3rd coefficient")
    damper_front_rebound_4: float = _q("N.s4/m4", "front damper rebound, 4th coefficient")
    damper_front_rebound_5: float = _q("N.s5/m5", "front damper rebound, 5th coefficient")
    damper_rear_compression_1: float = _q("N.s/m", "rear damper compression, 1st coefficient")
    damper_rear_compression_2: float = _q("N.s2/m2", "rear damper compression, 2nd coefficient")
    damper_rear_compression_3: float = _q("N.s3/m3", "rear damper compression, 3rd coefficient")
    damper_rear_compression_4: float = _q("N.s4/m4", "rear damper compression, 4th coefficient")
    damper_rear_compression_5: float = _q("N.s5/m5", "rear damper compression, 5th coefficient")
    damper_rear_rebound_1: float = _q("N.s/m", "rear damper rebound, 1st coefficient")
    damper_rear_rebound_2: float = _q("N.s2/m2", "rear damper rebound, 2nd coefficient")
    damper_rear_rebound_3: float = _q("N.s3/m3", "rear damper rebound, 3rd coefficient")
    damper_rear_rebound_4: float = _q("N.s4/m4", "rear damper rebound, 4th coefficient")
    damper_rear_rebound_5: float = _q("N.s5/m5", "rear damper rebound, 5th coefficient")
    # steering, driveline, aerodynamics
    steering_ratio: float = _q("1", "steering-wheel to road-wheel angle ratio (linear rack)", positive=True)
    brake_split: float = _q("1", "front to rear brake torque ratio", nonnegative=True)
    drive_axle: str = text("driven axle: 'rear', 'front' or 'all' (torque split evenly)")
    frontal_area: float = _q("m2", "frontal area", nonnegative=True)
    drag_coefficient: float = _q("1", "aerodynamic drag coefficient", nonnegative=True)
    side_force_slope: float = _q("1/rad", "aerodynamic side force coefficient per relative wind angle (not thesis data)", nonnegative=True)
    air_density: float = _q("kg/m3", "air density", nonnegative=True)
    # wheels and tyres
    wheel_spin_inertia: float = _q("kg m2", "wheel spin inertia", positive=True)
    tyre_vertical_stiffness: float = _q("N/m", "tyre vertical stiffness", positive=True)
    tyre_vertical_damping: float = _q("N.s/m", "tyre vertical damping", nonnegative=True)
    tyre_free_radius: float = _q("m", "tyre free (unloaded) radius", positive=True)
    lateral_relaxation_length: float = _q("m", "tyre lateral relaxation length (F_y, M_z)", positive=True)
    longitudinal_relaxation_length: float = _q("m", "tyre longitudinal relaxation length (F_x)", positive=True)
    longitudinal_stiffness_factor: float = _q("1", "C_x / F_z per unit slip; used by a .csv table tyre only", positive=True)
    cornering_stiffness_scale: float = _q("1", "tyre cornering-stiffness scale (a .tir: LKY; a table: F_y and M_z)", positive=True)
    aligning_moment_scale: float = _q("1", "tyre pneumatic-trail scale (a .tir: LTR; 1 for a table)", nonnegative=True)
    tyre_file: str = text("tyre property file (.tir or .csv), relative to the data folder or absolute")
    rear_tyre_file: str = text("rear-axle tyre property file; empty: the same as tyre_file")
    # numerics
    gravity: float = _NUMERICS["gravity"]
    min_slip_speed: float = _NUMERICS["min_slip_speed"]
    brake_smoothing_speed: float = _NUMERICS["brake_smoothing_speed"]
    max_substep: float = _NUMERICS["max_substep"]
    substep_stability_fraction: float = _NUMERICS["substep_stability_fraction"]
    unloaded_tyre_fraction: float = _NUMERICS["unloaded_tyre_fraction"]
    integrator: str = _NUMERICS["integrator"]

    def __post_init__(self) -> None:
        validate_car(self)

    @classmethod
    def baseline(cls) -> "CarParameters":
        return cls()   # the defaults are the data file's values (defaults_from)

    def replace(self, **changes: Any) -> "CarParameters":
        return dataclasses.replace(self, **changes)


class CarInputs(NamedTuple):
    """Inputs of the car (coupling contract): steering, torques, link force, wind."""
    steering_wheel_angle: float = 0.0   # rad, positive steers right
    drive_torque: float = 0.0           # N m, total, to the driven axle
    brake_torque: float = 0.0           # N m, total, >= 0
    hitch_fx: float = 0.0               # N, force on the car at the ball, car yaw axes
    hitch_fy: float = 0.0
    hitch_fz: float = 0.0               # N, positive down (a nose load is positive)
    hitch_mz: float = 0.0               # N m, yaw moment on the car
    wind_speed: float = 0.0             # m/s
    wind_direction: float = 0.0         # rad, inertial direction the wind blows towards


# State vector layout (same order as the caravan's, then four wheels).
X, Y, YAW, U, V, YAW_RATE, PITCH, PITCH_RATE, ROLL, ROLL_RATE, Z, W = range(12)
ZW1, ZW2, ZW3, ZW4 = range(12, 16)
ZWD1, ZWD2, ZWD3, ZWD4 = range(16, 20)
OMEGA1, OMEGA2, OMEGA3, OMEGA4 = range(20, 24)
FX1, FX2, FX3, FX4 = range(24, 28)
FY1, FY2, FY3, FY4 = range(28, 32)
MZ1, MZ2, MZ3, MZ4 = range(32, 36)
N_STATES = 36
STATE_NAMES = (("x", "y", "yaw", "u", "v", "yaw_rate", "pitch", "pitch_rate", "roll", "roll_rate",
                "z", "w")
               + tuple(f"z_wheel_{i}" for i in range(1, 5)) + tuple(f"zdot_wheel_{i}" for i in range(1, 5))
               + tuple(f"omega_{i}" for i in range(1, 5)) + tuple(f"fx_{i}" for i in range(1, 5))
               + tuple(f"fy_{i}" for i in range(1, 5)) + tuple(f"mz_{i}" for i in range(1, 5)))


def _level_ground_statics(p: CarParameters) -> tuple[float, float, float, float]:
    """The whole car on four wheels on level ground: total mass, CoG to rear axle b = l - a, and the
    static load of one front and one rear wheel [N] (the validation's checks and derive_car's trim)."""
    total = p.sprung_mass + 2.0 * (p.unsprung_mass_front + p.unsprung_mass_rear)
    b = p.wheelbase - p.front_axle_to_cog
    return (total, b, 0.5 * (total * p.gravity * b / p.wheelbase),
            0.5 * (total * p.gravity * p.front_axle_to_cog / p.wheelbase))


def validate_car(p: CarParameters) -> None:
    """Raise ParameterError naming the first non-physical parameter."""
    validate_fields(p)
    check_integrator(p.integrator)
    if p.front_axle_to_cog >= p.wheelbase:
        raise ParameterError(
            f"parameter 'wheelbase' ({p.wheelbase} m) must be longer than 'front_axle_to_cog' "
            f"({p.front_axle_to_cog} m): the CoG must lie between the axles")
    if p.cog_height <= p.tyre_free_radius * 0.5:
        raise ParameterError(f"parameter 'cog_height' ({p.cog_height} m) is implausibly low")
    if p.drive_axle not in ("rear", "front", "all"):
        raise ParameterError(f"parameter 'drive_axle' must be 'rear', 'front' or 'all', got {p.drive_axle!r}")
    for name in ("eyebrow_z_front", "eyebrow_z_rear", "wheel_z_front", "wheel_z_rear"):
        if getattr(p, name) >= 0.0:
            raise ParameterError(f"parameter '{name}' must be negative (z points down), got {getattr(p, name)}")
    if p.eyebrow_z_front >= p.wheel_z_front:
        raise ParameterError("parameter 'eyebrow_z_front' must lie above 'wheel_z_front'")
    if p.eyebrow_z_rear >= p.wheel_z_rear:
        raise ParameterError("parameter 'eyebrow_z_rear' must lie above 'wheel_z_rear'")
    if p.hitch_below_rear_eyebrow >= -p.eyebrow_z_rear:
        raise ParameterError("parameter 'hitch_below_rear_eyebrow' puts the tow-ball below the road")
    _, _, load_front, load_rear = _level_ground_statics(p)
    for name, load, mw in (("front", load_front, p.unsprung_mass_front), ("rear", load_rear, p.unsprung_mass_rear)):
        if load - mw * p.gravity <= 0.0:
            raise ParameterError(f"the parameters leave no {name} spring load: check 'front_axle_to_cog'")
        if load / p.tyre_vertical_stiffness >= 0.5 * p.tyre_free_radius:
            raise ParameterError(f"the static {name} tyre load ({load:.0f} N) would press the tyre flat by half its "
                                 f"radius: check 'sprung_mass', 'unsprung_mass_{name}', 'front_axle_to_cog' "
                                 "(the load) and 'tyre_vertical_stiffness'")


@dataclass(frozen=True)
class CarDerived:
    """Quantities that follow from the parameters (never stored in data files).

    The design state is the car alone standing on level ground at the
    Appendix F ride heights; spring preloads make it an equilibrium."""
    total_mass: float
    cog_to_rear_axle: float          # b = l - a
    sprung_cog_x: float              # sprung CoG ahead of the whole CoG [m] (negative: behind)
    sprung_cog_height: float         # h_s
    axle_load_front: float           # static, car alone [N]
    axle_load_rear: float
    wheel_load_front: float          # per wheel [N]
    wheel_load_rear: float
    spring_preload_front: float      # per wheel [N]
    spring_preload_rear: float
    loaded_radius_front: float       # static [m]
    loaded_radius_rear: float
    design_ride_height_front: float  # wheel centre below eyebrow [m]
    design_ride_height_rear: float
    design_ride_change_front: float  # x_d = design - reference ride height
    design_ride_change_rear: float
    eyebrow_height_front: float      # above the road, design [m]
    eyebrow_height_rear: float
    design_pitch: float              # rad
    roll_centre_height_front: float  # kinematic, from the half-track and camber polynomials
    roll_centre_height_rear: float
    roll_axis_height: float          # at the sprung CoG station
    h1: float                        # sprung CoG above the roll axis
    hitch_x: float                   # ball ahead of the whole CoG (negative)
    hitch_height: float              # design ball height above the road
    rolling_moment: float            # E = sum m (h - h_ra) of the rolling masses [kg m]
    wheel_pitch_moment: float        # S = sum m_w (h_s - R_s) [kg m]
    roll_inertia_axis: float         # J_x about the roll axis incl. wheels
    pitch_inertia_total: float       # J_y incl. the wheels' fore-aft motion
    consts: tuple                    # packed scalars for car_derivatives
    wheels: tuple                    # packed per-wheel constants

    @property
    def z_sprung(self) -> float:
        return -self.sprung_cog_height


def _poly_deriv(c1: float, c2: float, x: float) -> float:
    return c1 + 2.0 * c2 * x


def derive_car(p: CarParameters) -> CarDerived:
    """Statics and geometry of the design state, and the constants of the derivative."""
    g = p.gravity
    mf, mr, Ms = p.unsprung_mass_front, p.unsprung_mass_rear, p.sprung_mass
    l, a = p.wheelbase, p.front_axle_to_cog
    M, b, Fz_f, Fz_r = _level_ground_statics(p)
    A_f, A_r = 2.0 * Fz_f, 2.0 * Fz_r              # axle loads (exactly: the halving is exact)
    Fs_f, Fs_r = Fz_f - mf * g, Fz_r - mr * g
    kt = p.tyre_vertical_stiffness
    Rs_f = p.tyre_free_radius - Fz_f / kt
    Rs_r = p.tyre_free_radius - Fz_r / kt
    # Sprung CoG: the whole CoG is at x = 0 (frame origin) and height cog_height.
    x_s = (2.0 * mr * b - 2.0 * mf * a) / Ms
    h_s = (M * p.cog_height - 2.0 * mf * Rs_f - 2.0 * mr * Rs_r) / Ms
    if h_s <= max(Rs_f, Rs_r):
        raise ParameterError("parameter 'cog_height' puts the sprung CoG below the wheel centres")
    # Design ride heights (Appendix F initial eyebrow and wheel positions) and eyebrows.
    RH_f = p.wheel_z_front - p.eyebrow_z_front
    RH_r = p.wheel_z_rear - p.eyebrow_z_rear
    xd_f = RH_f - p.reference_ride_height_front
    xd_r = RH_r - p.reference_ride_height_rear
    heb_f, heb_r = Rs_f + RH_f, Rs_r + RH_r
    # zero pitch: z_eb,f - z_eb,r = e0; nose-up pitch theta lowers z_eb,f - z_eb,r by l*theta
    theta_d = (p.eyebrow_front_minus_rear_at_zero_pitch - (heb_r - heb_f)) / l
    # Kinematic roll centres: contact patch path c(x) = half_track(x) - R_s camber(x) (rad)
    cp_f = (_poly_deriv(p.half_track_front_1, p.half_track_front_2, xd_f)
            - Rs_f * _poly_deriv(p.camber_front_1, p.camber_front_2, xd_f))
    cp_r = (_poly_deriv(p.half_track_rear_1, p.half_track_rear_2, xd_r)
            - Rs_r * _poly_deriv(p.camber_rear_1, p.camber_rear_2, xd_r))
    half = 0.5 * p.track
    hrc_f = -half * cp_f
    hrc_r = -half * cp_r
    a_s = a - x_s                                  # front axle to sprung CoG
    h_ra = hrc_f + (hrc_r - hrc_f) * a_s / l
    h1 = h_s - h_ra
    if h1 <= 0.0:
        raise ParameterError("the kinematic polynomials put the roll axis above the sprung CoG")
    # Ball
    x_b = -p.cog_to_hitch
    h_b = heb_r - p.hitch_below_rear_eyebrow
    c_b = h_s - h_b
    # Inertia of the rolling/pitching masses (wheels move with the body horizontally)
    E = Ms * h1 + 2.0 * mf * (Rs_f - h_ra) + 2.0 * mr * (Rs_r - h_ra)
    S = 2.0 * mf * (h_s - Rs_f) + 2.0 * mr * (h_s - Rs_r)
    Jx = p.roll_inertia + Ms * h1 * h1 + 2.0 * mf * (Rs_f - h_ra) ** 2 + 2.0 * mr * (Rs_r - h_ra) ** 2
    Jy = p.pitch_inertia + 2.0 * mf * (h_s - Rs_f) ** 2 + 2.0 * mr * (h_s - Rs_r) ** 2
    # Drive and brake shares per wheel
    share = {"rear": (0.0, 0.0, 0.5, 0.5), "front": (0.5, 0.5, 0.0, 0.0),
             "all": (0.25, 0.25, 0.25, 0.25)}[p.drive_axle]
    bf = p.brake_split / (1.0 + p.brake_split)
    brake_share = (0.5 * bf, 0.5 * bf, 0.5 * (1.0 - bf), 0.5 * (1.0 - bf))
    arb_f = p.roll_stiffness_front / p.track    # N per m of ride-height difference
    arb_r = p.roll_stiffness_rear / p.track

    wheels = []
    for i in range(4):
        front = i < 2
        side = 1.0 if i % 2 == 0 else -1.0           # +1 right, -1 left
        ax = "front" if front else "rear"
        xi = a if front else -b
        heb = heb_f if front else heb_r
        Rs = Rs_f if front else Rs_r
        rho = getattr(p, f"damper_ratio_{ax}")
        comp = tuple(getattr(p, f"damper_{ax}_compression_{k}") for k in range(1, 6))
        reb = tuple(getattr(p, f"damper_{ax}_rebound_{k}") for k in range(1, 6))
        wheels.append((
            xi, side * half, side, xi - x_s, h_s - heb, getattr(p, f"reference_ride_height_{ax}"),
            h_s - Rs, Rs, 1.0 if front else 0.0,
            getattr(p, f"camber_{ax}_0"), getattr(p, f"camber_{ax}_1"),
            getattr(p, f"camber_{ax}_2"),
            getattr(p, f"toe_{ax}_0"), getattr(p, f"toe_{ax}_1"), getattr(p, f"toe_{ax}_2"),
            getattr(p, f"half_track_{ax}_1"), 2.0 * getattr(p, f"half_track_{ax}_2"),
            getattr(p, f"toe_per_longitudinal_force_{ax}"),
            getattr(p, f"toe_per_longitudinal_force_{ax}_2"),
            getattr(p, f"steer_per_side_force_{ax}"),
            mf if front else mr, rho, comp, reb, share[i], brake_share[i]))

    consts = (
        M, Ms, g, h_ra, h1, p.yaw_inertia, E, S,
        *symmetric_inverse(M, S, Jy), *symmetric_inverse(M, E, Jx),   # of the pitch and roll pairs
        theta_d, x_s, h_s, x_b, c_b, h_b - h_ra,
        1.0 / p.steering_ratio, p.tyre_free_radius, kt, p.tyre_vertical_damping,
        p.min_slip_speed, p.longitudinal_relaxation_length, p.lateral_relaxation_length,
        1.0 / p.wheel_spin_inertia, 1.0 / p.brake_smoothing_speed,
        0.5 * p.air_density * p.frontal_area, p.drag_coefficient, p.side_force_slope,
        # axle springs: preload - P(x_d) folded in, coefficients, anti-roll per metre
        Fs_f, xd_f, p.spring_front_1, p.spring_front_2, p.spring_front_3, arb_f,
        Fs_r, xd_r, p.spring_rear_1, p.spring_rear_2, p.spring_rear_3, arb_r,
    )
    return CarDerived(
        total_mass=M, cog_to_rear_axle=b, sprung_cog_x=x_s, sprung_cog_height=h_s,
        axle_load_front=A_f, axle_load_rear=A_r, wheel_load_front=Fz_f, wheel_load_rear=Fz_r,
        spring_preload_front=Fs_f, spring_preload_rear=Fs_r,
        loaded_radius_front=Rs_f, loaded_radius_rear=Rs_r,
        design_ride_height_front=RH_f, design_ride_height_rear=RH_r,
        design_ride_change_front=xd_f, design_ride_change_rear=xd_r,
        eyebrow_height_front=heb_f, eyebrow_height_rear=heb_r, design_pitch=theta_d,
        roll_centre_height_front=hrc_f, roll_centre_height_rear=hrc_r,
        roll_axis_height=h_ra, h1=h1, hitch_x=x_b, hitch_height=h_b,
        rolling_moment=E, wheel_pitch_moment=S, roll_inertia_axis=Jx, pitch_inertia_total=Jy,
        consts=consts, wheels=tuple(wheels))


def car_tyres(p: CarParameters, tyre: Tyre | None = None, data_dir: Any = None) -> tuple[Tyre, Tyre, Tyre, Tyre]:
    """The four tyres (1 FR, 2 FL, 3 RR, 4 RL): on each axle the file's tyre on the side it describes
    (TYRESIDE, normally left), its mirror image on the other.

    `tyre` (an object with forces/cornering_stiffness) replaces the files' tyres on both axles;
    otherwise the front axle runs `tyre_file` and the rear `rear_tyre_file` (or the same)."""
    if tyre is not None:
        return (*mounted_pair(tyre), *mounted_pair(tyre))
    scales = TyreScales(p.cornering_stiffness_scale, p.aligning_moment_scale, p.longitudinal_stiffness_factor)
    front = make_tyre(p.tyre_file, scales, data_dir)
    rear = make_tyre(p.rear_tyre_file, scales, data_dir) if p.rear_tyre_file else front
    check_stated_properties(front, p, "tyre_file")
    if rear is not front:
        check_stated_properties(rear, p, "rear_tyre_file")
    return (*mounted_pair(front), *mounted_pair(rear))


class CarModel:
    """Parameters, derived quantities and tyres bundled once (for the FMU and tests)."""

    def __init__(self, p: CarParameters, tyres: Any = None, data_dir: Any = None):
        validate_car(p)
        self.p = p
        self.d = derive_car(p)
        if tyres is None or not isinstance(tyres, (tuple, list)):
            tyres = car_tyres(p, tyres, data_dir)
        if len(tyres) != 4:
            raise ValueError("tyres must be one tyre object or a sequence of four")
        self.tyres = tuple(tyres)

    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        """car_derivatives as an integrator's f(t, x) takes it (the car's equations do not hold t)."""
        return car_derivatives(x, inputs, self)

    def outputs(self, x: np.ndarray, inputs: Sequence[float]) -> dict[str, float]:
        return car_outputs(x, inputs, self)


def car_derivatives(x: np.ndarray, inputs: Sequence[float], m: CarModel,
                    wheel_results_out: list | None = None, lag_rates: bool = True) -> np.ndarray:
    """State derivative of the car (equations in docs/car.md).

    `inputs` is a CarInputs (or any 9-sequence in its order). `wheel_results_out`, if given,
    receives per-wheel results for car_outputs. lag_rates=False leaves the tyre
    lag rates at 0 and skips the Magic Formula, which only they need (for
    car_outputs: the forces that act are the lag states)."""
    d, tyres = m.d, m.tyres
    (M, Ms, g, h_ra, h1, Iz, E, S, ia11, ia12, ia22, ib11, ib12, ib22,
     th_d, x_s, h_s, x_b, c_b, hb_ra, inv_ratio, R0, kt, ct, vmin, sig_x, sig_y,
     inv_iw, inv_om_b, qa0, cd, cs,
     Fs_f, xd_f, kf1, kf2, kf3, arb_f, Fs_r, xd_r, kr1, kr2, kr3, arb_r) = d.consts
    (xx, yy, psi, u, v, r, th, q, ph, pr, zs, w,
     zw1, zw2, zw3, zw4, zd1, zd2, zd3, zd4, om1, om2, om3, om4,
     fx1, fx2, fx3, fx4, fy1, fy2, fy3, fy4, mz1, mz2, mz3, mz4) = x.tolist()
    swa, t_drive, t_brake, hfx, hfy, hfz, hmz, wind, wind_dir = inputs
    dth = th - th_d

    # Ride-height changes x_i (rebound positive) and their rates at the four stations.
    zws = (zw1, zw2, zw3, zw4)
    zds = (zd1, zd2, zd3, zd4)
    wheels = d.wheels
    xr = [0.0, 0.0, 0.0, 0.0]
    xrd = [0.0, 0.0, 0.0, 0.0]
    for i in range(4):
        wh = wheels[i]
        lam, yi = wh[3], wh[1]
        xr[i] = zws[i] - (zs + wh[4] - lam * dth + yi * ph) - wh[5]
        xrd[i] = zds[i] - (w - lam * q + yi * pr)

    # Springs (Appendix C): single-wheel bounce force of the axle's mean ride height
    # about the design state, plus the roll (anti-roll) force of the left-right difference.
    xm = 0.5 * (xr[0] + xr[1])
    fbf = Fs_f + kf1 * (xm - xd_f) + kf2 * (xm * xm - xd_f * xd_f) + kf3 * (xm ** 3 - xd_f ** 3)
    farb = arb_f * (xr[1] - xr[0])
    xm = 0.5 * (xr[2] + xr[3])
    fbr = Fs_r + kr1 * (xm - xd_r) + kr2 * (xm * xm - xd_r * xd_r) + kr3 * (xm ** 3 - xd_r ** 3)
    farr = arb_r * (xr[3] - xr[2])
    fspring = (fbf + farb, fbf - farb, fbr + farr, fbr - farr)

    # Aerodynamics (2.28): horizontal, through the CoG.
    if wind != 0.0:
        wx = wind * math.cos(wind_dir - psi)
        wy = wind * math.sin(wind_dir - psi)
    else:
        wx = wy = 0.0
    ura, vra = u - wx, v - wy
    qa = qa0 * math.sqrt(ura * ura + vra * vra)
    fax = -qa * cd * ura
    fay = -qa * cs * vra

    fxs = (fx1, fx2, fx3, fx4)
    fys = (fy1, fy2, fy3, fy4)
    mzs = (mz1, mz2, mz3, mz4)
    oms = (om1, om2, om3, om4)
    delta_front = swa * inv_ratio
    sum_fxb = sum_fyb = 0.0
    q_yaw = q_pitch = q_roll = q_z = 0.0
    d_zd = [0.0] * 4
    d_om = [0.0] * 4
    d_fx = [0.0] * 4
    d_fy = [0.0] * 4
    d_mz = [0.0] * 4
    for i in range(4):
        (xi, yi, side, lam, _dz, _rh, cw, Rs, front, g0, g1, g2, t0, t1, t2,
         hy1, hy2, tfx1, tfx2, cfy, mw, rho, comp, reb, dshare, bshare) = wheels[i]
        xi_r = xr[i]
        xi_rd = xrd[i]
        fx, fy = fxs[i], fys[i]
        # Dampers: velocity at the damper (compression > 0), force back to the wheel.
        vd = -rho * xi_rd
        c = comp if vd >= 0.0 else reb
        fd = vd * (c[0] + vd * (c[1] + vd * (c[2] + vd * (c[3] + vd * c[4]))))
        # Kinematics: camber to the body, bump steer, compliance steer (2.4.17).
        gamma = side * (g0 + xi_r * (g1 + xi_r * g2)) + ph
        toe = t0 + xi_r * (t1 + xi_r * t2) + fx * (tfx1 + fx * tfx2)
        delta = front * delta_front - side * toe + cfy * fy
        # Contact-patch lateral path: dc/dx (wheel-centre track change and camber), for
        # the scrub velocity and the jacking force of the lateral tyre force.
        cp = hy1 + hy2 * xi_r - Rs * (g1 + 2.0 * g2 * xi_r)
        # Tyre vertical force (2.14) and loaded radius.
        zw = zws[i]
        defl = zw + R0
        fz = vertical_tyre_force(defl, zds[i], kt, ct)
        rl = R0 - defl if defl > 0.0 else R0
        # Contact velocities (2.29-2.30) in body then wheel axes.
        vx = u - r * yi + cw * q
        vy = v + r * xi - h_ra * pr + side * cp * xi_rd
        cd_, sd_ = math.cos(delta), math.sin(delta)
        vxw = vx * cd_ + vy * sd_
        vyw = vy * cd_ - vx * sd_
        den = abs(vxw)
        if den < vmin:
            den = vmin
        alpha = math.atan2(vyw, den)
        om = oms[i]
        kappa = (om * rl - vxw) / den
        fx_lag, fy_lag, mz_lag = fx, fy, mzs[i]
        mz = mz_lag
        if fz > 0.0:
            fx_ss, fy_ss, mz_ss = tyres[i].forces(fz, kappa, alpha, gamma) if lag_rates else (fx, fy, mz)
        else:
            # lifted off: no tyre force acts, and the lag states relax towards zero
            fx_ss = fy_ss = mz_ss = 0.0
            fx = fy = mz = 0.0
        if wheel_results_out is not None:
            wheel_results_out.append((fz, alpha, kappa, delta, gamma, xi_r, fx, fy, mz))
        fxb = fx * cd_ - fy * sd_
        fyb = fx * sd_ + fy * cd_
        # Suspension force (compression > 0) plus the jacking force of the side force.
        fsj = fspring[i] + rho * fd + fyb * side * cp
        # Spin (2.27): drive share, brake opposing the spin smoothly.
        tau = dshare * t_drive
        if t_brake != 0.0:
            tau -= bshare * t_brake * math.tanh(om * inv_om_b)
        d_om[i] = (tau - fx * rl) * inv_iw
        sum_fxb += fxb
        sum_fyb += fyb
        q_yaw += xi * fyb - yi * fxb + mz
        q_pitch += lam * fsj + cw * fxb + tau
        q_roll -= yi * fsj
        q_z -= fsj
        d_zd[i] = g + (fsj - fz) / mw
        # Tyre lags (2.19), first order in distance rolled.
        d_fx[i] = relaxation_rate(fx_lag, fx_ss, vxw, sig_x)
        d_fy[i] = relaxation_rate(fy_lag, fy_ss, vxw, sig_y)
        d_mz[i] = relaxation_rate(mz_lag, mz_ss, vxw, sig_y)

    # Generalised forces on the body coordinates (docs/car.md).
    yb = hb_ra * ph
    q_u = sum_fxb + fax + hfx
    q_v = sum_fyb + fay + hfy
    q_yaw += (x_b + c_b * dth) * hfy - yb * hfx + hmz
    q_pitch += c_b * hfx - (x_b - x_s) * hfz
    q_roll += Ms * g * h1 * ph - h_ra * sum_fyb + hb_ra * hfy
    q_z += Ms * g + hfz

    # Lagrange's equations in the yaw frame of T with its -E u r phi + S v r dtheta (docs/car.md),
    # the velocity products on the right; the five body rows solved together (planar_body).
    e_ph, s_th = E * ph, S * dth
    bu = q_u + r * (M * v + 2.0 * E * pr + s_th * r)
    bq = q_pitch + S * v * r
    bv = q_v - r * (M * u + 2.0 * S * q - e_ph * r)
    bp = q_roll - E * u * r
    bn = q_yaw - r * (s_th * u + e_ph * v)
    du, dq, dv, dp, dr = solve_body_rows(ia11, ia12, ia22, ib11, ib12, ib22, Iz, e_ph, s_th, bu, bq, bv, bp, bn)
    dw = q_z / Ms

    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array((
        u * cpsi - v * spsi, u * spsi + v * cpsi, r, du, dv, dr, q, dq, pr, dp, w, dw,
        zd1, zd2, zd3, zd4, d_zd[0], d_zd[1], d_zd[2], d_zd[3],
        d_om[0], d_om[1], d_om[2], d_om[3], d_fx[0], d_fx[1], d_fx[2], d_fx[3],
        d_fy[0], d_fy[1], d_fy[2], d_fy[3], d_mz[0], d_mz[1], d_mz[2], d_mz[3]))


def hitch_kinematics(x: np.ndarray, m: CarModel) -> tuple[float, float, float, float, float, float]:
    """Inertial position and velocity of the tow-ball centre.

    Body point (x_b + (h_s - h_b) dtheta, (h_b - h_ra) phi) in the yaw frame at
    height z_s + (h_s - h_b) - (x_b - x_s) dtheta: the same point whose virtual
    work gives the hitch terms of car_derivatives, so power is consistent."""
    d = m.d
    th_d, x_s, c_b, hb_ra, x_b = d.design_pitch, d.sprung_cog_x, d.consts[18], d.consts[19], d.hitch_x
    psi, u, v, r = x[YAW], x[U], x[V], x[YAW_RATE]
    dth, q, ph, pr = x[PITCH] - th_d, x[PITCH_RATE], x[ROLL], x[ROLL_RATE]
    xb = x_b + c_b * dth
    yb = hb_ra * ph
    vxb = u - r * yb + c_b * q
    vyb = v + r * xb + hb_ra * pr
    c, s = math.cos(psi), math.sin(psi)
    return (x[X] + xb * c - yb * s, x[Y] + xb * s + yb * c,
            x[Z] + c_b - (x_b - x_s) * dth,
            vxb * c - vyb * s, vxb * s + vyb * c, x[W] - (x_b - x_s) * q)


_WHEEL_OUTPUTS = (("wheel_load", "N", "vertical tyre load"), ("slip_angle", "rad", "tyre slip angle"),
                  ("slip_ratio", "1", "longitudinal slip"), ("steer_angle", "rad", "road-wheel steer angle"),
                  ("camber", "rad", "inclination angle"), ("tyre_fx", "N", "tyre longitudinal force"),
                  ("tyre_fy", "N", "tyre lateral force"), ("tyre_mz", "N.m", "tyre aligning moment"),
                  ("wheel_speed", "rad/s", "wheel spin rate"),
                  ("ride_height_change", "m", "ride-height change from the design state (rebound +)"))
_WHEELS = {1: "front right", 2: "front left", 3: "rear right", 4: "rear left"}

# The unit's inputs (name, unit, description), in the order of its input record.
CAR_INPUTS = (
    ("steering_wheel_angle", "rad", "steering-wheel angle, positive steers right"),
    ("drive_torque", "N.m", "total drive torque to the driven axle(s), drive_axle"),
    ("brake_torque", "N.m", "total brake torque, split front/rear by the brake split"),
    ("hitch_fx", "N", "link force on the car at the ball, car x"),
    ("hitch_fy", "N", "link force on the car at the ball, car y"),
    ("hitch_fz", "N", "link force on the car at the ball, car z (down; a nose load is positive)"),
    ("hitch_mz", "N.m", "link yaw moment on the car"),
    ("wind_speed", "m/s", "wind speed"),
    ("wind_direction", "rad", "inertial direction the wind blows towards"),
)

# The unit's outputs (name, unit, description): what the FMU publishes, computed below.
CAR_OUTPUTS = (
    ("hitch_x", "m", "inertial X of the tow-ball centre"),
    ("hitch_y", "m", "inertial Y of the tow-ball centre"),
    ("hitch_z", "m", "inertial Z (down) of the tow-ball centre"),
    ("hitch_vx", "m/s", "inertial X velocity of the tow-ball centre"),
    ("hitch_vy", "m/s", "inertial Y velocity of the tow-ball centre"),
    ("hitch_vz", "m/s", "inertial Z velocity of the tow-ball centre"),
    ("yaw", "rad", "car yaw angle"),
    ("yaw_rate", "rad/s", "car yaw rate"),
    ("x", "m", "inertial X of the CoG"),
    ("y", "m", "inertial Y of the CoG"),
    ("speed", "m/s", "forward velocity u"),
    ("lateral_velocity", "m/s", "lateral velocity v"),
    ("side_slip", "rad", "side-slip angle at the CoG"),
    ("roll", "rad", "sprung-mass roll angle"),
    ("roll_rate", "rad/s", "roll rate"),
    ("pitch", "rad", "sprung-mass pitch angle"),
    ("pitch_rate", "rad/s", "pitch rate"),
    ("bounce", "m", "sprung CoG displacement from static (down)"),
    ("lateral_acceleration", "m/s2", "lateral acceleration at the CoG (result only)"),
    ("longitudinal_acceleration", "m/s2", "longitudinal acceleration at the CoG (result only)"),
    ("trim_drive_torque", "N.m", "drive torque of the steady straight run at t = 0"),
) + tuple((f"{n}_{i}", u, f"{w} {d}") for n, u, d in _WHEEL_OUTPUTS for i, w in _WHEELS.items())


def car_tyre_loads(x: np.ndarray, p: CarParameters) -> list[float]:
    """Vertical tyre loads of wheels 1-4 from the state (eq. 2.14, as in car_derivatives) [N]."""
    return [vertical_tyre_force(x[ZW1 + i] + p.tyre_free_radius, x[ZWD1 + i], p.tyre_vertical_stiffness,
                                p.tyre_vertical_damping) for i in range(4)]


def car_state_outputs(x: np.ndarray, m: CarModel) -> dict[str, float]:
    """The signals that follow from the state alone: the link's and the driver's inputs, the motion."""
    x = x.tolist()   # Python floats: cheaper arithmetic than numpy scalars, and plain output values
    hx, hy, hz, hvx, hvy, hvz = hitch_kinematics(x, m)
    u, v, r = x[U], x[V], x[YAW_RATE]
    return {
        "hitch_x": hx, "hitch_y": hy, "hitch_z": hz, "hitch_vx": hvx, "hitch_vy": hvy, "hitch_vz": hvz,
        "yaw": x[YAW], "yaw_rate": r, "x": x[X], "y": x[Y], "speed": u,
        "lateral_velocity": v, "side_slip": math.atan2(v, max(abs(u), 1e-9)),
        "roll": x[ROLL], "roll_rate": x[ROLL_RATE], "pitch": x[PITCH], "pitch_rate": x[PITCH_RATE],
        "bounce": x[Z] - m.d.z_sprung, "wheel_speed_1": x[OMEGA1], "wheel_speed_2": x[OMEGA1 + 1],
        "wheel_speed_3": x[OMEGA1 + 2], "wheel_speed_4": x[OMEGA1 + 3],
    }


def car_outputs(x: np.ndarray, inputs: Sequence[float], m: CarModel) -> dict[str, float]:
    """Signals for the link, the driver and the user.

    Everything in car_state_outputs depends on the state only; the
    accelerations (a_y = dv/dt + u r, a_x = du/dt - v r at the CoG) and the
    tyre signals come from one derivative evaluation and use the inputs too
    (results only, not connected to another FMU)."""
    wheels: list = []
    dx = car_derivatives(x, inputs, m, wheels, lag_rates=False)
    u, v, r = float(x[U]), float(x[V]), float(x[YAW_RATE])
    out = car_state_outputs(x, m)
    out["lateral_acceleration"] = float(dx[V]) + u * r
    out["longitudinal_acceleration"] = float(dx[U]) - v * r
    for i, (fz, alpha, kappa, delta, gamma, xr, fx, fy, mz) in enumerate(wheels, start=1):
        out[f"wheel_load_{i}"] = fz
        out[f"slip_angle_{i}"] = alpha
        out[f"slip_ratio_{i}"] = kappa
        out[f"steer_angle_{i}"] = delta
        out[f"camber_{i}"] = gamma
        out[f"ride_height_change_{i}"] = xr
        out[f"tyre_fx_{i}"] = fx
        out[f"tyre_fy_{i}"] = fy
        out[f"tyre_mz_{i}"] = mz
    return out


def mechanical_energy(x: np.ndarray, m: CarModel) -> float:
    """Kinetic + gravity + spring (nonlinear polynomials, anti-roll, tyres) energy; for tests.

    The kinetic energy is the one whose Lagrange equations car_derivatives
    integrates (docs/car.md); potentials are zero at the design state."""
    d = m.d
    (M, Ms, g, h_ra, h1, Iz, E, S, *_rest) = d.consts
    (Fs_f, xd_f, kf1, kf2, kf3, arb_f, Fs_r, xd_r, kr1, kr2, kr3, arb_r) = d.consts[-12:]
    Jx, Jy = d.roll_inertia_axis, d.pitch_inertia_total
    xs = x.tolist()
    u, v, r, q, pr, w = xs[U], xs[V], xs[YAW_RATE], xs[PITCH_RATE], xs[ROLL_RATE], xs[W]
    dth = xs[PITCH] - d.design_pitch
    kinetic = (0.5 * M * (u * u + v * v) + S * u * q + E * v * pr + 0.5 * Iz * r * r
               + 0.5 * Jx * pr * pr + 0.5 * Jy * q * q + 0.5 * Ms * w * w
               + r * (S * v * dth - E * u * xs[ROLL]))
    gravity = -Ms * g * (xs[Z] - d.z_sprung) - 0.5 * Ms * g * h1 * xs[ROLL] ** 2
    springs = 0.0
    xr = []
    for i, wh in enumerate(d.wheels):
        mw = wh[20]
        kinetic += 0.5 * mw * xs[ZWD1 + i] ** 2 + 0.5 / d.consts[27] * xs[OMEGA1 + i] ** 2
        zw = xs[ZW1 + i]
        gravity -= mw * g * (zw - (-wh[7]))
        xr.append(zw - (xs[Z] + wh[4] - wh[3] * dth + wh[1] * xs[ROLL]) - wh[5])
        defl = zw + d.consts[21]
        if defl > 0.0:
            springs += 0.5 * d.consts[22] * defl * defl
    for (xa, xb_), fs0, xd, k1, k2, k3, karb in (((xr[0], xr[1]), Fs_f, xd_f, kf1, kf2, kf3, arb_f),
                                                  ((xr[2], xr[3]), Fs_r, xd_r, kr1, kr2, kr3, arb_r)):
        xm = 0.5 * (xa + xb_)

        def prim(z: float) -> float:
            # integral of the bounce force about the design state, per wheel
            return (fs0 - k1 * xd - k2 * xd * xd - k3 * xd ** 3) * z + k1 * z * z / 2 + k2 * z ** 3 / 3 + k3 * z ** 4 / 4
        springs += -2.0 * (prim(xm) - prim(xd)) + 0.5 * karb * (xa - xb_) ** 2
    return kinetic + gravity + springs


# ---------------------------------------------------------------------------
# Trim: steady straight running
# ---------------------------------------------------------------------------

_TRIM_UNKNOWNS = (Z, PITCH, ROLL, ZW1, ZW2, ZW3, ZW4, OMEGA1, OMEGA2, OMEGA3, OMEGA4,
                  FX1, FX2, FX3, FX4, FY1, FY2, FY3, FY4, MZ1, MZ2, MZ3, MZ4)
_TRIM_RESIDUALS = (W, PITCH_RATE, ROLL_RATE, U, ZWD1, ZWD2, ZWD3, ZWD4, OMEGA1, OMEGA2, OMEGA3, OMEGA4,
                   FX1, FX2, FX3, FX4, FY1, FY2, FY3, FY4, MZ1, MZ2, MZ3, MZ4)


def car_initial_state(m: CarModel, speed: float, *, hitch_fz: float = 0.0, hitch_fx: float = 0.0,
                      yaw: float = 0.0, hitch_x: float = 0.0, hitch_y: float = 0.0,
                      tol: float = 1e-10) -> tuple[np.ndarray, float]:
    """Steady straight running at `speed` with constant hitch loads; returns (x0, drive_torque).

    hitch_fz: vertical force on the car at the ball (positive down: the
    caravan's nose load); hitch_fx: longitudinal force on the car at the ball
    (the caravan's drag pulls with hitch_fx < 0). Bounce, pitch, roll, wheel
    heights, spins, tyre lag states and the drive torque are solved so that
    every rate but the travel is zero (damped Newton, equilibrium.py); the
    car is placed so that its tow-ball centre is at (hitch_x, hitch_y).
    At speed 0 only the vertical statics are solved (spins, tyre forces and
    drive torque zero)."""
    if not math.isfinite(speed) or speed < 0.0:
        raise ParameterError(f"initial speed must be finite and >= 0, got {speed!r}")
    p, d = m.p, m.d
    g = p.gravity
    x = np.zeros(N_STATES)
    x[YAW] = yaw
    x[U] = speed
    x[Z] = d.z_sprung
    x[PITCH] = d.design_pitch
    rs = (d.loaded_radius_front, d.loaded_radius_front, d.loaded_radius_rear, d.loaded_radius_rear)
    for i in range(4):
        x[ZW1 + i] = -rs[i]
        x[OMEGA1 + i] = speed / rs[i]
    # drag estimate for the initial guess of the drive torque
    drag = 0.5 * p.air_density * p.frontal_area * p.drag_coefficient * speed * speed - hitch_fx
    t0 = drag * d.loaded_radius_rear

    mg = g * d.total_mass
    if speed > 0.0:
        unknowns, res_idx = list(_TRIM_UNKNOWNS), list(_TRIM_RESIDUALS)
        rate = speed / p.lateral_relaxation_length
        x_scale = np.array([0.01, 0.01, 0.01] + [0.01] * 4 + [1.0] * 4 + [100.0] * 12 + [10.0])
        f_scale = np.array([g, 1.0, 1.0, g * 0.01] + [g] * 4 + [100.0] * 4
                           + [rate * 0.01 * mg / 4] * 12)
    else:
        # standing still: no rolling, no tyre lag (the rates vanish); only the vertical statics
        if hitch_fx != 0.0:
            raise ParameterError("a car standing still cannot balance a longitudinal hitch force "
                                 "(no brakes in the trim): use hitch_fx = 0 at speed 0")
        unknowns, res_idx = list(_TRIM_UNKNOWNS[:7]), list(_TRIM_RESIDUALS[:3]) + list(_TRIM_RESIDUALS[4:8])
        x_scale = np.array([0.01] * 7 + [10.0])
        f_scale = np.array([g, 1.0, 1.0] + [g] * 4)
        t0 = 0.0

    def unpack(y: np.ndarray) -> tuple[np.ndarray, float]:
        xt = x.copy()
        xt[unknowns] = y[:len(unknowns)]
        return xt, (float(y[-1]) if speed > 0.0 else 0.0)

    def residual(y: np.ndarray) -> np.ndarray:
        xt, torque = unpack(y)
        inp = CarInputs(0.0, torque, 0.0, hitch_fx, 0.0, hitch_fz, 0.0, 0.0, 0.0)
        return car_derivatives(xt, inp, m)[res_idx]

    y0 = np.append(x[unknowns], t0) if speed > 0.0 else x[unknowns].copy()
    if speed == 0.0:
        x_scale = x_scale[:-1]
    try:
        sol = newton_solve(residual, y0, x_scale=x_scale, f_scale=f_scale, tol=tol)
    except EquilibriumError as exc:
        raise EquilibriumError(f"car trim at {speed} m/s failed: {exc}") from None
    x0, torque = unpack(sol.x)
    # Place the car so that its tow-ball centre is at (hitch_x, hitch_y).
    hx, hy = hitch_kinematics(x0, m)[:2]
    x0[X] += hitch_x - hx
    x0[Y] += hitch_y - hy
    return x0, torque

"""The compliant tow-ball link (thesis LINK02, eq. 3.1) with the friction stabiliser (ch. 7).

Massless: three springs and three dampers along the caravan's yaw axes act
on the displacement of the car's ball centre relative to the caravan's
coupling head, measured from its value at the start of the run (so the link
starts carrying only the static nose load). The force on the caravan is
expressed in caravan axes; the equal and opposite force goes to the car,
rotated into car axes by the articulation angle.

Friction stabiliser: a yaw moment of magnitude M_st opposing the
articulation rate. Coulomb friction is regularised as
M_st * tanh(rate / smoothing_rate): smooth, so fixed-step and adaptive
integrators live with it; below the smoothing rate it acts as a stiff
viscous damper (M_st / smoothing_rate N m s/rad), not as true sticking.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from .parameters import defaults_from, quantity, validate_fields


@dataclass(frozen=True)
@defaults_from("towball_link02.toml")
class TowballParameters:
    stiffness_x: float = quantity("N/m", "link stiffness along the caravan x axis", positive=True)
    stiffness_y: float = quantity("N/m", "link stiffness along the caravan y axis", positive=True)
    stiffness_z: float = quantity("N/m", "link stiffness along the caravan z axis", positive=True)
    damping_x: float = quantity("N.s/m", "link damping along x", nonnegative=True)
    damping_y: float = quantity("N.s/m", "link damping along y", nonnegative=True)
    damping_z: float = quantity("N.s/m", "link damping along z", nonnegative=True)
    stabiliser_moment: float = quantity("N.m", "friction stabiliser moment M_st", nonnegative=True)
    stabiliser_smoothing_rate: float = quantity("rad/s", "articulation rate over which the friction moment builds up", positive=True)

    @classmethod
    def baseline(cls) -> "TowballParameters":
        return cls()   # the defaults are the data file's values (defaults_from)


class LinkKinematics(NamedTuple):
    """Ball-centre positions/velocities (inertial) and yaw of both vehicles."""
    car_x: float
    car_y: float
    car_z: float
    car_vx: float
    car_vy: float
    car_vz: float
    car_yaw: float
    car_yaw_rate: float
    caravan_x: float
    caravan_y: float
    caravan_z: float
    caravan_vx: float
    caravan_vy: float
    caravan_vz: float
    caravan_yaw: float
    caravan_yaw_rate: float


class LinkForces(NamedTuple):
    car_fx: float
    car_fy: float
    car_fz: float
    car_mz: float
    caravan_fx: float
    caravan_fy: float
    caravan_fz: float
    caravan_mz: float
    articulation_angle: float
    articulation_rate: float
    dx: float            # link deflection in caravan axes [m]
    dy: float
    dz: float


def relative_position(k: LinkKinematics) -> tuple[float, float, float]:
    """Car ball centre relative to the caravan coupling head, in caravan axes."""
    c, s = math.cos(k.caravan_yaw), math.sin(k.caravan_yaw)
    ex, ey = k.car_x - k.caravan_x, k.car_y - k.caravan_y
    return (c * ex + s * ey, -s * ex + c * ey, k.car_z - k.caravan_z)


# The unit's inputs (name, unit, description): LinkKinematics in its order, then the nose load.
LINK_INPUTS = tuple(
    [(f"{side}_hitch_{c}", "m", f"{side} ball-centre inertial {c.upper()}") for side in ("car",)
     for c in ("x", "y", "z")]
    + [(f"car_hitch_v{c}", "m/s", f"car ball-centre inertial velocity {c.upper()}") for c in ("x", "y", "z")]
    + [("car_yaw", "rad", "car yaw"), ("car_yaw_rate", "rad/s", "car yaw rate")]
    + [(f"caravan_hitch_{c}", "m", f"caravan coupling-head inertial {c.upper()}") for c in ("x", "y", "z")]
    + [(f"caravan_hitch_v{c}", "m/s", f"caravan coupling-head velocity {c.upper()}") for c in ("x", "y", "z")]
    + [("caravan_yaw", "rad", "caravan yaw"), ("caravan_yaw_rate", "rad/s", "caravan yaw rate"),
       ("static_nose_load", "N", "static vertical load the link carries at rest (from the caravan)")])

# The unit's outputs (name, unit, description): what the FMU publishes, computed below.
LINK_OUTPUTS = (
    ("car_fx", "N", "force on the car at the ball, car x"),
    ("car_fy", "N", "force on the car at the ball, car y"),
    ("car_fz", "N", "force on the car at the ball, car z (down)"),
    ("car_mz", "N.m", "yaw moment on the car (stabiliser)"),
    ("caravan_fx", "N", "force on the caravan at the coupling, caravan x"),
    ("caravan_fy", "N", "force on the caravan at the coupling, caravan y"),
    ("caravan_fz", "N", "force on the caravan at the coupling, caravan z (down)"),
    ("caravan_mz", "N.m", "yaw moment on the caravan (stabiliser)"),
    ("articulation_angle", "rad", "car yaw minus caravan yaw"),
    ("articulation_rate", "rad/s", "car yaw rate minus caravan yaw rate"),
    ("deflection_x", "m", "link deflection, caravan x"),
    ("deflection_y", "m", "link deflection, caravan y"),
    ("deflection_z", "m", "link deflection, caravan z"),
)


def link_forces(k: LinkKinematics, p: TowballParameters, rest_offset: tuple[float, float, float],
                nose_load: float) -> LinkForces:
    """Forces and moments of the link for the given kinematics (pure feedthrough)."""
    c, s = math.cos(k.caravan_yaw), math.sin(k.caravan_yaw)
    rx, ry, rz = relative_position(k)
    dx, dy, dz = rx - rest_offset[0], ry - rest_offset[1], rz - rest_offset[2]
    evx, evy = k.car_vx - k.caravan_vx, k.car_vy - k.caravan_vy
    dvx, dvy, dvz = c * evx + s * evy, -s * evx + c * evy, k.car_vz - k.caravan_vz
    # Force on the caravan in caravan axes; the preload holds the nose up (z down).
    fcx = p.stiffness_x * dx + p.damping_x * dvx
    fcy = p.stiffness_y * dy + p.damping_y * dvy
    fcz = p.stiffness_z * dz + p.damping_z * dvz - nose_load
    gamma = k.car_yaw - k.caravan_yaw
    gamma = math.atan2(math.sin(gamma), math.cos(gamma))
    gamma_rate = k.car_yaw_rate - k.caravan_yaw_rate
    m_st = p.stabiliser_moment * math.tanh(gamma_rate / p.stabiliser_smoothing_rate)
    # On the car: -F, rotated from caravan axes into car axes (angle -gamma).
    cg, sg = math.cos(gamma), math.sin(gamma)
    car_fx = -(cg * fcx + sg * fcy)
    car_fy = -(-sg * fcx + cg * fcy)
    return LinkForces(car_fx, car_fy, -fcz, -m_st, fcx, fcy, fcz, m_st, gamma, gamma_rate, dx, dy, dz)


# How far apart the ball and the coupling head may start, in place and in velocity: the link
# absorbs a start offset of a few centimetres (heights, the trim) into its rest length, but one
# of metres or m/s is two vehicles started in different places or at different speeds.
START_OFFSET_LIMIT = 0.5       # m
START_SPEED_LIMIT = 0.5        # m/s


def start_mismatch(k: LinkKinematics) -> str | None:
    """Why the two vehicles cannot be coupled as they start (None: they can)."""
    rx, ry, rz = relative_position(k)
    apart = math.sqrt(rx * rx + ry * ry + rz * rz)
    if apart > START_OFFSET_LIMIT:
        return (f"the car's ball and the caravan's coupling head start {apart:.3g} m apart (caravan axes "
                f"x {rx:+.3g}, y {ry:+.3g}, z {rz:+.3g} m; at most {START_OFFSET_LIMIT:g} m): the two "
                f"vehicles' initial positions disagree (initial_hitch_x, initial_hitch_y, initial_yaw)")
    ex, ey, ez = k.car_vx - k.caravan_vx, k.car_vy - k.caravan_vy, k.car_vz - k.caravan_vz
    closing = math.sqrt(ex * ex + ey * ey + ez * ez)
    if closing > START_SPEED_LIMIT:
        car, van = math.hypot(k.car_vx, k.car_vy), math.hypot(k.caravan_vx, k.caravan_vy)
        head = (f"the car's ball and the caravan's coupling head start {closing:.3g} m/s apart in velocity "
                f"(at most {START_SPEED_LIMIT:g} m/s): ")
        if abs(car - van) > 0.5 * closing:      # mostly a difference of speed
            return head + (f"the two vehicles' initial speeds disagree (car {car:.3g} m/s, caravan {van:.3g} m/s; "
                           f"initial_speed)")
        apart = math.degrees(math.atan2(k.car_vx * k.caravan_vy - k.car_vy * k.caravan_vx,
                                        k.car_vx * k.caravan_vx + k.car_vy * k.caravan_vy))
        return head + (f"their headings differ by {abs(apart):.3g} deg (car yaw {math.degrees(k.car_yaw):.3g} deg, "
                       f"caravan yaw {math.degrees(k.caravan_yaw):.3g} deg): the two vehicles' initial yaw "
                       f"angles disagree (initial_yaw)")
    return None


def link_outputs(f: LinkForces) -> dict[str, float]:
    """The unit's outputs (LINK_OUTPUTS) from its forces."""
    return {"car_fx": f.car_fx, "car_fy": f.car_fy, "car_fz": f.car_fz, "car_mz": f.car_mz,
            "caravan_fx": f.caravan_fx, "caravan_fy": f.caravan_fy, "caravan_fz": f.caravan_fz,
            "caravan_mz": f.caravan_mz, "articulation_angle": f.articulation_angle,
            "articulation_rate": f.articulation_rate,
            "deflection_x": f.dx, "deflection_y": f.dy, "deflection_z": f.dz}


def validate_towball(p: TowballParameters) -> None:
    validate_fields(p)


"""Driver models (thesis 3.3.16, Appendix F4): DRIV1 open loop and DRIV2 steer pad.

Pure functions over an explicit state (`DriverState`), so an FMU can save and
restore it. Sign conventions as the car: a positive steering-wheel angle
steers right (positive yaw rate); torques in N m, drive torque to the car's
driven axle in total.

DRIV1 (open loop): the steering-wheel angle is a one-sided pulse (half-sine,
triangular or rectangular; the thesis states neither shape nor width), a step reached over a linear ramp, one period of a sine, or a
time table read from CSV (linear interpolation). Drive torque comes from the
speed controller (or from the table's optional torque columns).

Speed controller (both models): drive torque = feed-forward (the car's trim
torque) + R_w * (K_p e + K_i integral e), e = set speed - forward speed; the
thesis' gain is a force per speed error (500 N s), converted to a torque with
the wheel radius. The set speed is constant or a linear ramp. Brake torque 0
(thesis: "The brake torque output from this model is set to zero").

DRIV2 (steer pad): a reference point `pad_lookahead` ahead of the CoG on the
car's x axis; its radial error e = |P - C| - R from the fixed circle centre C
(chosen so that the car starts tangent to the circle); steering-wheel angle =
direction * G_out * (K_p e + K_i integral e + K_d de/dt), with de/dt the
radial velocity of P (the thesis integrates that radial velocity for e and
again for the integral term; computing e from the geometry is the same signal
without drift).
"""
from __future__ import annotations

import bisect
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from .parameters import ParameterError, defaults_from, quantity, text, validate_fields

STEERING_MODES = ("none", "impulse", "step", "sine", "table", "steer-pad")
IMPULSE_SHAPES = ("half-sine", "triangle", "rectangle")


@dataclass(frozen=True)
@defaults_from("driver_f4.toml")
class DriverParameters:
    """DRIV1/DRIV2 settings; gains from Appendix F4."""
    steering_mode: str = text("steering input: none, impulse, step, sine, table or steer-pad")
    impulse_shape: str = text("impulse pulse shape: half-sine, triangle or rectangle")
    steer_table_file: str = text("CSV time table: time_s,steering_wheel_angle_rad[,drive_torque_Nm,brake_torque_Nm]")
    steer_amplitude: float = quantity("rad", "steering-wheel amplitude of the impulse/step/sine",
                                      typical=(-6.3, 6.3))       # a turn of the wheel either way
    steer_start: float = quantity("s", "start time of the steering input", nonnegative=True)
    steer_duration: float = quantity("s", "pulse width, ramp time of the step, or period of the sine", positive=True)
    set_speed: float = quantity("m/s", "set speed (start of the ramp)", nonnegative=True)
    final_set_speed: float = quantity("m/s", "set speed at the end of the ramp", nonnegative=True)
    speed_ramp_start: float = quantity("s", "start of the linear set-speed ramp", nonnegative=True)
    speed_ramp_duration: float = quantity("s", "duration of the set-speed ramp", positive=True)
    speed_gain: float = quantity("N.s/m", "speed controller proportional gain (force per speed error)", nonnegative=True)
    speed_integral_gain: float = quantity("N/m", "speed controller integral gain (force per integrated speed error)", nonnegative=True)
    wheel_radius: float = quantity("m", "tyre radius converting the controller force to drive torque", positive=True)
    feedforward_torque: float = quantity("N.m", "feed-forward drive torque (the car's trim torque)")
    caravan_brake_ratio: float = quantity("1", "caravan brake torque per car brake torque", nonnegative=True)
    pad_radius: float = quantity("m", "steer-pad circle radius", positive=True)
    pad_direction: float = quantity("1", "+1 right-hand circle (centre on the right), -1 left-hand")
    pad_lookahead: float = quantity("m", "reference point ahead of the CoG on the car x axis", nonnegative=True)
    pad_p_gain: float = quantity("1", "steer-pad proportional gain", nonnegative=True)
    pad_i_gain: float = quantity("1/s", "steer-pad integral gain", nonnegative=True)
    pad_d_gain: float = quantity("s", "steer-pad derivative gain", nonnegative=True)
    pad_output_gain: float = quantity("rad/m", "steering-wheel angle per metre of controller signal", nonnegative=True)
    pad_feedforward_wheelbase: float = quantity(
        "m", "wheelbase the driver assumes to start the integral at the kinematic steer (0: start at 0)", nonnegative=True)
    pad_feedforward_ratio: float = quantity("1", "steering ratio the driver assumes for that start value", positive=True)

    def __post_init__(self) -> None:
        validate_driver(self)

    @classmethod
    def baseline(cls) -> "DriverParameters":
        return cls()   # the defaults are the data file's values (defaults_from)

    def replace(self, **changes: Any) -> "DriverParameters":
        return dataclasses.replace(self, **changes)


def validate_driver(p: DriverParameters) -> None:
    validate_fields(p)
    if p.steering_mode not in STEERING_MODES:
        raise ParameterError(f"parameter 'steering_mode' must be one of {', '.join(STEERING_MODES)}, "
                             f"got {p.steering_mode!r}")
    if p.impulse_shape not in IMPULSE_SHAPES:
        raise ParameterError(f"parameter 'impulse_shape' must be one of {', '.join(IMPULSE_SHAPES)}, "
                             f"got {p.impulse_shape!r}")
    if p.pad_direction not in (1.0, -1.0):
        raise ParameterError(f"parameter 'pad_direction' must be +1 or -1, got {p.pad_direction!r}")
    if p.steering_mode == "table" and not p.steer_table_file:
        raise ParameterError("parameter 'steer_table_file' must name a CSV file in steering_mode 'table'")


class DriverInputs(NamedTuple):
    """What the driver sees of the car (coupling contract; lateral_velocity optional)."""
    x: float = 0.0                  # CoG inertial position [m]
    y: float = 0.0
    yaw: float = 0.0                # rad
    speed: float = 0.0              # forward speed u [m/s]
    yaw_rate: float = 0.0           # rad/s
    lateral_velocity: float = 0.0   # v [m/s] (improves the radial-velocity term; 0 if not connected)


@dataclass(frozen=True)
class DriverState:
    """Everything the driver remembers: two integrators and the steer-pad centre."""
    speed_integral: float = 0.0     # integral of (set speed - speed) [m]
    radial_integral: float = 0.0    # integral of the radial error [m s]
    centre_x: float = 0.0           # steer-pad circle centre [m]
    centre_y: float = 0.0

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)   # flat floats: no deep copy (dataclasses.asdict costs 30 us per state save)


# ---------------------------------------------------------------------------
# DRIV1: open-loop steering
# ---------------------------------------------------------------------------

class DriverTable(NamedTuple):
    """A time table read from CSV; columns absent from the file are None."""
    path: str
    time: tuple
    steering: tuple
    drive: tuple | None
    brake: tuple | None

    def value(self, column: tuple, t: float) -> float:
        return _interp(self.time, column, t)


_TABLE_HEADER = ("time_s", "steering_wheel_angle_rad", "drive_torque_Nm", "brake_torque_Nm")


def read_driver_table(path: str | Path) -> DriverTable:
    """Read `time_s,steering_wheel_angle_rad[,drive_torque_Nm,brake_torque_Nm]`.

    The first non-blank, non-'#' line is the header; times must increase
    strictly. Errors name the file and the line (ParameterError)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()     # -sig: a spreadsheet's byte-order mark
    except FileNotFoundError:
        raise ParameterError(f"driver table not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path}: cannot read driver table: {exc}") from None
    header: tuple | None = None
    rows: list[tuple[float, ...]] = []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            n = len(cells)
            if n not in (2, 3, 4) or tuple(cells) != _TABLE_HEADER[:n]:
                raise ParameterError(
                    f"{path}:{lineno}: header must be '{','.join(_TABLE_HEADER[:2])}' optionally followed by "
                    f"',{_TABLE_HEADER[2]}' and ',{_TABLE_HEADER[3]}', got {line!r}")
            header = tuple(cells)
            continue
        if len(cells) != len(header):
            raise ParameterError(f"{path}:{lineno}: expected {len(header)} values, got {len(cells)}: {line!r}")
        try:
            values = tuple(float(c) for c in cells)
        except ValueError:
            raise ParameterError(f"{path}:{lineno}: not a number in {line!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise ParameterError(f"{path}:{lineno}: values must be finite: {line!r}")
        if rows and values[0] <= rows[-1][0]:
            raise ParameterError(f"{path}:{lineno}: time {values[0]} does not increase "
                                 f"(previous {rows[-1][0]})")
        rows.append(values)
    if header is None or not rows:
        raise ParameterError(f"{path}: driver table has no data rows")
    cols = list(zip(*rows))
    return DriverTable(str(path), cols[0], cols[1],
                       cols[2] if len(cols) > 2 else None, cols[3] if len(cols) > 3 else None)


def _interp(ts: tuple, vs: tuple, t: float) -> float:
    """Linear interpolation, holding the end values outside the table."""
    if t <= ts[0]:
        return vs[0]
    if t >= ts[-1]:
        return vs[-1]
    k = bisect.bisect_right(ts, t)
    t0, t1 = ts[k - 1], ts[k]
    return vs[k - 1] + (vs[k] - vs[k - 1]) * (t - t0) / (t1 - t0)


def steering_open_loop(t: float, p: DriverParameters, table: DriverTable | None = None) -> float:
    """Steering-wheel angle of DRIV1 at time t [rad]."""
    mode = p.steering_mode
    if mode == "table":
        if table is None:
            raise ParameterError("steering_mode 'table' needs the table (read_driver_table)")
        return table.value(table.steering, t)
    s = t - p.steer_start
    T = p.steer_duration
    A = p.steer_amplitude
    if mode == "none" or mode == "steer-pad" or s <= 0.0:
        return 0.0
    if mode == "impulse":
        if s >= T:
            return 0.0
        shape = p.impulse_shape
        if shape == "rectangle":
            return A
        if shape == "triangle":
            return A * (1.0 - abs(2.0 * s / T - 1.0))  # peak at T/2
        return A * math.sin(math.pi * s / T)           # half-sine, peak at T/2
    if mode == "step":
        return A * min(s / T, 1.0)
    if mode == "sine":
        return A * math.sin(2.0 * math.pi * s / T) if s < T else 0.0
    raise ParameterError(f"unknown steering_mode {mode!r}")


# ---------------------------------------------------------------------------
# Speed control
# ---------------------------------------------------------------------------

def set_speed(t: float, p: DriverParameters) -> float:
    """Set speed: constant, then a linear ramp to final_set_speed, then constant."""
    s = (t - p.speed_ramp_start) / p.speed_ramp_duration
    if s <= 0.0:
        return p.set_speed
    if s >= 1.0:
        return p.final_set_speed
    return p.set_speed + (p.final_set_speed - p.set_speed) * s


def speed_control_torque(t: float, speed: float, state: DriverState, p: DriverParameters) -> float:
    """Drive torque of the speed controller [N m] (may be negative: engine braking)."""
    e = set_speed(t, p) - speed
    force = p.speed_gain * e + p.speed_integral_gain * state.speed_integral
    return p.feedforward_torque + p.wheel_radius * force


# ---------------------------------------------------------------------------
# DRIV2: steer pad
# ---------------------------------------------------------------------------

def steerpad_centre(x0: float, y0: float, yaw0: float, p: DriverParameters) -> tuple[float, float]:
    """Circle centre at pad_radius to the car's right (left for direction -1): the car starts tangent."""
    k = p.pad_direction * p.pad_radius
    return float(x0 - k * math.sin(yaw0)), float(y0 + k * math.cos(yaw0))


def steerpad_error(inputs: DriverInputs, state: DriverState, p: DriverParameters) -> tuple[float, float]:
    """Radial error of the look-ahead point [m] and its rate [m/s]."""
    x, y, psi, u, r, v = inputs.x, inputs.y, inputs.yaw, inputs.speed, inputs.yaw_rate, inputs.lateral_velocity
    L = p.pad_lookahead
    c, s = math.cos(psi), math.sin(psi)
    dx = x + L * c - state.centre_x
    dy = y + L * s - state.centre_y
    rho = math.hypot(dx, dy)
    if rho < 1e-9:
        return -p.pad_radius, 0.0
    vx = u * c - v * s - r * L * s
    vy = u * s + v * c + r * L * c
    return rho - p.pad_radius, (vx * dx + vy * dy) / rho


def steerpad_steering(inputs: DriverInputs, state: DriverState, p: DriverParameters) -> float:
    e, de = steerpad_error(inputs, state, p)
    signal = p.pad_p_gain * e + p.pad_i_gain * state.radial_integral + p.pad_d_gain * de
    return p.pad_direction * p.pad_output_gain * signal


# ---------------------------------------------------------------------------
# The driver as a whole: initial state, outputs, derivatives, co-simulation step
# ---------------------------------------------------------------------------

def driver_initial_state(p: DriverParameters, inputs: DriverInputs) -> DriverState:
    """State at t = 0 for a car at `inputs`: steer-pad centre tangent to the car.

    With pad_feedforward_wheelbase > 0 and an integral gain, the radial
    integral starts where the steering equals the kinematic (Ackermann)
    steering-wheel angle ratio * wheelbase / radius, so the car does not
    first run straight off the circle while the slow integral builds up."""
    cx, cy = steerpad_centre(inputs.x, inputs.y, inputs.yaw, p)
    state = DriverState(0.0, 0.0, cx, cy)
    if p.steering_mode == "steer-pad" and p.pad_feedforward_wheelbase > 0.0 and p.pad_i_gain > 0.0 \
            and p.pad_output_gain > 0.0:
        e, de = steerpad_error(inputs, state, p)
        target = p.pad_feedforward_ratio * p.pad_feedforward_wheelbase / p.pad_radius    # rad, magnitude
        signal = target / p.pad_output_gain
        integral = (signal - p.pad_p_gain * e - p.pad_d_gain * de) / p.pad_i_gain
        state = dataclasses.replace(state, radial_integral=float(integral))
    return state


# The unit's inputs (name, unit, description), in the order of its input record (the FMU declares them).
# The last one is not part of the record: the feed-forward torque adds to the parameter.
DRIVER_INPUTS = (
    ("x", "m", "car CoG inertial X"),
    ("y", "m", "car CoG inertial Y"),
    ("yaw", "rad", "car yaw"),
    ("speed", "m/s", "car forward speed"),
    ("yaw_rate", "rad/s", "car yaw rate"),
    ("lateral_velocity", "m/s", "car lateral velocity (optional)"),
    ("feedforward_drive_torque", "N.m", "feed-forward drive torque (the car's trim torque), added to the parameter"),
)

# The unit's outputs (name, unit, description): what the FMU publishes, computed below.
DRIVER_OUTPUTS = (
    ("steering_wheel_angle", "rad", "steering-wheel angle, positive steers right"),
    ("drive_torque", "N.m", "total drive torque"),
    ("brake_torque", "N.m", "total car brake torque"),
    ("caravan_brake_torque", "N.m", "total caravan brake torque"),
    ("current_set_speed", "m/s", "set speed at this time (the ramp's current value)"),
    ("radial_error", "m", "steer-pad radial error of the look-ahead point"),
)


def driver_outputs(t: float, inputs: DriverInputs, state: DriverState, p: DriverParameters,
                   table: DriverTable | None = None) -> dict[str, float]:
    """steering_wheel_angle, drive_torque, brake_torque, caravan_brake_torque and monitors."""
    if p.steering_mode == "steer-pad":
        swa = steerpad_steering(inputs, state, p)
        radial_error = steerpad_error(inputs, state, p)[0]
    else:
        swa = steering_open_loop(t, p, table)
        radial_error = 0.0
    if p.steering_mode == "table" and table is not None and table.drive is not None:
        drive = table.value(table.drive, t)
    else:
        drive = speed_control_torque(t, inputs.speed, state, p)
    brake = table.value(table.brake, t) if (p.steering_mode == "table" and table is not None
                                            and table.brake is not None) else 0.0
    return {"steering_wheel_angle": swa, "drive_torque": drive, "brake_torque": brake,
            "caravan_brake_torque": p.caravan_brake_ratio * brake,
            "current_set_speed": set_speed(t, p), "radial_error": radial_error}


def driver_derivatives(t: float, inputs: DriverInputs, state: DriverState,
                       p: DriverParameters) -> tuple[float, float]:
    """Rates of (speed_integral, radial_integral)."""
    de_speed = set_speed(t, p) - inputs.speed
    de_radial = steerpad_error(inputs, state, p)[0] if p.steering_mode == "steer-pad" else 0.0
    return de_speed, de_radial


def driver_step(t: float, h: float, inputs: DriverInputs, state: DriverState,
                p: DriverParameters) -> DriverState:
    """Advance the integrators over a communication step with the inputs held (trapezoidal in t)."""
    a0 = driver_derivatives(t, inputs, state, p)
    a1 = driver_derivatives(t + h, inputs, state, p)
    return dataclasses.replace(state, speed_integral=float(state.speed_integral + 0.5 * h * (a0[0] + a1[0])),
                               radial_integral=float(state.radial_integral + 0.5 * h * (a0[1] + a1[1])))

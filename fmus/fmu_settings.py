"""The FMUs' own settings: their parameters beyond the physics records (where and how fast a
vehicle's steady run starts, the angles past which its small-angle model stops, the coupling's
numerics), stated once for the slave scripts, the monolithic reference and the command line's
messages. Light to import: no pythonfmu, no physics."""
from __future__ import annotations


def vehicle_start_parameters(hitch_point: str) -> tuple[tuple[str, float, str, str], ...]:
    """A vehicle FMU's parameters beyond its physics record: where and how fast its steady straight
    run starts, and the roll and pitch angles past which its small-angle model stops the run. The
    same for the car and the caravan; `hitch_point` names what the hitch outputs follow."""
    return (
        ("initial_speed", 25.0, "m/s", "forward speed of the steady straight run (trim) at t = 0"),
        ("initial_hitch_x", 0.0, "m", f"inertial X of the {hitch_point} at t = 0"),
        ("initial_hitch_y", 0.0, "m", f"inertial Y of the {hitch_point} at t = 0"),
        ("initial_yaw", 0.0, "rad", "yaw angle at t = 0"),
        ("max_roll_angle", 0.35, "rad", "roll angle beyond which the run stops (small-angle model; roll-over)"),
        ("max_pitch_angle", 0.35, "rad", "pitch angle beyond which the run stops (small-angle model; pitch-over)"),
    )


# numerical settings every unit with continuous states has
INTEGRATION_PARAMETERS: tuple[tuple[str, float, str, str], ...] = (
    ("input_extrapolation", 1.0, "1",
     "inputs over a step: 0 held at their values at its start (zero-order hold), 1 extrapolated "
     "linearly from the last two communication points (makes the coupling second order)"),
)

# name, default, unit and description of each FMU's own parameters, by its component's name
FMU_SETTINGS: dict[str, tuple[tuple[str, float, str, str], ...]] = {
    "car": (*vehicle_start_parameters("tow-ball centre"), *INTEGRATION_PARAMETERS),
    "caravan": (*vehicle_start_parameters("coupling head"), *INTEGRATION_PARAMETERS),
    "towball": (),      # no continuous states: its outputs follow its inputs
    "driver": (),
}

"""The vehicle FMUs' parameters beyond their physics records: light to import (the monolithic
reference reads the defaults too, without pythonfmu)."""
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

"""The car's and the caravan's own checks: their start parameters, and their roll and pitch limits."""
from __future__ import annotations

import math

from vehicle_physics.parameters import ParameterError

from .fmu_settings import vehicle_start_parameters


def angle_limit_reason(what: str, angle: float, limit: float, event: str, option: str) -> str | None:
    """Why a step must stop at this roll or pitch angle, or None. Past its limit it is an `event`
    (a roll-over); past 90 degrees where the limit is below that, the angle got there within the one
    step after it was checked below the limit: the integration diverged."""
    if abs(angle) > 0.5 * math.pi > limit:
        return (f"{what} angle {math.degrees(angle):.3g} deg one step after it was within {option}: the state "
                f"diverged, not a {event} (the step may be too long for parameters this far from a car's "
                f"or caravan's, or the inputs beyond what the model takes), run stopped")
    if abs(angle) > limit:
        return f"{what} angle {math.degrees(angle):.1f} deg exceeds {option} ({math.degrees(limit):.1f} deg): " \
               f"{event}, run stopped"
    return None


def check_vehicle_start_parameters(slave) -> None:
    """ParameterError naming a start parameter (vehicle_start_parameters) that is not finite, or an
    angle limit that is not positive."""
    for name, *_ in vehicle_start_parameters(""):
        if not math.isfinite(float(getattr(slave, name))):
            raise ParameterError(f"parameter '{name}' must be finite")
    for name in ("max_roll_angle", "max_pitch_angle"):
        if float(getattr(slave, name)) <= 0.0:
            raise ParameterError(f"parameter '{name}' must be > 0")

"""What a unit says when it refuses: its own checks' exception, and a message any host can print."""


class ModelError(Exception):
    """A user-facing problem (parameter, input, physics limit) with a clear message."""


def printable(message: str) -> str:
    """A log message without '%': some hosts pass it through printf as the format string."""
    return message.replace("%", " percent")

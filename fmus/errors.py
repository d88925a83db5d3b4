"""The one exception a unit's own checks raise: logged with its message, the call refused."""


class ModelError(Exception):
    """A user-facing problem (parameter, input, physics limit) with a clear message."""

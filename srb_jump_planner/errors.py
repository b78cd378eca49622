"""Error types of the planner core.

Every error that reaches a user names the offending field and what would have been accepted,
so that a CLI or a ROS service can pass the message on unchanged.
"""


class ConfigError(ValueError):
    """A robot or planner configuration value is missing or out of range."""

    def __init__(self, field, message):
        """Record the dotted name of the bad field and a message that states the allowed range."""
        super().__init__(f"{field}: {message}")
        self.field = field


class SpecError(ValueError):
    """A jump request is malformed: the message names the field and its allowed range."""

    def __init__(self, field, message):
        """Record the request field that was rejected."""
        super().__init__(f"{field}: {message}")
        self.field = field


class InfeasibleError(ValueError):
    """A jump request exceeds what the robot can physically do; the message gives the bound."""

    def __init__(self, field, message, bound=None):
        """Record the field, the message and the achievable bound (same units as the field)."""
        super().__init__(f"INFEASIBLE: {field}: {message}")
        self.field = field
        self.bound = bound


class SolverError(RuntimeError):
    """The NLP solver did not return a solution (failure or time limit)."""

    def __init__(self, message, status="", timeout=False, iterations=0):
        """Record the solver status string and whether the time limit was hit."""
        super().__init__(message)
        self.status = status
        self.timeout = bool(timeout)
        self.iterations = int(iterations)

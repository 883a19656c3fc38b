"""Exceptions that report bad input: they name the bad field and what was expected.

The command line prints them in one line with exit code 2. Library code raises a subclass of
``LocoqpInputError`` (which is also a ``ValueError``) for every input it rejects.
"""


class LocoqpInputError(ValueError):
    """Base class of locoqp's bad-input errors."""


class FootstepPlanningError(LocoqpInputError):
    """A goal, command or step list that cannot be planned within the limits. The message names the goal
    (or step) and the limit; ``limit`` holds the limit's field name (``None`` if not a single limit)."""

    def __init__(self, message: str, limit: str | None = None):
        super().__init__(message)
        self.limit = limit

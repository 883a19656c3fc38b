"""Exceptions that report bad input: they name the bad field and what was expected.

The command line prints them in one line with exit code 2. Library code raises a subclass of
``LocoqpInputError`` (which is also a ``ValueError``) for every input it rejects.
"""


class LocoqpInputError(ValueError):
    """Base class of locoqp's bad-input errors."""

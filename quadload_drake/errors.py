"""The one error type users see: bad input, reported as one line with exit status 2."""

__all__ = ["InputError", "Refusal"]


class InputError(Exception):
    """Bad input (file, config, option or infeasible request); its message is one line."""


class Refusal(Exception):
    """The flight is refused before take-off (exit status 3): the lab's own prediction says the
    pass cannot be made safely. Its message names the binding constraint with its numbers."""

"""The one error type users see: bad input, reported as one line with exit status 2."""

__all__ = ["InputError"]


class InputError(Exception):
    """Bad input (file, config, option or infeasible request); its message is one line."""

"""The one error type users see: bad input, reported as one line with exit status 2.

See docs/conventions.md#exit-status.
"""

__all__ = [
    "InputError",
    "Infeasible",
    "Refusal",
    "EXIT_OK",
    "EXIT_FAILED",
    "EXIT_BAD_INPUT",
    "EXIT_REFUSED",
    "EXIT_INTERRUPTED",
    "EXIT_INTERNAL",
    "EXIT_STATUS",
    "read_problem",
]

# Exit status, the same for every verb. An internal error (a bug) is not a failed flight: 70.
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_REFUSED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
EXIT_INTERNAL = 70  # EX_SOFTWARE of sysexits.h
EXIT_STATUS = (
    "exit status, the same for every verb: 0 ok/passed, 1 flown and failed (a safe abort "
    "included), 2 bad input, 3 refused before take-off, 130 interrupted "
    "(70: an internal error, with its traceback)"
)


class InputError(Exception):
    """Bad input (file, config, option or infeasible request); its message is one line."""


class Infeasible(InputError):
    """A well-posed request that no swing meets: the solver found no solution to its program
    (infeasible, or given up on), the sequential convex programming stalled, or a state lies
    beyond the cable. Still bad input to the user (exit status 2); a search over candidates
    skips exactly these, while anything else (an unavailable solver, a malformed spec) stops it."""


class Refusal(Exception):
    """The flight is refused before take-off (exit status 3): the lab's own prediction says the
    pass cannot be made safely. Its message names the binding constraint with its numbers."""


def read_problem(error):
    """One line for a file that could not be read or parsed: for a YAML error its line, column and
    problem (PyYAML's first line alone, "while parsing a flow sequence", names neither)."""
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None)
    if mark is not None and problem:
        return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
    return (str(error).splitlines() or [type(error).__name__])[0]

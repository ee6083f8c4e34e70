"""The solvers a plan may use: Drake's convex (Clarabel, OSQP) and nonlinear (SNOPT, IPOPT,
NLopt) solvers, which of them this Drake build runs, their options, and their word on a result;
and ``drake_notes_muted``, which keeps Drake's informational log lines off the console."""

import contextlib
import functools
import logging

import numpy as np
from pydrake.solvers import (
    ClarabelSolver,
    IpoptSolver,
    NloptSolver,
    OsqpSolver,
    SnoptSolver,
    SolutionResult,
    SolverOptions,
)

from quadload_drake.common.errors import InputError

__all__ = [
    "SOLVERS",
    "CONVEX_SOLVERS",
    "INFEASIBLE_RESULTS",
    "available_solvers",
    "solver_for",
    "clarabel_options",
    "osqp_options",
    "solution_status",
    "drake_notes_muted",
]

SOLVERS = {
    "clarabel": ClarabelSolver,
    "osqp": OsqpSolver,
    "snopt": SnoptSolver,
    "ipopt": IpoptSolver,
    "nlopt": NloptSolver,
}
CONVEX_SOLVERS = ("clarabel", "osqp")
INFEASIBLE_RESULTS = (SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded)


@functools.cache
def available_solvers():
    """Names (keys of SOLVERS) of the solvers this Drake build can run (a tuple)."""
    names = []
    for name, cls in SOLVERS.items():
        solver = cls()
        if solver.available() and solver.enabled():
            names.append(name)
    return tuple(names)


def solver_for(name):
    """The solver called ``name`` and the options to try in turn; InputError if this build lacks
    it."""
    name = name.lower()
    available = available_solvers()
    if name not in available:
        raise InputError(
            f"unknown or unavailable solver '{name}' (available: {', '.join(available)})"
        )
    if name == "clarabel":
        return SOLVERS[name](), clarabel_options()
    if name == "osqp":  # OSQP's defaults (1e-3) are far looser than the accuracy asked here
        return SOLVERS[name](), osqp_options(1e-9, 100000)
    options = SolverOptions()
    if name == "ipopt":
        options.SetOption(IpoptSolver.id(), "print_level", 0)
    return SOLVERS[name](), [options]


def clarabel_options(equilibrate=False):
    """Clarabel's options to try in turn on a small, well-scaled QP: iterative refinement (and,
    unless ``equilibrate``, equilibration) off, as they only cost time there; then, should that
    fail, Clarabel's defaults."""
    fast = SolverOptions()
    fast.SetOption(ClarabelSolver.id(), "iterative_refinement_enable", False)
    if not equilibrate:
        fast.SetOption(ClarabelSolver.id(), "equilibrate_enable", False)
    return [fast, SolverOptions()]


def osqp_options(tolerance, max_iter, polish=False):
    """OSQP's options (one set): absolute and relative ``tolerance``, at most ``max_iter``
    iterations, and ``polish`` (the active set's exact optimum) or not."""
    options = SolverOptions()
    settings = [("eps_abs", tolerance), ("eps_rel", tolerance), ("max_iter", max_iter)]
    for key, value in settings + ([("polishing", 1)] if polish else []):
        options.SetOption(OsqpSolver.id(), key, value)
    return [options]


def solution_status(result):
    """The solver's own word on the result (Clarabel/OSQP status, SNOPT info) and Drake's."""
    details = result.get_solver_details()
    own = getattr(details, "status", getattr(details, "info", None))
    text = result.get_solution_result().name.lstrip("k")
    if isinstance(own, (int, np.integer)):
        own = f"{type(details).__name__.replace('SolverDetails', '')} code {own}"
    elif own is not None and not isinstance(own, str):
        own = str(own)
    return f"{text} ({own})" if own else text


@contextlib.contextmanager
def drake_notes_muted():
    """Within the block, Drake's log (the "drake" logger) shows warnings and errors only, not its
    notes (a solver's "Clarabel returns …", Meshcat's URL): they are reported in the caller's own
    words instead. The level is restored on leaving."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        yield
    finally:
        drake_log.setLevel(level)

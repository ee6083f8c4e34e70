"""The ``quadload-drake`` command: thin verbs over the package's modules.

Each verb lives in its own module with ``add_arguments(parser)`` and ``run(args) -> int``.
Bad input is one line on stderr and exit status 2; nothing is written then. Exit status, the
same for every verb: 0 ok/passed, 1 flown and failed, 2 bad input, 3 refused before take-off
(``quadload_drake.mission.verdict``), 130 interrupted; an internal error (a bug) is 70, never 1.

See docs/conventions.md#exit-status.
"""

import os

# One BLAS thread, unless the caller chose: the matrices here are small, a second thread on a
# busy machine spins for more CPU than it saves, and the process pool of a sweep runs one worker
# per core already. Set before numpy loads (docs/performance.md).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import re
import sys
import traceback

from quadload_drake.common.errors import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_STATUS,
    InputError,
)
from quadload_drake.common.outputs import json_to_stdout

__all__ = ["main"]

# verb -> one-line help
VERBS = {
    "demo": "the whole mission: identify, plan, fly through the window, report",
    "fly": "fly one window pass (a given plan, or planning itself)",
    "sweep": "Monte Carlo robustness of the mission, per tracker",
    "idflight": "fly the chirp identification flight and log it",
    "identify": "identify the LOES from a flight log CSV",
    "plan": "plan the swing-up trajectory on a LOES",
    "replay": "feed a recorded log through a mission's desktop controller (a dry run)",
    "figures": "draw the paper's figures",
    "diagrams": "export the Drake diagram graphs",
    "world": "print a world (the default or a file) as YAML",
}


def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadload-drake")
    except PackageNotFoundError:  # run from a source tree that was not installed
        return "unknown (not installed)"


def _verb_module(verb):
    """The module of ``verb`` (``add_arguments``, ``run``), imported only when it is the one
    chosen: each pulls in parts of Drake."""
    if verb == "demo":
        from quadload_drake.commands import demo as module
    elif verb == "fly":
        from quadload_drake.commands import fly as module
    elif verb == "sweep":
        from quadload_drake.commands import sweep as module
    elif verb == "idflight":
        from quadload_drake.commands import idflight as module
    elif verb == "identify":
        from quadload_drake.commands import identify as module
    elif verb == "plan":
        from quadload_drake.commands import plan as module
    elif verb == "replay":
        from quadload_drake.commands import replay as module
    elif verb == "figures":
        from quadload_drake.commands import figures as module
    elif verb == "diagrams":
        from quadload_drake.commands import diagrams as module
    else:  # (VERBS names no other)
        from quadload_drake.commands import world as module
    return module


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


def _parser(verb):
    """The parser; only the chosen verb's module is imported (each pulls in parts of Drake)."""
    parser = _Parser(prog="quadload-drake", description=__doc__.splitlines()[0], epilog=EXIT_STATUS)
    parser.add_argument("--version", action="version", version=f"quadload-drake {_version()}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    sub.required = True
    for name, help_text in VERBS.items():
        p = sub.add_parser(name, help=help_text, description=help_text, epilog=EXIT_STATUS)
        if name == verb:
            module = _verb_module(name)
            module.add_arguments(p)
            p.set_defaults(run=module.run)
    return parser


NEGATIVE_NUMBERS = re.compile(r"^-\.?\d")  # "-1.35", "-.5", "-1.35,4.1,0.06" (a LOES with K < 0)


def _values_attached(argv):
    """``argv`` with a negative number (or a list of numbers) that follows an option joined to
    it as ``--option=-1.35,4.1,0.06``: argparse reads a word starting with "-" as an option unless
    it is a single negative number, and no verb has an option that looks like a number."""
    out = []
    for word in argv:
        if out and NEGATIVE_NUMBERS.match(word) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={word}"
        else:
            out.append(word)
    return out


def _empty_option(argv):
    """The first option given an empty value (``--loes ""`` or ``--loes=``), or None: argparse
    takes it, and a verb would read it as "not given" and use the default."""
    for before, word in zip([""] + argv, argv):
        if word.startswith("--") and word.endswith("="):
            return word[:-1]
        if word == "" and before.startswith("--") and "=" not in before:
            return before
    return None


def main(argv=None) -> int:
    argv = _values_attached(sys.argv[1:] if argv is None else list(argv))
    empty = _empty_option(argv)
    if empty is not None:
        print(
            f"quadload-drake: error: {empty} is given an empty value (leave it out for its "
            "default)",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    args = _parser(argv[0] if argv else None).parse_args(argv)
    try:
        with json_to_stdout(getattr(args, "json", None)):
            return args.run(args)
    except InputError as e:
        print(f"quadload-drake {args.verb}: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("quadload-drake: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:  # a bug, not a failed flight: its own exit status, and the traceback
        traceback.print_exc()
        print(
            f"quadload-drake {args.verb}: internal error (exit {EXIT_INTERNAL}); please report it "
            "with the traceback above",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())

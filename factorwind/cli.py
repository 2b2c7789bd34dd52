"""The ``factorwind`` command line: argument parsing, exit codes, error lines.

Each verb lives in its own module under :mod:`factorwind.commands` with
``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``; this
module only collects them, lets positionals follow options, and turns every
:class:`FactorwindError` into one line on stderr with exit status 2 (as is
``factorwind`` without a verb, after printing the usage).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import warnings

# Before numpy loads OpenBLAS: the verbs' linear algebra is small blocks (3×3 covariances, per-sample
# rotations), on which OpenBLAS's threads spin more than they help (docs/performance.md); a user's own
# setting is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from factorwind import __version__, commands
from factorwind.errors import FactorwindError, FlightLogWarning

EXIT_INPUT_ERROR = 2


def _command_modules(only: str | None = None):
    """The verbs' modules, every one, or only the one whose name is ``only`` (when there is such a module:
    a verb's imports are then the only ones a run pays for)."""
    names = sorted(info.name for info in pkgutil.iter_modules(commands.__path__))
    if only is not None:  # a module is named as its verb (a trailing _ where the verb is a keyword)
        module = importlib.import_module(f"{commands.__name__}.{only}_") if f"{only}_" in names else \
            importlib.import_module(f"{commands.__name__}.{only}") if only in names else None
        if getattr(module, "NAME", None) == only:
            yield module
            return
    for name in names:
        module = importlib.import_module(f"{commands.__name__}.{name}")
        if hasattr(module, "NAME"):
            yield module


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser: every verb, or with ``only`` just that verb's (when it names one)."""
    parser = argparse.ArgumentParser(
        prog="factorwind",
        description="Estimate the wind a multicopter feels, with its covariance, from IMU, pose "
        "and ESC data (rotor power + drag in a GTSAM factor graph). Units SI, frames NED / FRD.",
    )
    parser.add_argument("--version", action="version", version=f"factorwind {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in _command_modules(only):
        p = sub.add_parser(module.NAME, help=module.HELP, description=getattr(module, "DESCRIPTION", module.HELP))
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _verbs(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def parse(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace | None:
    """The verb's arguments, positionals and options in any order (``calibrate A -o x.toml B``); None: no verb.

    argparse cannot intermix positionals and options through subparsers, so the verb's own
    parser reads everything after the verb's name (a verb with verbs of its own parses as usual).
    """
    at = next((i for i, a in enumerate(argv) if not a.startswith("-")), None)
    verbs = _verbs(parser)
    if at is None or at > 0 or argv[at] not in verbs:
        args = parser.parse_args(argv)  # -h, --version, an unknown verb or option: argparse's own answer
        return args if hasattr(args, "_run") else None
    verb = verbs[argv[at]]
    nested = any(isinstance(a, argparse._SubParsersAction) for a in verb._actions)
    try:
        args = verb.parse_args(argv[at + 1:]) if nested else verb.parse_intermixed_args(argv[at + 1:])
    except TypeError:  # a feature intermixed parsing lacks (argparse.REMAINDER, ...): the usual order then
        args = verb.parse_args(argv[at + 1:])
    args.command = argv[at]
    return args


def _warning_line(message, category, filename, lineno, file=None, line=None):
    print(f"factorwind: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # a verb as the first argument: only its module is imported (the others' imports cost a start-up share)
    parser = build_parser(argv[0] if argv and not argv[0].startswith("-") else None)
    args = parse(parser, argv)
    if args is None:  # no verb: nothing was done, which a script should notice
        parser.print_help(sys.stderr)
        return EXIT_INPUT_ERROR
    warnings.showwarning = _warning_line
    warnings.simplefilter("always", FlightLogWarning)
    try:
        return int(args._run(args) or 0)
    except FactorwindError as exc:
        print(f"factorwind {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT_ERROR
    except KeyboardInterrupt:
        print(f"factorwind {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""The ``micropush`` command line.

Each subcommand is two functions, ``_<name>_arguments(parser)`` and
``_<name>(args) -> exit status``, plus one line in :data:`COMMANDS`. Errors a user
can fix (any :class:`~micropush.errors.MicropushError`) print as plain lines on
stderr, exit status 2 for configuration errors and 1 for the others; anything else
is an internal error (status 3). ``--debug`` adds tracebacks.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Callable, Sequence

from micropush import __version__
from micropush.errors import ConfigError, MicropushError
from micropush.loader import load_any
from micropush.spec import ExperimentSpec, MacroSpec, ProfileSpec

__all__ = ["COMMANDS", "build_parser", "main"]

AddArguments = Callable[[argparse.ArgumentParser], None]
Handler = Callable[[argparse.Namespace], int]

EXIT_OK, EXIT_ERROR, EXIT_CONFIG, EXIT_INTERNAL = 0, 1, 2, 3


# ---------------------------------------------------------------- validate


def _validate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="experiment, macro or profile")


def _validate(args: argparse.Namespace) -> int:
    """Check experiments, macros and hardware profiles; report every problem found."""
    status = EXIT_OK
    for file in args.files:
        try:
            kind, _ = load_any(file)
        except ConfigError as e:
            status = EXIT_CONFIG
            for issue in e.issues:
                print(issue)
        else:
            print(f"{file}: ok ({kind})")
    return status


# ---------------------------------------------------------------- schema

_SCHEMAS = {"experiment": ExperimentSpec, "macro": MacroSpec, "profile": ProfileSpec}


def _schema_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=sorted(_SCHEMAS), help="which YAML contract")


def _schema(args: argparse.Namespace) -> int:
    """Print the JSON Schema of an experiment, macro or profile file."""
    print(json.dumps(_SCHEMAS[args.kind].model_json_schema(), indent=2))
    return EXIT_OK


# ---------------------------------------------------------------- registry

#: Subcommand name → (add its arguments, run it). The handler's docstring is its help.
COMMANDS: dict[str, tuple[AddArguments, Handler]] = {
    "validate": (_validate_arguments, _validate),
    "schema": (_schema_arguments, _schema),
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="micropush",
        description="Script, simulate and run force-controlled pushing of micro-parts.",
    )
    parser.add_argument("--version", action="version", version=f"micropush {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (add_arguments, handler) in COMMANDS.items():
        doc = (handler.__doc__ or "").strip().splitlines()
        summary = doc[0] if doc else None
        command = sub.add_parser(name, help=summary, description=summary, parents=[common])
        add_arguments(command)
        command.set_defaults(handler=handler)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version or a usage error
        return e.code if isinstance(e.code, int) else EXIT_CONFIG
    handler: Handler | None = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return EXIT_CONFIG
    try:
        return handler(args)
    except MicropushError as e:
        if args.debug:
            traceback.print_exc()
        print(str(e), file=sys.stderr)
        return EXIT_CONFIG if isinstance(e, ConfigError) else EXIT_ERROR
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        if args.debug:
            traceback.print_exc()
        print(f"internal error: {type(e).__name__}: {e}", file=sys.stderr)
        print("rerun with --debug for a traceback", file=sys.stderr)
        return EXIT_INTERNAL

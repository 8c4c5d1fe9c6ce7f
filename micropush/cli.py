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
import os
import re
import sys
import traceback
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from pydantic import BaseModel

from micropush.bench.commands import (
    add_bench_arguments,
    add_reproduce_arguments,
    bench,
    finite,
    reproduce,
)
from micropush.errors import ConfigError, Issue, MicropushError
from micropush.loader import load_any
from micropush.resources import DEFAULT_EXPERIMENT, DEFAULT_PROFILE
from micropush.spec import ExperimentSpec, MachineSpec, MacroSpec, ProfileSpec
from micropush.version import __version__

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

_SCHEMAS: dict[str, type[BaseModel]] = {
    "experiment": ExperimentSpec,
    "macro": MacroSpec,
    "profile": ProfileSpec,
}


def _schema_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=sorted(_SCHEMAS), help="which YAML contract")


def _schema(args: argparse.Namespace) -> int:
    """Print the JSON Schema of an experiment, macro or profile file."""
    if args.kind == "profile":
        from typing import Annotated, Union

        from pydantic import Field, TypeAdapter

        from micropush.hardware.registry import backends

        models = tuple(b.profile_spec() for b in backends().values())
        # a union of the installed kinds' models, known only at run time
        union: Any = Annotated[Union[models], Field(discriminator="kind")]  # noqa: UP007
        print(json.dumps(TypeAdapter(union).json_schema(), indent=2))
        return EXIT_OK
    print(json.dumps(_SCHEMAS[args.kind].model_json_schema(), indent=2))
    return EXIT_OK


# ---------------------------------------------------------------- run


def _run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="experiment YAML file")
    parser.add_argument("--seed", type=int, default=None, help="override the experiment's seed")
    parser.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="run directory (default: runs/<name>-<time>-seed<N>)",
    )
    parser.add_argument(
        "--profile",
        metavar="NAME|FILE",
        default=None,
        help="hardware profile (default: the experiment's, else simulated)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _run(args: argparse.Namespace) -> int:
    """Run an experiment on a hardware profile and record it in a run directory."""
    from pathlib import Path

    from micropush.hardware.sim.compile_notice import compile_notice
    from micropush.loader import load_run, resolve_macro
    from micropush.report.progress import RunProgress
    from micropush.runtime.interrupt import catch_signals
    from micropush.runtime.session import run_experiment

    if args.seed is not None and args.seed < 0:
        raise ConfigError(Issue("command line", 0, 0, "--seed", "expected a seed >= 0"))
    experiment, profile = load_run(args.file, args.profile)
    base = Path(args.file).resolve().parent
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise ConfigError(
            Issue("command line", 0, 0, "--out", f"{out} is a file; expected a run directory")
        )
    if out is not None and out.exists() and any(out.iterdir()):
        raise ConfigError(
            Issue("command line", 0, 0, "--out", f"{out} already exists and is not empty")
        )
    if out is not None:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            reason = e.strerror or type(e).__name__
            raise ConfigError(
                Issue("command line", 0, 0, "--out", f"cannot create {out}: {reason}")
            ) from None
    with (
        catch_signals() as stop,
        RunProgress(experiment, enabled=not args.no_progress) as progress,
        compile_notice(progress.notice),
    ):
        result = run_experiment(
            experiment,
            profile,
            lambda name: resolve_macro(name, base_dir=base),
            seed=args.seed,
            out_dir=out,
            on_block=progress.update,
            notice=progress.notice,
            stop=stop,
        )
    s = result.summary
    p = s.final_pose
    pose = (
        f"final pose x={p.x_um:.1f} um y={p.y_um:.1f} um theta={p.theta_deg:.2f} deg"
        if p is not None
        else "no pose estimate"
    )
    print(
        f"{s.status}: {s.reason}; {pose}; max force {s.max_force_uN:.2f} uN "
        f"(limit {s.force_limit_uN:.1f} uN) -> {result.run_dir}"
    )
    if result.record_error:
        print(f"error: no summary.json: {result.record_error}", file=sys.stderr)
    if stop.requested and s.status == "aborted":
        return stop.exit_status
    return EXIT_OK if s.status == "succeeded" else EXIT_ERROR


# ---------------------------------------------------------------- graph


def _graph_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="an experiment or a macro")


def _graph(args: argparse.Namespace) -> int:
    """Print an experiment's or macro's composed state machine as a Mermaid diagram."""
    from functools import cache
    from pathlib import Path

    from micropush.loader import detect_kind, read_document, resolve_macro
    from micropush.report.graph import mermaid

    doc = read_document(args.file)
    if detect_kind(doc) == "profile":
        raise ConfigError(
            doc.issue(("kind",), "this is a hardware profile; expected an experiment or a macro")
        )
    _, spec = load_any(args.file)
    base = Path(args.file).resolve().parent
    find = cache(lambda name: resolve_macro(name, base_dir=base))

    def bind(name: str, values: dict[str, object]) -> MachineSpec:
        return find(name).bind(values)

    if isinstance(spec, MacroSpec):
        machine, title = spec.machine(), f"macro {spec.name}"
    else:
        assert isinstance(spec, ExperimentSpec)
        machine = spec.top_machine(find)
        use = spec.run
        title = spec.name if isinstance(use, MachineSpec) else f"{spec.name} (macro {use.use})"
    print(mermaid(machine, bind, title), end="")
    return EXIT_OK


# ---------------------------------------------------------------- detect


def _detect_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "file",
        metavar="FILE",
        help="a run's signals.h5 (or run directory), or a CSV of "
        "time and force with units in its header: 't [s], force [N]'",
    )
    parser.add_argument(
        "--profile",
        metavar="NAME|FILE",
        default=None,
        help="whose detectors (default: the run's own profile.yaml, else simulated)",
    )
    parser.add_argument("--time-unit", default=None, help="CSV: unit of the time column")
    parser.add_argument("--force-unit", default=None, help="CSV: unit of the force column")
    parser.add_argument(
        "--tare",
        default="20 ms",
        metavar="DURATION",
        help="CSV: the quiet start taken as the tare (default 20 ms)",
    )
    parser.add_argument(
        "--speed",
        default=None,
        metavar="SPEED",
        help="CSV: the stage speed after the tare (e.g. '0.2 mm/s'; default: at rest)",
    )
    parser.add_argument(
        "--json", action="store_true", help="end with one JSON object on the last line"
    )


def _quantity_option(text: str, dimension: str, option: str) -> float:
    from micropush.units import UnitError, parse_quantity

    try:
        return parse_quantity(text, dimension)  # type: ignore[arg-type]  # the dimension is one of the names parse_quantity takes
    except UnitError as e:
        raise ConfigError(Issue("command line", 0, 0, option, str(e))) from None


def _detect(args: argparse.Namespace) -> int:
    """Run a profile's detectors over a recorded force trace and print the events."""
    from micropush.loader import load_profile, resolve_profile
    from micropush.report.detect import detect_trace, read_trace

    tare = _quantity_option(args.tare, "time", "--tare")
    if not tare > 0:
        raise ConfigError(Issue("command line", 0, 0, "--tare", "expected a duration > 0"))
    speed = _quantity_option(args.speed, "velocity", "--speed") if args.speed else 0.0
    if not speed >= 0:
        raise ConfigError(Issue("command line", 0, 0, "--speed", "expected a speed >= 0"))
    trace = read_trace(
        args.file,
        time_unit=args.time_unit,
        force_unit=args.force_unit,
        tare_s=tare,
        speed_m_per_s=speed,
    )
    if args.profile is not None:
        profile = resolve_profile(args.profile, file="--profile")
    elif trace.profile_file is not None:
        profile = load_profile(trace.profile_file)
    else:
        profile = resolve_profile(DEFAULT_PROFILE)
    events, rate = detect_trace(trace, profile)
    stated = float(profile.sample_rate)
    if abs(rate - stated) > 1e-3 * stated:
        print(
            f"notice: the trace is sampled at {rate:.6g} Hz, the profile states "
            f"{stated:.6g} Hz; the detectors run at the trace's rate",
            file=sys.stderr,
        )
    print(
        f"{len(events)} events in {trace.t[-1] - trace.t[0]:.3f} s of {trace.source} "
        f"({profile.name} detectors, {rate:.6g} Hz)"
    )
    for e in events:
        print(f"{e.t:12.6f} s  {e.type:<15} {e.detector:<16} {e.value:.6g}")
    if args.json:
        rows = [
            {"type": e.type, "t": e.t, "detector": e.detector, "value": e.value} for e in events
        ]
        print(json.dumps(finite({"events": rows}), allow_nan=False))
    return EXIT_OK


# ---------------------------------------------------------------- reproduce


# ---------------------------------------------------------------- plot


def _plot_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", metavar="RUN_DIR", help="run directory to plot")
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="where to write the PNG files (default: RUN_DIR)"
    )


def _plot(args: argparse.Namespace) -> int:
    """Plot a run directory: force.png, path.png and (simulator) pose.png."""
    from pathlib import Path

    from micropush.record import SIGNALS_FILE, SUMMARY_FILE
    from micropush.report.plot import plot_run

    run_dir = Path(args.run_dir)
    if (run_dir / SIGNALS_FILE).is_file() and not (run_dir / SUMMARY_FILE).is_file():
        print(
            f"notice: {run_dir} has no {SUMMARY_FILE}: the run crashed or is still going; "
            "plotting its record up to the last flush",
            file=sys.stderr,
        )
    for path in plot_run(args.run_dir, args.out):
        print(path)
    return EXIT_OK


# ---------------------------------------------------------------- profiles


def _profiles_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="one JSON object per profile")


def _profiles(args: argparse.Namespace) -> int:
    """List the built-in hardware profiles: kind, how the rig is reached, capabilities."""
    from micropush.loader import resolve_profile
    from micropush.resources import builtin_names

    for name in builtin_names("hardware_profiles"):
        p = resolve_profile(name)
        caps = sorted(p.capabilities())
        about = " ".join(p.description.split())
        row = {
            "name": p.name,
            "kind": p.kind,
            "link": p.link(),
            "guard": p.guard.site,
            "sample_rate_Hz": p.sample_rate,
            "capabilities": caps,
            "description": about,
        }
        if args.json:
            print(json.dumps(row))
            continue
        print(f"{p.name} ({p.kind}): {p.link()}; guards on the {p.guard.site}")
        print(f"  capabilities: {', '.join(caps)}")
        if about:
            print(f"  {about}")
    return EXIT_OK


def _check_profile_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("profile", metavar="PROFILE", help="built-in profile name or file")
    parser.add_argument(
        "--experiment",
        metavar="FILE",
        default=None,
        help="the scene a simulated rig plays (default: the default experiment's)",
    )


def _check_profile(args: argparse.Namespace) -> int:
    """Reach a profile's rig: identify each device, read each sensor, report what it found."""
    from micropush.loader import load_experiment, resolve_profile
    from micropush.resources import builtin_file
    from micropush.runtime.check import check_profile

    profile = resolve_profile(args.profile)
    source = args.experiment or builtin_file("experiments", DEFAULT_EXPERIMENT)
    if source is None:
        raise ConfigError(Issue("command line", 0, 0, "--experiment", "no experiment to play"))
    report = check_profile(profile, load_experiment(source))
    for line in report.lines():
        print(line)
    return EXIT_OK if report.ok else EXIT_ERROR


# ---------------------------------------------------------------- emulate

#: Emulated controllers: name -> (module with ``main(argv)``, what it emulates).
EMULATORS = {
    "pi-gcs": ("micropush.emulate.pi_gcs", "a PI E-727 GCS2 controller on TCP"),
    "rt-target": ("micropush.emulate.rt_target", "a realtime target over CAN (socketcand)"),
}


def _emulate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "device",
        choices=sorted(EMULATORS),
        help="; ".join(f"{k}: {v[1]}" for k, v in sorted(EMULATORS.items())),
    )
    parser.add_argument(
        "options", nargs=argparse.REMAINDER, help="the emulator's options (see DEVICE --help)"
    )


def _emulate(args: argparse.Namespace) -> int:
    """Serve an emulated controller on 127.0.0.1 until interrupted (SIGINT or SIGTERM)."""
    import importlib

    module = importlib.import_module(EMULATORS[args.device][0])
    status = module.main(args.options)
    return int(status or 0)


# ---------------------------------------------------------------- registry

#: Subcommand name → (add its arguments, run it). The handler's docstring is its help.
COMMANDS: dict[str, tuple[AddArguments, Handler]] = {
    "validate": (_validate_arguments, _validate),
    "schema": (_schema_arguments, _schema),
    "run": (_run_arguments, _run),
    "bench": (add_bench_arguments, bench),
    "detect": (_detect_arguments, _detect),
    "graph": (_graph_arguments, _graph),
    "reproduce": (add_reproduce_arguments, reproduce),
    "plot": (_plot_arguments, _plot),
    "profiles": (_profiles_arguments, _profiles),
    "check-profile": (_check_profile_arguments, _check_profile),
    "emulate": (_emulate_arguments, _emulate),
}


class _Parser(argparse.ArgumentParser):
    """A parser whose usage errors are one line, ``command line: <option>: <what>`` (or
    the command for what is not an option's), and exit status 2."""

    def error(self, message: str) -> NoReturn:
        found = re.match(r"argument ([^:]+): (.*)", message, re.DOTALL)
        if found:
            where, what = found.group(1).split("/")[-1], found.group(2)
            if not where.startswith("-"):
                where, what = self.prog, f"{where}: {what}"
        else:
            where, what = self.prog, message
        self.exit(EXIT_CONFIG, f"command line: {where}: {' '.join(what.split())}\n")


def _unrecognized(args: argparse.Namespace, extras: list[str]) -> str:
    """One line for options a command does not take, naming those it does."""
    command = " ".join(
        str(part) for part in ("micropush", args.command, getattr(args, "what", None)) if part
    )
    takes = getattr(args, "options", None)
    also = f" ({command.removeprefix('micropush ')} takes {', '.join(takes)})" if takes else ""
    return f"command line: {command}: unrecognized arguments: {' '.join(extras)}{also}"


def _options(parser: argparse.ArgumentParser) -> list[str]:
    """The long options ``parser`` takes, but ``--help`` and ``--debug``."""
    return [
        o
        for action in parser._actions
        for o in action.option_strings
        if o.startswith("--") and o not in ("--help", "--debug")
    ]


def _leaves(parser: argparse.ArgumentParser) -> None:
    """Let every parser without sub-commands name the options it takes (for
    :func:`_unrecognized`)."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        parser.set_defaults(options=_options(parser))
    for action in subs:
        for child in action.choices.values():
            _leaves(child)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = _Parser(
        prog="micropush",
        description="Script, simulate and run force-controlled pushing of micro-parts.",
    )
    parser.add_argument("--version", action="version", version=f"micropush {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    common = _Parser(add_help=False)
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
        _leaves(command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = build_parser()
    try:
        args, extras = parser.parse_known_args(argv)
    except SystemExit as e:  # --help, --version or a usage error
        return e.code if isinstance(e.code, int) else EXIT_CONFIG
    if extras:
        print(_unrecognized(args, extras), file=sys.stderr)
        return EXIT_CONFIG
    handler: Handler | None = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return EXIT_CONFIG
    from micropush.runtime.recorder import left_unclean

    unclean_before = len(left_unclean())
    try:
        status = handler(args)
    except MicropushError as e:
        if args.debug:
            traceback.print_exc()
        print(str(e), file=sys.stderr)
        return EXIT_CONFIG if isinstance(e, ConfigError) else EXIT_ERROR
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (``| head``): nothing more to say to it; a
        # device's broken link arrives as a HardwareError, not as this
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except Exception as e:
        if args.debug:
            traceback.print_exc()
        print(f"internal error: {type(e).__name__}: {e}", file=sys.stderr)
        print("rerun with --debug for a traceback", file=sys.stderr)
        return EXIT_INTERNAL
    if len(left_unclean()) > unclean_before:
        # An HDF5 write failed in this command (see left_unclean): its broken file must
        # not be freed at interpreter exit, so end the process now.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    return status

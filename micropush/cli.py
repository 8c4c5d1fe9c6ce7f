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
import math
import os
import sys
import traceback
from collections.abc import Callable, Sequence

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

_SCHEMAS = {"experiment": ExperimentSpec, "macro": MacroSpec, "profile": ProfileSpec}


def _schema_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=sorted(_SCHEMAS), help="which YAML contract")


def _schema(args: argparse.Namespace) -> int:
    """Print the JSON Schema of an experiment, macro or profile file."""
    if args.kind == "profile":
        from typing import Annotated, Union

        from pydantic import Field, TypeAdapter

        from micropush.hardware.registry import backends

        models = tuple(b.profile_spec() for b in backends().values())
        union = Annotated[Union[models], Field(discriminator="kind")]  # noqa: UP007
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


# ---------------------------------------------------------------- bench


def _bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "what",
        choices=[
            "sim",
            "detectors",
            "stops",
            "interrupt",
            "diskfull",
            "fuzz",
            "rig",
            "profiles",
            "stream",
        ],
        help="what to measure",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=None,
        help="detectors: free and obstacle runs per condition (default 50); "
        "stops: runs per guard site (default 20)",
    )
    parser.add_argument(
        "--first-seed",
        type=int,
        default=None,
        help="first seed of the runs (detectors: default 4000, past the tuning seeds "
        "0-19, 1000-1039 and 2000-2039; stops: default 0); interrupt, diskfull, fuzz: the "
        "seed of their random draws (default 0); stream: the run's seed (default 0)",
    )
    parser.add_argument(
        "--conditions",
        nargs="*",
        metavar="COND",
        default=None,
        help="detectors: score over these operating conditions (names of the grid, or "
        "factor=value,... such as 'noise=3,speed=0.05 mm/s'); with no name, the whole grid "
        "(default: the default condition alone)",
    )
    parser.add_argument(
        "--free-air",
        type=float,
        default=600.0,
        metavar="S",
        help="detectors: seconds of moves through free air per condition, on which "
        "every contact event is a false alarm (default 600)",
    )
    parser.add_argument(
        "--cache",
        metavar="DIR",
        default=None,
        help="detectors: keep the runs' traces here; fuzz: keep the inputs that fail here",
    )
    parser.add_argument(
        "--tune-page-hinkley",
        action="store_true",
        help="detectors: choose the Page-Hinkley baseline's settings on the tuning seeds "
        "of the default condition and print them",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="detectors, fuzz: worker processes (default: cores)",
    )
    parser.add_argument(
        "--macro",
        action="append",
        default=None,
        metavar="NAME",
        help="profiles: run the experiment with this macro as its run instead of its own "
        "(repeat for several: each over the same seeds on every profile)",
    )
    parser.add_argument(
        "--experiment",
        default="zesch_straight_push",
        metavar="NAME|FILE",
        help="profiles: the experiment run on each profile (default zesch_straight_push)",
    )
    parser.add_argument(
        "--profile",
        action="append",
        default=None,
        metavar="NAME",
        help="profiles, stream: run on this built-in profile only (repeat for several; "
        "default all)",
    )
    parser.add_argument(
        "--load",
        type=int,
        default=0,
        metavar="N",
        help="profiles: keep N busy processes (a core each) running meanwhile (default 0)",
    )
    parser.add_argument(
        "--json", action="store_true", help="end with one JSON object on the last line"
    )
    parser.add_argument(
        "--runs",
        type=int,
        default=None,
        help="sim: timed runs, median reported (default 5); interrupt: signalled runs "
        "(default 50); diskfull: runs on a disk that fills (default 10)",
    )
    parser.add_argument(
        "--n",
        type=int,
        default=1000,
        help="fuzz: mutated inputs to try (default 1000); rig: commands timed per link "
        "(give e.g. 500)",
    )
    parser.add_argument(
        "--moves", type=int, default=10, help="rig: guarded moves into the part per link"
    )
    parser.add_argument(
        "--seconds",
        type=float,
        default=60.0,
        help="rig: seconds of telemetry counted for lost frames per link (default 60)",
    )
    parser.add_argument(
        "--duration", type=float, default=10.0, metavar="S", help="virtual seconds per run"
    )


def _bench(args: argparse.Namespace) -> int:
    """Measure performance figures; see micropush.bench."""
    if args.seeds is not None and args.seeds < 1:
        raise ConfigError(Issue("command line", 0, 0, "--seeds", "expected at least 1 seed"))
    if args.first_seed is not None and args.first_seed < 0:
        raise ConfigError(Issue("command line", 0, 0, "--first-seed", "expected a seed >= 0"))
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(Issue("command line", 0, 0, "--jobs", "expected at least 1"))
    if args.what == "stops":
        from micropush.bench.stops import bench_stops, format_stops, public

        stops = bench_stops(seeds=args.seeds or 20, first_seed=args.first_seed or 0)
        print(format_stops(stops))
        if args.json:
            print(json.dumps(_finite(public(stops)), allow_nan=False))
        return EXIT_OK
    if args.what == "detectors":
        return _bench_detectors(args)
    if args.what == "stream":
        return _bench_stream(args)
    if args.what in ("rig", "profiles"):
        return _bench_rig(args)
    if args.runs is not None and args.runs < 1:
        raise ConfigError(Issue("command line", 0, 0, "--runs", "expected at least 1 run"))
    if args.what in ("interrupt", "diskfull"):
        return _bench_faults(args)
    if args.what == "fuzz":
        return _bench_fuzz(args)
    from micropush.bench.sim import bench_sim

    args.runs = args.runs or 5
    if args.runs < 1:
        raise ConfigError(Issue("command line", 0, 0, "--runs", "expected at least 1 run"))
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ConfigError(
            Issue("command line", 0, 0, "--duration", "expected a finite number of seconds > 0")
        )
    return _print_figures(bench_sim(runs=args.runs, duration=args.duration), args.json)


def _bench_stream(args: argparse.Namespace) -> int:
    from micropush.bench.rig import PROFILES
    from micropush.bench.stream import bench_stream, format_stream, public

    for name in args.profile or ():
        if name not in PROFILES:
            expected = f"expected one of {', '.join(PROFILES)}, got {name!r}"
            raise ConfigError(Issue("command line", 0, 0, "--profile", expected))
    figures = bench_stream(tuple(args.profile or PROFILES), seed=args.first_seed or 0)
    print(format_stream(figures))
    if args.json:
        print(json.dumps(_finite(public(figures)), allow_nan=False))
    return EXIT_OK


def _bench_rig(args: argparse.Namespace) -> int:
    from micropush.bench.rig import PROFILES, bench_profiles, bench_rig, format_rig

    if args.what == "rig":
        if not (math.isfinite(args.seconds) and args.seconds > 0):
            raise ConfigError(Issue("command line", 0, 0, "--seconds", "expected seconds > 0"))
        figures = bench_rig(n=args.n, moves=args.moves, seconds=args.seconds)
        print(format_rig(figures))
    else:
        runs = args.runs or 10
        if runs < 1:
            raise ConfigError(Issue("command line", 0, 0, "--runs", "expected at least 1 run"))
        if args.load < 0:
            raise ConfigError(Issue("command line", 0, 0, "--load", "expected 0 or more"))
        for name in args.profile or ():
            if name not in PROFILES:
                expected = f"expected one of {', '.join(PROFILES)}, got {name!r}"
                raise ConfigError(Issue("command line", 0, 0, "--profile", expected))
        figures = bench_profiles(
            args.experiment,
            runs=runs,
            first_seed=args.first_seed or 0,
            macros=tuple(args.macro or ()),
            profiles=tuple(args.profile or PROFILES),
            load=args.load,
        )
        busy = f", {args.load} busy processes" if args.load else ""
        for row in figures["rows"]:
            print(
                f"{figures['experiment']} with {row['macro']} on {row['profile']}: "
                f"{row['succeeded']} of {row['runs']} succeeded, {row['aborted']} aborted "
                f"(seeds {figures['seeds'][0]}-{figures['seeds'][1]}{busy})"
            )
            for seed, why in row["reasons"].items():
                print(f"  seed {seed}: {why}")
    if args.json:
        print(json.dumps(_finite(figures), allow_nan=False))
    return EXIT_OK


def _bench_faults(args: argparse.Namespace) -> int:
    from micropush.bench.faults import bench_disk_full, bench_interrupt

    def show(trial: dict[str, object]) -> None:
        verdict = "ok  " if trial["passed"] else "FAIL"
        rest = {k: v for k, v in trial.items() if k != "passed"}
        print(f"{verdict} {json.dumps(_finite(rest))}", flush=True)

    first = args.first_seed or 0
    if args.what == "interrupt":
        figures = bench_interrupt(runs=args.runs or 50, seed=first, on_trial=show)
    else:
        figures = bench_disk_full(runs=args.runs or 10, seed=first, on_trial=show)
    failures = figures.pop("failures")
    _print_figures(figures, False)
    if args.json:
        print(json.dumps(_finite({**figures, "failures": failures}), allow_nan=False))
    return EXIT_OK


def _bench_fuzz(args: argparse.Namespace) -> int:
    from pathlib import Path

    from micropush.bench.fuzz import Verdict, bench_fuzz

    if args.n < 1:
        raise ConfigError(Issue("command line", 0, 0, "--n", "expected at least 1 input"))
    keep = Path(args.cache) if args.cache else None

    def failed(source: Path, data: bytes, verdict: Verdict) -> None:
        lines = verdict.output.strip().splitlines()
        last = [ln for ln in lines if "internal error" in ln or "Traceback" in ln] or lines[-1:]
        last = last or [""]
        print(f"FAIL {source.name}: exit {verdict.status}, {verdict.seconds:.2f} s: {last[0]}")
        if keep is not None:
            keep.mkdir(parents=True, exist_ok=True)
            (keep / f"{len(list(keep.iterdir())):05d}-{source.name}").write_bytes(data)

    jobs = args.jobs or os.cpu_count() or 1
    figures = bench_fuzz(
        f"{main.__module__}:{main.__name__}",
        n=args.n,
        seed=args.first_seed or 0,
        on_failure=failed,
        jobs=jobs,
    )
    return _print_figures(figures, args.json)


def _bench_detectors(args: argparse.Namespace) -> int:
    from pathlib import Path

    from micropush.bench.detectors import SCORING_SEED, bench_detectors, format_report
    from micropush.bench.traces import CONDITIONS, condition

    if not (math.isfinite(args.free_air) and args.free_air >= 0):
        raise ConfigError(Issue("command line", 0, 0, "--free-air", "expected seconds >= 0"))
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(Issue("command line", 0, 0, "--jobs", "expected at least 1"))
    jobs = args.jobs or os.cpu_count() or 1
    cache = Path(args.cache) if args.cache else None
    if args.tune_page_hinkley:
        from micropush.bench.detectors import TUNING_SEEDS, tune_page_hinkley
        from micropush.bench.traces import traces_for
        from micropush.loader import resolve_profile

        first, last = TUNING_SEEDS[0]
        traces = traces_for(
            resolve_profile(DEFAULT_PROFILE),
            CONDITIONS["default"],
            range(first, last + 1),
            free_air_s=60.0,
            cache=cache,
            jobs=jobs,
        )
        chosen_ph = tune_page_hinkley(traces)
        for event, setting in chosen_ph.items():
            print(
                f"{event}: mode {setting[0]}, delta {setting[1]:g} uN, "
                f"threshold {setting[2]:g} uN, alpha {setting[3]:g}"
            )
        if args.json:
            print(json.dumps({"page_hinkley": chosen_ph}))
        return EXIT_OK
    if args.conditions is None:
        chosen = [CONDITIONS["default"]]
    elif not args.conditions:
        chosen = list(CONDITIONS.values())
    else:
        names = [n for text in args.conditions for n in _split_conditions(text)]
        if not names:
            raise ConfigError(
                Issue("command line", 0, 0, "--conditions", "expected at least one condition")
            )
        chosen = [condition(n) for n in names]
    report = bench_detectors(
        chosen,
        seeds=args.seeds or 50,
        first_seed=SCORING_SEED if args.first_seed is None else args.first_seed,
        free_air_s=args.free_air,
        cache=cache,
        jobs=jobs,
    )
    print(format_report(report))
    if args.json:
        print(json.dumps(_finite(report), allow_nan=False))
    return EXIT_OK


def _split_conditions(text: str) -> list[str]:
    """Names separated by spaces or semicolons; a written-out condition keeps its commas."""
    return (
        [part.strip() for part in text.replace(";", " ").split(" ") if part.strip()]
        if ("=" not in text)
        else [part.strip() for part in text.split(";") if part.strip()]
    )


def _print_figures(figures: dict[str, object], as_json: bool) -> int:
    """One ``key: value`` line per figure; with ``as_json`` a last line of strict JSON."""
    for key, value in figures.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    if as_json:
        print(json.dumps(_finite(figures), allow_nan=False))
    return EXIT_OK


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
        return parse_quantity(text, dimension)  # type: ignore[arg-type]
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
        print(json.dumps(_finite({"events": rows}), allow_nan=False))
    return EXIT_OK


# ---------------------------------------------------------------- reproduce


def _reproduce_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=["forces", "zesch"], help="which paper result")
    parser.add_argument("--seeds", type=int, default=10, help="forces: number of seeded pushes")
    parser.add_argument("--runs", type=int, default=50, help="zesch: seeded runs per figure")
    parser.add_argument(
        "--jobs", type=int, default=1, help="zesch: processes to share the runs among"
    )
    parser.add_argument(
        "--plots",
        metavar="DIR",
        default=None,
        help="zesch: write PNG plots like the paper's Fig. 5, 7, 8 and 9 into DIR",
    )
    parser.add_argument(
        "--only",
        metavar="FIGURES",
        default=None,
        help="zesch: only these figures, comma-separated (orient, central, straight, align, "
        "parts); each comes out as the whole reproduction gives it",
    )
    parser.add_argument(
        "--conditions",
        nargs="*",
        default=None,
        metavar="COND",
        help="zesch: instead of the paper's figures, micropush's straight push and "
        "alignment at these operating conditions of the detector benches (all of the grid "
        "if none is named)",
    )
    parser.add_argument(
        "--json", action="store_true", help="end with one JSON object on the last line"
    )


def _reproduce(args: argparse.Namespace) -> int:
    """Reproduce a paper result on the simulated profile and print its figures."""
    if args.what == "zesch":
        return _reproduce_zesch(args)
    from micropush.bench.pushes import reproduce_forces

    if args.seeds < 1:
        raise ConfigError(Issue("command line", 0, 0, "--seeds", "expected at least 1 seed"))
    return _print_figures(reproduce_forces(seeds=args.seeds), args.json)


def _reproduce_zesch(args: argparse.Namespace) -> int:
    from micropush.bench.zesch import FIGURES, reproduce_zesch, zesch_rows

    if args.runs < 2:
        raise ConfigError(Issue("command line", 0, 0, "--runs", "expected at least 2 runs"))
    if args.jobs < 1:
        raise ConfigError(Issue("command line", 0, 0, "--jobs", "expected at least 1 job"))
    if args.conditions is not None:
        return _reproduce_conditions(args)
    only = None
    if args.only is not None:
        only = [name.strip() for name in args.only.split(",") if name.strip()]
        unknown = [name for name in only if name not in FIGURES]
        if unknown or not only:
            raise ConfigError(
                Issue(
                    "command line",
                    0,
                    0,
                    "--only",
                    f"unknown figure {', '.join(unknown) or '(none)'}; expected some of: "
                    f"{', '.join(FIGURES)}",
                )
            )
    rep = reproduce_zesch(
        runs=args.runs,
        progress=lambda s: print(f"running: {s}", file=sys.stderr),
        jobs=args.jobs,
        traces=min(5, args.runs) if args.plots else 0,
        only=only,
    )
    r = rep.figures
    rows = zesch_rows(r)
    width = max(len(row[0]) for row in rows)
    print(f"{'figure':<{width}}  {'paper':>22}  {'paper algorithm':>16}  {'micropush':>16}")
    for name, paper, alg, own in rows:
        print(f"{name:<{width}}  {paper:>22}  {alg:>16}  {own:>16}")
    print(f"runs over the force limit, of all the above: {r['runs_over_force_limit']}")
    for group, n in r["runs_over_force_limit_by_group"].items():
        print(f"  {group}: {n}")
    if args.plots:
        from micropush.report.zesch import plot_zesch

        for path in plot_zesch(rep, args.plots):
            print(f"wrote {path}")
    if args.json:
        print(json.dumps(_finite(r)))
    return EXIT_OK


def _reproduce_conditions(args: argparse.Namespace) -> int:
    from micropush.bench.traces import CONDITIONS, condition
    from micropush.bench.zesch import reproduce_conditions

    names = [n for text in args.conditions for n in _split_conditions(text)]
    chosen = [condition(n) for n in names] if names else list(CONDITIONS.values())
    r = reproduce_conditions(
        chosen,
        runs=args.runs,
        progress=lambda s: print(f"running: {s}", file=sys.stderr),
        jobs=args.jobs,
    )
    width = max(len(name) for name in r)
    print(
        f"{'condition':<{width}}  {'straight push':>13}  {'p95 um, deg':>12}  {'align':>7}  "
        f"{'spread um, deg':>15}  {'R moved um':>10}  {'over limit':>10}"
    )
    for name, row in r.items():
        s, a = row["straight_push"], row["align"]
        print(
            f"{name:<{width}}  {s['success_rate']:>13.0%}  "
            f"{s['error_um_p95']:>5.1f}, {s['error_deg_p95']:>4.2f}  "
            f"{a['succeeded']:>3}/{a['runs']:<3}  "
            f"{a['spread_um']:>7.3f}, {a['spread_deg']:>6.4f}  "
            f"{a['reference_displacement_um_max']:>10.2f}  {row['runs_over_force_limit']:>10}"
        )
    if args.json:
        print(json.dumps(_finite(r)))
    return EXIT_OK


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


def _finite(value: object) -> object:
    """The value with NaN and infinities as None, so JSON output stays strict."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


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
    "bench": (_bench_arguments, _bench),
    "detect": (_detect_arguments, _detect),
    "graph": (_graph_arguments, _graph),
    "reproduce": (_reproduce_arguments, _reproduce),
    "plot": (_plot_arguments, _plot),
    "profiles": (_profiles_arguments, _profiles),
    "check-profile": (_check_profile_arguments, _check_profile),
    "emulate": (_emulate_arguments, _emulate),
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

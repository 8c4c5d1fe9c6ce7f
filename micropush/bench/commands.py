"""``micropush bench`` and ``micropush reproduce``: one sub-command per benchmark.

Each benchmark takes only the options it uses (an option another benchmark takes is
refused, exit 2); options several of them share are added by one function each, with
the benchmark's own default and help; the parser checks ranges (a count at least 1, a
seed at least 0, a finite time), so a value out of range is one line and exit 2. The
tables each benchmark prints are formatted beside it, in its own module.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from micropush.errors import ConfigError, Issue

__all__ = [
    "add_bench_arguments",
    "add_reproduce_arguments",
    "bench",
    "finite",
    "print_figures",
    "reproduce",
]

Handler = Callable[[argparse.Namespace], int]

EXIT_OK = 0


# ---------------------------------------------------------------- range-checked values


def count(least: int, what: str, plural: str | None = None) -> Callable[[str], int]:
    """A parser type: a whole number at least ``least`` (``what`` names the unit, and
    ``plural`` its plural when it is not ``what`` + s)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < least:
            unit = what if least == 1 else (plural or f"{what}s")
            raise argparse.ArgumentTypeError(f"expected at least {least} {unit}")
        return value

    return parse


def seed(text: str) -> int:
    """A parser type: a seed, a whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError("expected a seed >= 0")
    return value


def seconds(*, positive: bool) -> Callable[[str], float]:
    """A parser type: a finite number of seconds, > 0 (``positive``) or >= 0."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or value < 0 or (positive and value == 0):
            raise argparse.ArgumentTypeError(
                f"expected a finite number of seconds {'> 0' if positive else '>= 0'}"
            )
        return value

    return parse


# ---------------------------------------------------------------- shared options


def _json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", action="store_true", help="end with one JSON object on the last line"
    )


def _first_seed(parser: argparse.ArgumentParser, default: int, what: str) -> None:
    parser.add_argument(
        "--first-seed", type=seed, default=default, metavar="N", help=f"{what} (default {default})"
    )


def _jobs(parser: argparse.ArgumentParser, default: int | None, what: str) -> None:
    shown = "the machine's cores" if default is None else str(default)
    parser.add_argument(
        "--jobs", type=count(1, "job"), default=default, help=f"{what} (default {shown})"
    )


def _profiles(parser: argparse.ArgumentParser) -> None:
    from micropush.bench.rig import PROFILES

    parser.add_argument(
        "--profile",
        action="append",
        choices=PROFILES,
        default=None,
        metavar="NAME",
        help="run on this built-in profile only (repeat for several; default all: "
        f"{', '.join(PROFILES)})",
    )


def _runs(parser: argparse.ArgumentParser, default: int, what: str, least: int = 1) -> None:
    parser.add_argument(
        "--runs", type=count(least, "run"), default=default, help=f"{what} (default {default})"
    )


# ---------------------------------------------------------------- output


def finite(value: object) -> object:
    """``value`` with every non-finite float as None, for strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value


def print_figures(figures: Mapping[str, object], as_json: bool) -> int:
    """One ``key: value`` line per figure; with ``as_json`` a last line of strict JSON."""
    for key, value in figures.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    if as_json:
        print(json.dumps(finite(figures), allow_nan=False))
    return EXIT_OK


def _last_json(figures: object, as_json: bool) -> None:
    if as_json:
        print(json.dumps(finite(figures), allow_nan=False))


# ---------------------------------------------------------------- bench


def _sim_arguments(p: argparse.ArgumentParser) -> None:
    _runs(p, 5, "timed runs, the median reported")
    p.add_argument(
        "--duration",
        type=seconds(positive=True),
        default=10.0,
        metavar="S",
        help="virtual seconds per run (default 10)",
    )
    _json(p)


def _sim(args: argparse.Namespace) -> int:
    """How much faster than real time the simulator runs."""
    from micropush.bench.sim import bench_sim

    return print_figures(bench_sim(runs=args.runs, duration=args.duration), args.json)


def _detectors_arguments(p: argparse.ArgumentParser) -> None:
    from micropush.bench.detectors import SCORING_SEED

    p.add_argument(
        "--conditions",
        nargs="*",
        metavar="COND",
        default=None,
        help="score over these operating conditions (names of the grid, or factor=value,... "
        "such as 'noise=3,speed=0.05 mm/s'); with no name, the whole grid (default: the "
        "default condition alone)",
    )
    p.add_argument(
        "--seeds",
        type=count(1, "seed"),
        default=50,
        help="free and obstacle runs per condition (default 50)",
    )
    _first_seed(
        p,
        SCORING_SEED,
        "first seed of the runs, past the tuning seeds 0-19, 1000-1039 and 2000-2039",
    )
    p.add_argument(
        "--free-air",
        type=seconds(positive=False),
        default=600.0,
        metavar="S",
        help="seconds of moves through free air per condition, on which every contact "
        "event is a false alarm (default 600)",
    )
    p.add_argument("--cache", metavar="DIR", default=None, help="keep the runs' traces here")
    p.add_argument(
        "--tune-page-hinkley",
        action="store_true",
        help="choose the Page-Hinkley baseline's settings on the tuning seeds of the "
        "default condition and print them",
    )
    _jobs(p, None, "worker processes")
    _json(p)


def _split_conditions(text: str) -> list[str]:
    """Names separated by spaces or semicolons; a written-out condition keeps its commas."""
    return (
        [part.strip() for part in text.replace(";", " ").split(" ") if part.strip()]
        if ("=" not in text)
        else [part.strip() for part in text.split(";") if part.strip()]
    )


def _detectors(args: argparse.Namespace) -> int:
    """Every event detector on labelled runs, over a grid of operating conditions."""
    from micropush.bench.detectors import bench_detectors, format_report
    from micropush.bench.traces import CONDITIONS, condition

    jobs = args.jobs or os.cpu_count() or 1
    cache = Path(args.cache) if args.cache else None
    if args.tune_page_hinkley:
        from micropush.bench.detectors import (
            TUNING_SEEDS,
            format_page_hinkley,
            tune_page_hinkley,
        )
        from micropush.bench.traces import traces_for
        from micropush.loader import resolve_profile
        from micropush.resources import DEFAULT_PROFILE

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
        print(format_page_hinkley(chosen_ph))
        _last_json({"page_hinkley": chosen_ph}, args.json)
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
        seeds=args.seeds,
        first_seed=args.first_seed,
        free_air_s=args.free_air,
        cache=cache,
        jobs=jobs,
    )
    print(format_report(report))
    _last_json(report, args.json)
    return EXIT_OK


def _stops_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--seeds", type=count(1, "seed"), default=20, help="runs per guard site (default 20)"
    )
    _first_seed(p, 0, "first seed of the runs")
    _json(p)


def _stops(args: argparse.Namespace) -> int:
    """How soon a guarded push stops after meeting an obstacle, guards on the device and
    on the host."""
    from micropush.bench.stops import bench_stops, format_stops, public

    stops = bench_stops(seeds=args.seeds, first_seed=args.first_seed)
    print(format_stops(stops))
    _last_json(public(stops), args.json)
    return EXIT_OK


def _faults_arguments(default_runs: int, what: str) -> Callable[[argparse.ArgumentParser], None]:
    def add(p: argparse.ArgumentParser) -> None:
        _runs(p, default_runs, what)
        _first_seed(p, 0, "the seed of the random draws")
        _json(p)

    return add


def _faults(args: argparse.Namespace) -> int:
    from micropush.bench.faults import bench_disk_full, bench_interrupt, format_trial

    def show(trial: dict[str, object]) -> None:
        print(format_trial(trial), flush=True)

    run = bench_interrupt if args.what == "interrupt" else bench_disk_full
    figures = run(runs=args.runs, seed=args.first_seed, on_trial=show)
    failures = figures.pop("failures")
    print_figures(figures, False)
    _last_json({**figures, "failures": failures}, args.json)
    return EXIT_OK


def _interrupt(args: argparse.Namespace) -> int:
    """SIGINT/SIGTERM at random instants of wall-paced runs: every record complete,
    every run aborted, motion stopped?"""
    return _faults(args)


def _diskfull(args: argparse.Namespace) -> int:
    """The run's disk fills at random points of its record: no crash, a clear reason?"""
    return _faults(args)


def _fuzz_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--n", type=count(1, "input"), default=1000, help="mutated inputs to try (default 1000)"
    )
    _first_seed(p, 0, "the seed of the mutations")
    p.add_argument("--cache", metavar="DIR", default=None, help="keep the inputs that fail here")
    _jobs(p, None, "worker processes")
    _json(p)


def _fuzz(args: argparse.Namespace) -> int:
    """Mutated copies of every shipped YAML file through validate: never a traceback or
    exit 3, each decided in time."""
    from micropush.bench.fuzz import Verdict, bench_fuzz, format_failure

    keep = Path(args.cache) if args.cache else None

    def failed(source: Path, data: bytes, verdict: Verdict) -> None:
        print(format_failure(source.name, verdict))
        if keep is not None:
            keep.mkdir(parents=True, exist_ok=True)
            (keep / f"{len(list(keep.iterdir())):05d}-{source.name}").write_bytes(data)

    figures = bench_fuzz(
        "micropush.cli:main",
        n=args.n,
        seed=args.first_seed,
        on_failure=failed,
        jobs=args.jobs or os.cpu_count() or 1,
    )
    return print_figures(figures, args.json)


def _rig_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--n", type=count(1, "command"), default=500, help="commands timed per link (default 500)"
    )
    p.add_argument(
        "--moves",
        type=count(1, "move"),
        default=10,
        help="guarded moves into the part per link (default 10)",
    )
    p.add_argument(
        "--seconds",
        type=seconds(positive=True),
        default=60.0,
        help="seconds of telemetry counted for lost frames per link (default 60)",
    )
    _json(p)


def _rig(args: argparse.Namespace) -> int:
    """The realtime target's link, over a virtual bus and over loopback TCP: command,
    answer and event latencies, event to stop, telemetry lost."""
    from micropush.bench.rig import bench_rig, format_rig

    figures = bench_rig(n=args.n, moves=args.moves, seconds=args.seconds)
    print(format_rig(figures))
    _last_json(figures, args.json)
    return EXIT_OK


def _profiles_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--experiment",
        default="zesch_straight_push",
        metavar="NAME|FILE",
        help="the experiment run on each profile (default zesch_straight_push)",
    )
    _profiles(p)
    _runs(p, 10, "seeded runs per profile")
    _first_seed(p, 0, "first seed of the runs")
    p.add_argument(
        "--macro",
        action="append",
        default=None,
        metavar="NAME",
        help="run the experiment with this macro as its run instead of its own (repeat for "
        "several: each over the same seeds on every profile)",
    )
    p.add_argument(
        "--load",
        type=count(0, "busy process", "busy processes"),
        default=0,
        metavar="N",
        help="keep N busy processes (a core each) running meanwhile (default 0)",
    )
    _json(p)


def _profiles_bench(args: argparse.Namespace) -> int:
    """An experiment on each built-in profile over the same seeds: successes, aborted
    runs, and why each other run ended as it did."""
    from micropush.bench.rig import PROFILES, bench_profiles, format_profiles

    figures = bench_profiles(
        args.experiment,
        runs=args.runs,
        first_seed=args.first_seed,
        macros=tuple(args.macro or ()),
        profiles=tuple(args.profile or PROFILES),
        load=args.load,
    )
    print(format_profiles(figures))
    _last_json(figures, args.json)
    return EXIT_OK


def _stream_arguments(p: argparse.ArgumentParser) -> None:
    _profiles(p)
    _first_seed(p, 0, "the run's seed")
    _json(p)


def _stream(args: argparse.Namespace) -> int:
    """A streamed move whose direction changes every 33 ms for 2 s on each built-in
    profile: how soon the stage follows, stops between changes, false events."""
    from micropush.bench.rig import PROFILES
    from micropush.bench.stream import bench_stream, format_stream, public

    figures = bench_stream(tuple(args.profile or PROFILES), seed=args.first_seed)
    print(format_stream(figures))
    _last_json(public(figures), args.json)
    return EXIT_OK


#: ``micropush bench`` sub-commands: name -> (add its options, run it).
BENCHMARKS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Handler]] = {
    "sim": (_sim_arguments, _sim),
    "detectors": (_detectors_arguments, _detectors),
    "stops": (_stops_arguments, _stops),
    "interrupt": (_faults_arguments(50, "signalled runs"), _interrupt),
    "diskfull": (_faults_arguments(10, "runs on a disk that fills"), _diskfull),
    "fuzz": (_fuzz_arguments, _fuzz),
    "rig": (_rig_arguments, _rig),
    "profiles": (_profiles_arguments, _profiles_bench),
    "stream": (_stream_arguments, _stream),
}


def _sub_commands(
    parser: argparse.ArgumentParser,
    table: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Handler]],
    metavar: str,
) -> None:
    sub = parser.add_subparsers(dest="what", metavar=metavar, required=True)
    for name, (add, handler) in table.items():
        doc = " ".join((handler.__doc__ or "").split())
        p = sub.add_parser(name, help=doc, description=doc)
        add(p)
        p.set_defaults(run=handler)


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``bench`` sub-commands, each with its own options."""
    _sub_commands(parser, BENCHMARKS, "BENCHMARK")


def bench(args: argparse.Namespace) -> int:
    """Measure performance figures; see micropush.bench."""
    handler: Handler = args.run
    return handler(args)


# ---------------------------------------------------------------- reproduce


def _forces_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=count(1, "seed"), default=10, help="seeded pushes (default 10)")
    _json(p)


def _forces(args: argparse.Namespace) -> int:
    """The force statistics of the pushing paper, on the simulator."""
    from micropush.bench.pushes import reproduce_forces

    return print_figures(reproduce_forces(seeds=args.seeds), args.json)


def _zesch_arguments(p: argparse.ArgumentParser) -> None:
    _runs(p, 50, "seeded runs per figure", least=2)
    _jobs(p, 1, "processes to share the runs among")
    p.add_argument(
        "--plots",
        metavar="DIR",
        default=None,
        help="write PNG plots like the paper's Fig. 5, 7, 8 and 9 into DIR",
    )
    p.add_argument(
        "--only",
        metavar="FIGURES",
        default=None,
        help="only these figures, comma-separated (orient, central, straight, align, "
        "parts); each comes out as the whole reproduction gives it",
    )
    p.add_argument(
        "--conditions",
        nargs="*",
        default=None,
        metavar="COND",
        help="instead of the paper's figures, micropush's straight push and alignment at "
        "these operating conditions of the detector benches (all of the grid if none is "
        "named)",
    )
    _json(p)


def _zesch(args: argparse.Namespace) -> int:
    """The pushing paper's macro results over seeds: the paper's figure, its algorithm
    and micropush's macro side by side."""
    from micropush.bench.zesch import FIGURES, format_zesch, reproduce_zesch

    def progress(s: str) -> None:
        print(f"running: {s}", file=sys.stderr)

    if args.conditions is not None:
        return _zesch_conditions(args, progress)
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
        progress=progress,
        jobs=args.jobs,
        traces=min(5, args.runs) if args.plots else 0,
        only=only,
    )
    print(format_zesch(rep.figures))
    if args.plots:
        from micropush.report.zesch import plot_zesch

        for path in plot_zesch(rep, args.plots):
            print(f"wrote {path}")
    if args.json:
        print(json.dumps(finite(rep.figures)))
    return EXIT_OK


def _zesch_conditions(args: argparse.Namespace, progress: Callable[[str], None]) -> int:
    from micropush.bench.traces import CONDITIONS, condition
    from micropush.bench.zesch import format_conditions, reproduce_conditions

    names = [n for text in args.conditions for n in _split_conditions(text)]
    chosen = [condition(n) for n in names] if names else list(CONDITIONS.values())
    r: dict[str, Any] = reproduce_conditions(
        chosen, runs=args.runs, progress=progress, jobs=args.jobs
    )
    print(format_conditions(r))
    if args.json:
        print(json.dumps(finite(r)))
    return EXIT_OK


#: ``micropush reproduce`` sub-commands.
REPRODUCTIONS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Handler]] = {
    "forces": (_forces_arguments, _forces),
    "zesch": (_zesch_arguments, _zesch),
}


def add_reproduce_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``reproduce`` sub-commands, each with its own options."""
    _sub_commands(parser, REPRODUCTIONS, "RESULT")


def reproduce(args: argparse.Namespace) -> int:
    """Reproduce a paper result on the simulated profile and print its figures."""
    handler: Handler = args.run
    return handler(args)

"""``micropush bench stops``: how soon a guarded push stops after meeting an obstacle.

``experiments/push_until_obstacle.yaml`` runs through the runtime over seeds, once with
the guards on the device (the rig's fast loop stops the stage ``guard.latency`` after
the event) and once on the host (the host finds the event at the end of the block it
read, and its stop reaches the stage ``guard.link_latency`` later), at the profile's
block size. Each run's record gives, against the simulator's truth:

* the event-to-stop latency: from the obstacle event's sample to the sample on which the
  stage's motion ended (``stop_sample`` of the event), ms;
* the overtravel: how far the stage's carriage went on after the block truly met the
  reference part, µm;
* the reference part's largest displacement from where it started, µm;
* the largest measured force (tared), µN, and whether it passed the force limit.
"""

from __future__ import annotations

import math
import statistics
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from micropush.record import read_events, read_summary, read_truth

__all__ = ["SITES", "bench_stops", "format_stops", "one_run", "public"]

SITES = ("device", "host")


def _setup() -> tuple[Any, Any]:
    from micropush.loader import load_run
    from micropush.resources import builtin_file

    path = builtin_file("experiments", "push_until_obstacle")
    assert path is not None
    return load_run(path)


def one_run(experiment: Any, profile: Any, seed: int, run_dir: Path) -> dict[str, Any]:
    """One push into the reference part; its figures (see the module docstring)."""
    from micropush.loader import resolve_macro
    from micropush.runtime.session import run_experiment

    run_experiment(experiment, profile, resolve_macro, seed=seed, out_dir=run_dir)
    summary = read_summary(run_dir)
    truth = read_truth(run_dir)
    fs = float(profile.sample_rate)
    obstacle = next((e for e in read_events(run_dir) if e["type"] == "obstacle"), None)
    met = np.flatnonzero(truth["obstacle"] > 0)
    overtravel = math.nan
    if len(met):
        y = truth["stage_actual"][:, 1]
        overtravel = float(np.max(y[met[0] :]) - y[met[0]]) * 1e6
    ref = truth.get("pose_reference")
    shift = float(np.max(np.hypot(*(ref[:, :2] - ref[0, :2]).T))) * 1e6 if ref is not None else 0.0
    latency = math.nan
    if obstacle is not None and obstacle.get("stop_sample") is not None:
        latency = (obstacle["stop_sample"] - obstacle["sample"]) / fs * 1e3
    return {
        "seed": seed,
        "status": summary.status,
        "detected": obstacle is not None,
        "stop_latency_ms": latency,
        "overtravel_um": overtravel,
        "reference_displacement_um": shift,
        "max_force_uN": summary.max_force_uN,
        "over_force_limit": summary.max_force_uN >= summary.force_limit_uN
        or "force_limit" in summary.events,
        "force_limit_uN": summary.force_limit_uN,
    }


def _p95(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.percentile(finite, 95)) if finite else math.nan


def _median(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(statistics.median(finite)) if finite else math.nan


def _summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    latency = [r["stop_latency_ms"] for r in runs]
    over = [r["overtravel_um"] for r in runs]
    return {
        "runs": len(runs),
        "stop_latency_ms_p95": _p95(latency),
        "overtravel_um_p95": _p95(over),
        "reference_displacement_um_max": max(r["reference_displacement_um"] for r in runs),
        "max_force_uN": max(r["max_force_uN"] for r in runs),
        "over_force_limit": sum(1 for r in runs if r["over_force_limit"]),
        # for the table; the JSON contract holds the keys above
        "_latency_median": _median(latency),
        "_overtravel_median": _median(over),
        "_missed": sum(1 for r in runs if not r["detected"]),
        "_limit": runs[0]["force_limit_uN"] if runs else math.nan,
    }


def bench_stops(seeds: int = 20, first_seed: int = 0) -> dict[str, dict[str, Any]]:
    """Run both guard sites over ``seeds`` seeds; the figures per site."""
    experiment, profile = _setup()
    out: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for site in SITES:
            guarded = profile.model_copy(
                update={"guard": profile.guard.model_copy(update={"site": site})}
            )
            runs = [
                one_run(experiment, guarded, seed, Path(tmp) / f"{site}-{seed}")
                for seed in range(first_seed, first_seed + seeds)
            ]
            out[site] = _summarise(runs)
    out["device"]["_block_ms"] = out["host"]["_block_ms"] = profile.block * 1e3
    out["device"]["_latency_setting_ms"] = profile.guard.latency * 1e3
    out["host"]["_latency_setting_ms"] = profile.guard.link_latency * 1e3
    return out


def public(report: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The report without the table-only keys: ``{"device": R, "host": R}``."""
    return {
        site: {k: v for k, v in r.items() if not k.startswith("_")} for site, r in report.items()
    }


def format_stops(report: dict[str, dict[str, Any]]) -> str:
    """The figures as a plain table, one line per guard site."""
    lines = [
        f"push_until_obstacle, {report['device']['runs']} seeds per site, "
        f"blocks of {report['device']['_block_ms']:g} ms; force limit "
        f"{report['device']['_limit']:g} uN",
        f"{'guard':<8} {'latency med/p95 ms':>19} {'overtravel med/p95 um':>22} "
        f"{'reference moved um':>19} {'max force uN':>13} {'over limit':>10} {'missed':>7}",
    ]
    for site, r in report.items():
        lines.append(
            f"{site:<8} {r['_latency_median']:>8.2f} / {r['stop_latency_ms_p95']:<8.2f} "
            f"{r['_overtravel_median']:>10.2f} / {r['overtravel_um_p95']:<9.2f} "
            f"{r['reference_displacement_um_max']:>19.3f} {r['max_force_uN']:>13.2f} "
            f"{r['over_force_limit']:>10d} {r['_missed']:>7d}"
        )
    lines.append(
        "latency: obstacle event to the end of the stage's motion; overtravel: the carriage "
        "after the true contact with the reference"
    )
    return "\n".join(lines)

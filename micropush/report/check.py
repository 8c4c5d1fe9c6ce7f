"""Check a run directory for completeness and consistency, as a reader would find it.

:func:`record_problems` lists what is wrong with a finished run's record: a missing file,
a summary that does not validate, a JSON line cut short, channels of different lengths
or a count in ``/committed`` that is not theirs, a temporary file left behind, a move
that began and never ended. An empty list is a complete, consistent record.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
from pydantic import ValidationError

from micropush.record import (
    EVENTS_FILE,
    EXPERIMENT_FILE,
    PROFILE_FILE,
    SIGNALS_FILE,
    SUMMARY_FILE,
    TRANSITIONS_FILE,
    Summary,
    open_signals,
)

__all__ = ["record_problems"]

_FILES = (EXPERIMENT_FILE, PROFILE_FILE, SIGNALS_FILE, EVENTS_FILE, TRANSITIONS_FILE, SUMMARY_FILE)


def record_problems(run_dir: Path | str) -> list[str]:
    """What is incomplete or inconsistent in the record of a run that has ended."""
    run_dir = Path(run_dir)
    problems = [f"no {name}" for name in _FILES if not (run_dir / name).is_file()]
    problems += [f"temporary file {p.name} left" for p in sorted(run_dir.glob(".*.tmp"))]
    summary = None
    if (run_dir / SUMMARY_FILE).is_file():
        try:
            summary = Summary.model_validate_json((run_dir / SUMMARY_FILE).read_bytes())
        except ValidationError as exc:
            problems.append(f"{SUMMARY_FILE} does not validate: {exc.errors()[0]['msg']}")
    events: list[dict[str, object]] = []
    for name in (EVENTS_FILE, TRANSITIONS_FILE):
        path = run_dir / name
        if not path.is_file():
            continue
        raw = path.read_bytes()
        if raw and not raw.endswith(b"\n"):
            problems.append(f"{name}: the last line is cut short")
        for i, line in enumerate(raw.splitlines(), 1):
            try:
                record = json.loads(line)
            except ValueError:
                problems.append(f"{name}:{i}: not a JSON line")
                continue
            if name == EVENTS_FILE:
                events.append(record)
    types = [e.get("type") for e in events]
    if types.count("move") != types.count("move_end"):
        problems.append(
            f"{types.count('move')} moves began, {types.count('move_end')} ended: "
            "motion was not seen to stop"
        )
    if (run_dir / SIGNALS_FILE).is_file():
        problems += _signal_problems(run_dir, summary)
    return problems


def _signal_problems(run_dir: Path, summary: Summary | None) -> list[str]:
    out: list[str] = []
    try:
        f = open_signals(run_dir)
    except Exception as exc:
        return [f"{SIGNALS_FILE}: cannot open: {exc}"]
    with f:
        committed = f.get("committed")
        counts = [int(c) for c in committed[()]] if isinstance(committed, h5py.Dataset) else None
        for i, group in enumerate(("samples", "truth")):
            g = f.get(group)
            if not isinstance(g, h5py.Group):
                continue
            lengths = {name: len(ds) for name, ds in g.items() if isinstance(ds, h5py.Dataset)}
            if len(set(lengths.values())) > 1:
                out.append(f"/{group}: channels of different lengths {lengths}")
            n = min(lengths.values(), default=0)
            if counts is not None and counts[i] != n:
                out.append(f"/committed counts {counts[i]} {group} rows, the channels hold {n}")
            if group == "samples" and summary is not None and summary.samples != n:
                out.append(f"the summary counts {summary.samples} samples, the file holds {n}")
    return out

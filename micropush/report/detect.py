"""``micropush detect``: a profile's detectors over a recorded force trace.

A lab re-analyses its data with other settings: the trace goes through the same detector
bank the runtime builds from a profile, with the marks the run recorded (each tare's
offset and noise, each move's force rate and speed), so the events are what those
settings would have reported live.

Two inputs:

* a run's ``signals.h5`` (or its run directory): the force and times it recorded, and
  the marks from the ``events.jsonl`` beside it;
* a CSV file of time and force columns, whose header gives their units
  (``t [s], force [N]``; any time and force unit) unless options give them. It holds no
  marks: the first ``tare`` seconds are taken as a tare (offset: median, noise: MAD),
  and with ``speed`` the rest is one move at that stage speed.

The sample rate is taken from the times. A trace at another rate than the profile's runs
at its own (the detectors' times are in seconds and their levels follow the noise the
tare measures); its force chain cannot show more than half its sample rate, so the
stated bandwidth is capped there. Times that are not evenly spaced are refused.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from micropush.errors import ConfigError, Issue
from micropush.events import SAFETY_EVENTS, Event
from micropush.signals.build import guard_bank
from micropush.signals.replay import Mark, marks_from_records, replay

__all__ = ["RecordedTrace", "detect_trace", "read_csv_trace", "read_run_trace", "read_trace"]

#: Largest spread of the sample intervals, as a fraction of their median, that still
#: counts as one sample rate.
RATE_JITTER = 0.01
_HEADER = re.compile(r"^\s*([^\[\]]*?)\s*\[\s*([^\[\]]+?)\s*\]\s*$")


@dataclass
class RecordedTrace:
    """Times (s) and force (N) of a recording, with the marks a replay applies."""

    source: str
    t: np.ndarray
    force: np.ndarray
    marks: list[Mark] = field(default_factory=list)
    profile_file: Path | None = None

    @property
    def sample_rate_Hz(self) -> float:
        """The sample rate the times give (Hz); refuses uneven spacing."""
        if len(self.t) < 3:
            raise _bad(self.source, "time", f"expected at least 3 samples, got {len(self.t)}")
        dt = np.diff(self.t)
        step = float(np.median(dt))
        if not (step > 0 and math.isfinite(step)):
            raise _bad(self.source, "time", "expected increasing times")
        spread = float(np.max(np.abs(dt - step))) / step
        if spread > RATE_JITTER:
            k = int(np.argmax(np.abs(dt - step)))
            raise _bad(
                self.source,
                "time",
                f"expected evenly spaced samples; the interval after sample {k} is "
                f"{dt[k]:.6g} s against a median of {step:.6g} s",
            )
        return 1.0 / step


def _bad(source: str, field_: str, message: str, line: int = 1, column: int = 1) -> ConfigError:
    return ConfigError(Issue(source, line, column, field_, message))


def read_run_trace(path: Path) -> RecordedTrace:
    """A run's force trace and marks from its ``signals.h5`` (or run directory)."""
    from micropush.record import read_events, read_signals

    run_dir = path if path.is_dir() else path.parent
    try:
        sig = read_signals(run_dir)
    except OSError as e:
        raise _bad(str(path), "signals", f"cannot read the run's signals: {e}") from None
    if "t" not in sig or "force" not in sig:
        raise _bad(str(path), "samples", "expected /samples/t and /samples/force")
    marks = marks_from_records(read_events(run_dir))
    profile = run_dir / "profile.yaml"
    return RecordedTrace(
        str(path), sig["t"], sig["force"], marks, profile if profile.is_file() else None
    )


def _unit_scale(unit: str, dimension: str, source: str, column: int) -> float:
    from micropush.units import UnitError, parse_quantity

    try:
        return parse_quantity(f"1 {unit}", dimension)  # type: ignore[arg-type]  # the dimension is one of the names parse_quantity takes
    except UnitError as e:
        raise _bad(source, f"column {column} unit", str(e), 1, column) from None


def read_csv_trace(
    path: Path,
    time_unit: str | None = None,
    force_unit: str | None = None,
    tare_s: float = 20e-3,
    speed_m_per_s: float = 0.0,
) -> RecordedTrace:
    """A CSV trace (see the module docstring): its first column the time, its second
    the force; units from the header's brackets, else ``time_unit``/``force_unit``."""
    source = str(path)
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise _bad(source, "header", "expected a header such as 't [s], force [N]'")
    head = rows[0]
    units: list[str | None] = [None, None]
    data_from = 0
    if len(head) >= 2 and not _is_number(head[0]):
        data_from = 1
        for col in (0, 1):
            m = _HEADER.match(head[col])
            if m:
                units[col] = m.group(2)
    units[0] = time_unit or units[0]
    units[1] = force_unit or units[1]
    for col, (unit, option) in enumerate(zip(units, ("--time-unit", "--force-unit"), strict=True)):
        if unit is None:
            raise _bad(
                source,
                f"column {col + 1} unit",
                f"expected the unit in the header (e.g. 't [s], force [N]') or {option}",
                1,
                col + 1,
            )
    t_scale = _unit_scale(str(units[0]), "time", source, 1)
    f_scale = _unit_scale(str(units[1]), "force", source, 2)
    t: list[float] = []
    f: list[float] = []
    for i, row in enumerate(rows[data_from:], start=data_from + 1):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) < 2:
            raise _bad(source, "row", "expected a time and a force", i, 1)
        for col in (0, 1):
            if not _is_number(row[col]):
                raise _bad(
                    source,
                    "time" if col == 0 else "force",
                    f"expected a number, got {row[col].strip()!r}",
                    i,
                    col + 1,
                )
        t.append(float(row[0]) * t_scale)
        f.append(float(row[1]) * f_scale)
    trace = RecordedTrace(source, np.asarray(t), np.asarray(f))
    trace.marks = _csv_marks(trace, tare_s, speed_m_per_s)
    return trace


def _is_number(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def _csv_marks(trace: RecordedTrace, tare_s: float, speed: float) -> list[Mark]:
    n = round(tare_s * trace.sample_rate_Hz)
    if n < 10 or n >= len(trace.t):
        raise _bad(
            trace.source,
            "--tare",
            f"the tare needs at least 10 samples of the trace and some after them; "
            f"{tare_s:g} s is {n} of {len(trace.t)}",
        )
    quiet = trace.force[:n]
    offset = float(np.median(quiet))
    noise = 1.4826 * float(np.median(np.abs(quiet - offset)))
    return [Mark(n, "tare", offset, noise), Mark(n, "move", speed=speed)]


def read_trace(path: str | Path, **csv_options: Any) -> RecordedTrace:
    """A run's ``signals.h5`` or run directory, or a CSV trace, by what ``path`` is."""
    p = Path(path)
    if not p.exists():
        raise _bad(str(path), "FILE", "no such file or directory")
    if p.is_dir() or p.suffix in (".h5", ".hdf5"):
        return read_run_trace(p)
    return read_csv_trace(p, **csv_options)


def detect_trace(trace: RecordedTrace, profile: Any) -> tuple[list[Event], float]:
    """Every event ``profile``'s detectors find in ``trace``, the signal events from its
    first tare on (before it the force has no zero), and the rate they ran at (Hz). A
    move mark without a force rate (a CSV's) gets the profile's stiffness times its
    speed."""
    rate = trace.sample_rate_Hz
    facts = profile.sensor_facts()
    facts = replace(facts, sample_rate_Hz=rate, bandwidth_Hz=min(facts.bandwidth_Hz, rate / 2))
    marks = [
        replace(m, rate=facts.stiffness_N_per_m * m.speed)
        if m.kind == "move" and m.rate == 0.0
        else m
        for m in trace.marks
    ]
    bank = guard_bank(
        dict(profile.detectors),
        rate,
        force_limit=float(profile.limits.force),
        fault_stall=float(profile.runtime.fault_stall),
        baseline=profile.baseline,
        sensor=facts,
    )
    events, _ = replay(bank, trace.t, trace.force, marks)
    first = min((m.sample for m in marks if m.kind == "tare"), default=0)
    return [e for e in events if e.sample >= first or e.type in SAFETY_EVENTS], rate

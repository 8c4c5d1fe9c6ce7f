"""Replaying a recorded force trace through a detector bank, as the runtime ran it.

A run's record holds what the bank needs besides the samples: every tare (its offset and
measured noise) and every move (its force rate and what it waited for), each from the
sample on which it took effect. :func:`replay` runs a bank over the whole trace with
those marks applied at their samples, so a lab can re-analyse its data with other
detector settings and get exactly what those settings would have reported live.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from micropush.events import Event
from micropush.signals.bank import DetectorBank

__all__ = ["Mark", "marks_from_records", "replay"]


@dataclass(frozen=True)
class Mark:
    """What happened before ``sample`` (run-wide): a tare or the start of a move.

    Attributes:
        sample: the first sample it applies to.
        kind: ``tare`` (``offset`` N, ``noise`` N RMS) or ``move`` (``rate`` N/s,
            ``speed`` m/s, ``max_force`` N or None).
    """

    sample: int
    kind: Literal["tare", "move"]
    offset: float = 0.0
    noise: float = 0.0
    rate: float = 0.0
    speed: float = 0.0
    max_force: float | None = None


def marks_from_records(records: Iterable[Mapping[str, Any]]) -> list[Mark]:
    """The marks of a run's ``events.jsonl`` records: each ``tare`` (it applies from the
    sample after its last one) and each ``move`` (from its first sample)."""
    marks = []
    for r in records:
        if r.get("type") == "tare":
            marks.append(
                Mark(int(r["sample"]) + 1, "tare", float(r["value"]), float(r.get("noise") or 0.0))
            )
        elif r.get("type") == "move":
            speed = float(r.get("speed_um_per_s") or 0.0) * 1e-6
            cap = r.get("max_force_uN")
            marks.append(
                Mark(
                    int(r["sample"]),
                    "move",
                    rate=float(r["value"]),
                    speed=speed,
                    max_force=None if cap is None else float(cap) * 1e-6,
                )
            )
    return marks


def replay(
    bank: DetectorBank, t: ArrayLike, force: ArrayLike, marks: Iterable[Mark] = ()
) -> tuple[list[Event], np.ndarray]:
    """Every event of ``bank`` over the trace (run-wide samples) and the zero it used
    (N per sample), with each mark applied before its sample."""
    tt = np.asarray(t, dtype=float)
    x = np.asarray(force, dtype=float)
    ordered: Sequence[Mark] = sorted(marks, key=lambda m: m.sample)
    events: list[Event] = []
    zero = np.empty(len(x))
    start = 0
    for mark in [*ordered, None]:
        end = len(x) if mark is None else min(max(mark.sample, start), len(x))
        if end > start:
            rows, zero[start:end] = bank.scan(tt[start:end], x[start:end])
            events += [bank.event(r, tt[start:end], start) for r in rows]
            start = end
        if mark is not None:
            if mark.kind == "tare":
                bank.tare(mark.offset, mark.noise)
            else:
                bank.new_move(mark.rate, mark.speed, mark.max_force)
    return events, zero

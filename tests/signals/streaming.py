"""The streaming loop the detector tests compare ``detect`` against, written apart from
the library's own."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from micropush.events import Event


def stream(detector: Any, t: np.ndarray, force: np.ndarray, sizes: Sequence[int]) -> list[Event]:
    """Every event of ``force`` fed in blocks of ``sizes``; sample numbers run-wide.

    ``process`` reports the first event of what it is given, so after each event the
    rest of the block is fed again, starting right after the event's sample.
    """
    assert sum(sizes) == len(force)
    events: list[Event] = []
    start = 0
    for size in sizes:
        block_t, block_f = t[start : start + size], force[start : start + size]
        offset = 0
        while offset < size:
            ev = detector.process(block_t[offset:], block_f[offset:])
            if ev is None:
                break
            events.append(Event(ev.type, ev.t, ev.detector, ev.value, start + offset + ev.sample))
            offset += ev.sample + 1
        start += size
    return events

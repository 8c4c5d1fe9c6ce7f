"""Off-the-shelf streaming change detectors, benched beside micropush's own.

river's Page-Hinkley test is what a practitioner would reach for. It watches the mean of
a stream and reports a lasting shift. Here it sees the force as the runtime's detectors
do (less its zero), averaged to 1 kHz, in µN: ``up`` for contact and obstacles, ``down``
for the loss of the object. Its settings (:data:`PAGE_HINKLEY`) were chosen on the
tuning seeds (0-19) of the default operating point only, with 60 s of free air, by
:func:`micropush.bench.detectors.tune_page_hinkley` (``micropush bench detectors
--tune-page-hinkley``), as a lab
would tune it once.

river is an optional dependency (the ``bench`` extra): without it the baseline is left
out of the benches and they say so.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from micropush.events import Event

__all__ = [
    "PAGE_HINKLEY",
    "PageHinkleyDetector",
    "page_hinkley_factory",
    "page_hinkley_set",
    "river_installed",
]

#: Per event: (mode, delta, threshold, alpha) of river's PageHinkley over 1 kHz means, µN.
PAGE_HINKLEY: dict[str, tuple[str, float, float, float]] = {
    "contact": ("up", 1.0, 10.0, 0.9999),
    "obstacle": ("up", 3.0, 0.3, 0.9999),
    "loss_of_object": ("down", 10.0, 10.0, 0.999),
}

_DECIMATE = 10


def river_installed() -> bool:
    """Whether river can be imported."""
    return importlib.util.find_spec("river") is not None


@dataclass
class PageHinkleyDetector:
    """river's ``drift.PageHinkley`` over ``DECIMATE``-sample means of the force in µN.

    After each detection the test starts again (river resets itself), so one lasting
    shift is one event.
    """

    event: str
    mode: str
    delta: float
    threshold: float
    alpha: float
    min_instances: int = 30

    def detect(self, t: ArrayLike, force: ArrayLike) -> list[Event]:
        from river import drift

        tt = np.asarray(t, dtype=float)
        x = np.asarray(force, dtype=float) * 1e6
        n = len(x) // _DECIMATE
        means = x[: n * _DECIMATE].reshape(n, _DECIMATE).mean(axis=1)
        ph = drift.PageHinkley(
            min_instances=self.min_instances,
            delta=self.delta,
            threshold=self.threshold,
            alpha=self.alpha,
            mode=self.mode,
        )
        out = []
        for i, v in enumerate(means.tolist()):
            ph.update(v)
            if ph.drift_detected:
                k = (i + 1) * _DECIMATE - 1
                out.append(Event(self.event, float(tt[k]), "page_hinkley", v * 1e-6, k))
        return out


def page_hinkley_set(
    sample_rate_Hz: float, settings: dict[str, tuple[str, float, float, float]] | None = None
) -> dict[str, Callable[[], Any]] | None:
    """Factories of the Page-Hinkley baseline per event, or None without river."""
    if not river_installed():
        return None
    chosen = settings or PAGE_HINKLEY
    return {event: page_hinkley_factory(event, chosen[event]) for event in chosen}


def page_hinkley_factory(event: str, setting: tuple[str, float, float, float]) -> Callable[[], Any]:
    """A factory of the Page-Hinkley detector of ``event`` with ``setting``."""

    def make() -> Any:
        return PageHinkleyDetector(event, *setting)

    return make

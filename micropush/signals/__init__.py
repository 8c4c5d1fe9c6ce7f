"""Signal processing on blocks of samples: filters, resampling and event detectors.

Names are imported lazily from their modules, so that importing the package does not
compile the detectors. The event vocabulary is :mod:`micropush.events`.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "BaselineTracker": "baseline",
    "BreakAwayDetector": "detectors",
    "CusumDetector": "detectors",
    "Detector": "detectors",
    "EnvelopeDetector": "detectors",
    "FaultDetector": "detectors",
    "LevelDetector": "detectors",
    "RatioDetector": "detectors",
    "ThresholdDetector": "detectors",
    "PressDetector": "detectors",
    "DetectorBank": "bank",
    "Context": "context",
    "Mark": "replay",
    "marks_from_records": "replay",
    "replay": "replay",
    "build_detectors": "build",
    "detector_from_spec": "build",
    "guard_bank": "build",
    "Butterworth": "filters",
    "FilterSnapshot": "filters",
    "LowPass1": "filters",
    "MovingAverage": "filters",
    "FrameAverager": "resample",
    "FrameAveragerSnapshot": "resample",
    "frame_means": "resample",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"micropush.signals.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'micropush.signals' has no attribute {name!r}")

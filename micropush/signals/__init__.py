"""Signal processing on blocks of samples: filters, resampling and event detectors."""

from micropush.signals.baseline import BaselineTracker
from micropush.signals.detectors import (
    BreakAwayDetector,
    CusumDetector,
    Detector,
    EnvelopeDetector,
    FaultDetector,
    LevelDetector,
    RatioDetector,
)
from micropush.signals.events import EVENT_TYPES, Event
from micropush.signals.filters import Butterworth, FilterSnapshot, LowPass1, MovingAverage
from micropush.signals.resample import FrameAverager, FrameAveragerSnapshot, frame_means
from micropush.signals.threshold import ThresholdDetector

__all__ = [
    "EVENT_TYPES",
    "BaselineTracker",
    "BreakAwayDetector",
    "Butterworth",
    "CusumDetector",
    "Detector",
    "EnvelopeDetector",
    "Event",
    "FaultDetector",
    "FilterSnapshot",
    "FrameAverager",
    "FrameAveragerSnapshot",
    "LevelDetector",
    "LowPass1",
    "MovingAverage",
    "RatioDetector",
    "ThresholdDetector",
    "frame_means",
]

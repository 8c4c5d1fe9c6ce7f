"""Signal processing on blocks of samples: filters, resampling and event detectors."""

from micropush.signals.events import EVENT_TYPES, Event
from micropush.signals.threshold import ThresholdDetector

__all__ = ["EVENT_TYPES", "Event", "ThresholdDetector"]

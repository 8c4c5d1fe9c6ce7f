"""Reading a run directory for people: plots, checks, the live monitor, and running a
profile's detectors over a recorded trace. The record's format and its readers are
:mod:`micropush.record`."""

from micropush.report.detect import RecordedTrace, detect_trace, read_trace

__all__ = ["RecordedTrace", "detect_trace", "read_trace"]

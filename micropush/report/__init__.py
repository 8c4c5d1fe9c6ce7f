"""Reading run directories: summaries, signals, events, comparing runs, and running a
profile's detectors over a recorded trace."""

from micropush.report.detect import RecordedTrace, detect_trace, read_trace
from micropush.report.summary import (
    Summary,
    compare_runs,
    read_events,
    read_signals,
    read_summary,
    read_transitions,
    read_truth,
)

__all__ = [
    "RecordedTrace",
    "Summary",
    "compare_runs",
    "detect_trace",
    "read_events",
    "read_signals",
    "read_summary",
    "read_trace",
    "read_transitions",
    "read_truth",
]

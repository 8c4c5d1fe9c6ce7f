"""The run record's format, one place for what the runtime writes and the report reads.

:mod:`.layout` names the files of a run directory, :mod:`.summary` is the
``summary.json`` contract and :mod:`.read` reads a run directory back (also one still
being written, or left by a crash). The writer is the runtime's
:class:`~micropush.runtime.recorder.Recorder`.
"""

from micropush.record.layout import (
    COMMITTED_GROUPS,
    EVENTS_FILE,
    EXPERIMENT_FILE,
    NONDETERMINISTIC_ATTRS,
    NONDETERMINISTIC_KEYS,
    PROFILE_FILE,
    SIGNALS_FILE,
    SUMMARY_FILE,
    TRANSITIONS_FILE,
)
from micropush.record.read import (
    committed_rows,
    compare_runs,
    open_signals,
    read_events,
    read_frames,
    read_resolved,
    read_signals,
    read_summary,
    read_transitions,
    read_truth,
)
from micropush.record.summary import Pose, PoseError, StopStats, Summary

__all__ = [
    "COMMITTED_GROUPS",
    "EVENTS_FILE",
    "EXPERIMENT_FILE",
    "NONDETERMINISTIC_ATTRS",
    "NONDETERMINISTIC_KEYS",
    "PROFILE_FILE",
    "SIGNALS_FILE",
    "SUMMARY_FILE",
    "TRANSITIONS_FILE",
    "Pose",
    "PoseError",
    "StopStats",
    "Summary",
    "committed_rows",
    "compare_runs",
    "open_signals",
    "read_events",
    "read_frames",
    "read_resolved",
    "read_signals",
    "read_summary",
    "read_transitions",
    "read_truth",
]

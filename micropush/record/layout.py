"""The run directory's format: its files, and what in them depends on the wall clock.

A run directory (written by :class:`micropush.runtime.recorder.Recorder`) holds::

    experiment.yaml      the resolved experiment, SI values
    profile.yaml         the resolved hardware profile, SI values
    signals.h5           /samples/<channel> (rows), /truth/<channel> (simulation truth),
                         /frames/{t,vertices,pose}, /committed (rows flushed in full)
    events.jsonl         one JSON object per line, append-only
    transitions.jsonl    one JSON object per line, append-only
    summary.json         written last, atomically; absent if the run never finished

The summary's contract is :class:`micropush.record.summary.Summary`; the readers are in
:mod:`micropush.record.read`. Units: the summary is for people and reports, so positions
are in µm, angles in degrees and forces in µN, as the field names say. The signal arrays
are SI (see each dataset's ``unit`` attribute).
"""

from __future__ import annotations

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
]

EXPERIMENT_FILE = "experiment.yaml"
PROFILE_FILE = "profile.yaml"
SIGNALS_FILE = "signals.h5"
EVENTS_FILE = "events.jsonl"
TRANSITIONS_FILE = "transitions.jsonl"
SUMMARY_FILE = "summary.json"

#: Keys whose values depend on the wall clock; :func:`compare_runs` ignores them in the
#: summary and in every event and transition record.
NONDETERMINISTIC_KEYS: frozenset[str] = frozenset({"wall_time_s"})

#: HDF5 root attributes that depend on the wall clock; ignored by :func:`compare_runs`.
NONDETERMINISTIC_ATTRS: frozenset[str] = frozenset({"created"})

#: The groups of ``signals.h5`` whose fully written rows ``/committed`` counts, in order.
COMMITTED_GROUPS: tuple[str, ...] = ("samples", "truth", "frames")

"""Reading run directories: the summary, the signals (also while they are written or
after a crash), events and transitions, the resolved specs, and comparing two runs.

:func:`compare_runs` checks that two runs made with the same seed produced the same
record, whatever the wall clock did.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import yaml
from pydantic import ValidationError

from micropush.errors import RunError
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
from micropush.record.summary import Summary

__all__ = [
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


def read_summary(run_dir: Path | str) -> Summary:
    """Read and validate ``summary.json``.

    Raises:
        RunError: the file is missing (the run never finished) or does not match
            :class:`Summary`.
    """
    path = Path(run_dir) / SUMMARY_FILE
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RunError(f"{path}: no summary; the run did not finish") from None
    try:
        return Summary.model_validate_json(text)
    except ValidationError as exc:
        raise RunError(f"{path}: not a valid run summary:\n{exc}") from exc


def open_signals(run_dir: Path | str) -> h5py.File:
    """Open ``signals.h5`` read-only, also while it is being written or after a crash.

    The file is opened in SWMR read mode, which works on a file whose writer is still
    running or was killed (a plain read-only open refuses such a file). Call
    ``refresh()`` on a dataset to see rows flushed after opening.

    Raises:
        RunError: there is no readable ``signals.h5``.
    """
    path = Path(run_dir) / SIGNALS_FILE
    if not path.exists():
        raise RunError(f"{path}: no signal file")
    try:
        return h5py.File(path, "r", swmr=True)
    except OSError:
        try:
            return h5py.File(path, "r")
        except OSError as exc:
            raise RunError(f"{path}: cannot open signal file: {exc}") from exc


def read_signals(run_dir: Path | str) -> dict[str, np.ndarray]:
    """Read every channel under ``/samples`` of ``signals.h5`` into memory.

    Returns:
        Channel name → array of shape (n,) for scalar channels or (n, width), in the
        channel's SI unit (the dataset attribute ``unit``). Rows are those flushed so far
        if the run is still going or was killed.
    """
    with open_signals(run_dir) as f:
        group = f.get("samples")
        if not isinstance(group, h5py.Group):
            return {}
        return {name: _read_dataset(group, name) for name in group}


def read_truth(run_dir: Path | str) -> dict[str, np.ndarray]:
    """Read the simulator's truth under ``/truth`` (empty for a hardware run).

    Returns:
        Channel name → array: ``force_true`` (N), ``stage_actual`` (m), the flags
        ``contact``, ``obstacle``, ``slipping``, and ``pose_<object>`` (m, m, rad) for the
        workpiece and every other part of the scene.
    """
    with open_signals(run_dir) as f:
        group = f.get("truth")
        if not isinstance(group, h5py.Group):
            return {}
        return {name: _read_dataset(group, name) for name in group}


def read_frames(run_dir: Path | str) -> dict[str, np.ndarray]:
    """Read the camera frames under ``/frames``.

    Returns:
        ``t`` (n,) in s, ``pose`` (n, 3) in m, m, rad and, if the run recorded outlines,
        ``vertices`` (n, k, 2) in m. Empty if the file has no ``/frames`` group.
    """
    with open_signals(run_dir) as f:
        group = f.get("frames")
        if not isinstance(group, h5py.Group):
            return {}
        return {name: _read_dataset(group, name) for name in group}


#: The order of the counts in ``/committed``.
def committed_rows(f: h5py.File, group: str) -> int | None:
    """The rows of ``/<group>`` every dataset holds in full (``/committed``), or None
    for a file written before that count existed."""
    ds = f.get("committed")
    if not isinstance(ds, h5py.Dataset) or group not in COMMITTED_GROUPS:
        return None
    ds.refresh()
    return int(ds[COMMITTED_GROUPS.index(group)])


def _read_dataset(group: h5py.Group, name: str) -> np.ndarray:
    """A dataset's committed rows (see :func:`committed_rows`); a file without the count
    is cut to its group's shortest dataset."""
    ds = group[name]
    assert isinstance(ds, h5py.Dataset)
    ds.refresh()
    rows = committed_rows(group.file, group.name.strip("/"))
    if rows is None:
        for other in group.values():
            if isinstance(other, h5py.Dataset):
                other.refresh()
        rows = min(len(d) for d in group.values() if isinstance(d, h5py.Dataset))
    return np.asarray(ds[:rows])


def read_events(run_dir: Path | str) -> list[dict[str, Any]]:
    """Read ``events.jsonl``: one dict per recorded event, in order written.

    A truncated last line (the process died while writing it) is skipped; an empty list
    is returned when the file does not exist.

    Raises:
        RunError: a line other than the last is not a JSON object.
    """
    return _read_jsonl(Path(run_dir) / EVENTS_FILE)


def read_transitions(run_dir: Path | str) -> list[dict[str, Any]]:
    """Read ``transitions.jsonl``: one dict per state transition, in order written.

    Same rules as :func:`read_events`.
    """
    return _read_jsonl(Path(run_dir) / TRANSITIONS_FILE)


def _read_jsonl(path: Path) -> list[dict[str, Any]]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return []
    lines = text.split("\n")
    # Every complete record ends with "\n"; whatever follows the last "\n" was cut short.
    complete, tail = lines[:-1], lines[-1]
    records: list[dict[str, Any]] = []
    for number, line in enumerate(complete, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as exc:
            raise RunError(f"{path}:{number}: not valid JSON: {exc.msg}") from exc
        if not isinstance(record, dict):
            raise RunError(f"{path}:{number}: expected a JSON object, got {type(record).__name__}")
        records.append(record)
    del tail  # an unterminated last line is an interrupted write, not a record
    return records


def read_resolved(run_dir: Path | str) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read the resolved ``(experiment, profile)`` dicts (SI values); empty if absent."""
    out: list[dict[str, Any]] = []
    for name in (EXPERIMENT_FILE, PROFILE_FILE):
        path = Path(run_dir) / name
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            data = {}
        except yaml.YAMLError as exc:
            raise RunError(f"{path}: not valid YAML: {exc}") from exc
        out.append(data if isinstance(data, dict) else {"value": data})
    return out[0], out[1]


# --------------------------------------------------------------------------- comparison


def compare_runs(a: Path | str, b: Path | str) -> list[str]:
    """List the differences between the records of two runs; ``[]`` means "same record".

    Compared exactly: the resolved experiment and profile, every summary field except
    ``wall_time_s``, the event and transition records (ignoring any ``wall_time_s`` key),
    the HDF5 root attributes except ``created``, and every array (values, dtype, shape,
    ``unit``) under ``/samples`` and ``/frames``. Arrays are equal when bit-for-bit equal
    (NaN equals NaN in the same place).

    Args:
        a: first run directory.
        b: second run directory.

    Returns:
        One human-readable line per difference found.
    """
    a, b = Path(a), Path(b)
    diffs: list[str] = []
    diffs += _compare_resolved(a, b)
    diffs += _compare_summaries(a, b)
    diffs += _compare_records("events", read_events(a), read_events(b))
    diffs += _compare_records("transitions", read_transitions(a), read_transitions(b))
    diffs += _compare_signal_files(a, b)
    return diffs


def _compare_resolved(a: Path, b: Path) -> list[str]:
    diffs: list[str] = []
    for label, va, vb in zip(
        (EXPERIMENT_FILE, PROFILE_FILE), read_resolved(a), read_resolved(b), strict=True
    ):
        diffs += _diff_values(label, va, vb)
    return diffs


def _compare_summaries(a: Path, b: Path) -> list[str]:
    have_a, have_b = (a / SUMMARY_FILE).exists(), (b / SUMMARY_FILE).exists()
    if not have_a and not have_b:
        return []
    if have_a != have_b:
        missing = a if not have_a else b
        return [f"summary: only one run has one ({missing / SUMMARY_FILE} is missing)"]
    sa = read_summary(a).model_dump(mode="json")
    sb = read_summary(b).model_dump(mode="json")
    return _diff_values("summary", _strip(sa), _strip(sb))


def _compare_records(label: str, ra: list[dict[str, Any]], rb: list[dict[str, Any]]) -> list[str]:
    diffs: list[str] = []
    if len(ra) != len(rb):
        diffs.append(f"{label}: {len(ra)} records vs {len(rb)}")
    for i, (x, y) in enumerate(zip(ra, rb, strict=False)):
        diffs += _diff_values(f"{label}[{i}]", _strip(x), _strip(y))
    return diffs


def _strip(value: Any) -> Any:
    """Drop the wall-clock keys (at any depth) before comparing."""
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in NONDETERMINISTIC_KEYS}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def _diff_values(label: str, x: Any, y: Any) -> list[str]:
    """Structural comparison of JSON/YAML-like values, naming where they differ."""
    if isinstance(x, dict) and isinstance(y, dict):
        diffs: list[str] = []
        for key in sorted(set(x) | set(y), key=str):
            where = f"{label}.{key}"
            if key not in x:
                diffs.append(f"{where}: missing in first run")
            elif key not in y:
                diffs.append(f"{where}: missing in second run")
            else:
                diffs += _diff_values(where, x[key], y[key])
        return diffs
    if isinstance(x, list) and isinstance(y, list):
        if len(x) != len(y):
            return [f"{label}: length {len(x)} vs {len(y)}"]
        return [
            d
            for i, (u, v) in enumerate(zip(x, y, strict=True))
            for d in _diff_values(f"{label}[{i}]", u, v)
        ]
    if _same_scalar(x, y):
        return []
    return [f"{label}: {x!r} vs {y!r}"]


def _same_scalar(x: Any, y: Any) -> bool:
    if type(x) is not type(y):
        return False
    if isinstance(x, float) and math.isnan(x):
        return math.isnan(y)
    return bool(x == y)


def _compare_signal_files(a: Path, b: Path) -> list[str]:
    have_a, have_b = (a / SIGNALS_FILE).exists(), (b / SIGNALS_FILE).exists()
    if not have_a and not have_b:
        return []
    if have_a != have_b:
        return [f"{SIGNALS_FILE}: only one run has one"]
    with open_signals(a) as fa, open_signals(b) as fb:
        diffs = _compare_attrs("/", fa.attrs, fb.attrs, ignore=NONDETERMINISTIC_ATTRS)
        for group_name in ("samples", "truth", "frames"):
            diffs += _compare_group(fa, fb, group_name)
    return diffs


def _compare_group(fa: h5py.File, fb: h5py.File, name: str) -> list[str]:
    ga, gb = fa.get(name), fb.get(name)
    if ga is None and gb is None:
        return []
    if not isinstance(ga, h5py.Group) or not isinstance(gb, h5py.Group):
        return [f"/{name}: present in only one run"]
    diffs: list[str] = []
    for key in sorted(set(ga) | set(gb)):
        where = f"/{name}/{key}"
        if key not in ga or key not in gb:
            diffs.append(f"{where}: present in only one run")
            continue
        da, db = ga[key], gb[key]
        assert isinstance(da, h5py.Dataset) and isinstance(db, h5py.Dataset)
        da.refresh()
        db.refresh()
        diffs += _compare_attrs(where, da.attrs, db.attrs, ignore=frozenset())
        diffs += _compare_arrays(where, np.asarray(da[()]), np.asarray(db[()]))
    return diffs


def _compare_attrs(
    where: str, aa: h5py.AttributeManager, ab: h5py.AttributeManager, ignore: frozenset[str]
) -> list[str]:
    diffs: list[str] = []
    for key in sorted((set(aa) | set(ab)) - ignore):
        if key not in aa or key not in ab:
            diffs.append(f"{where} attr {key}: present in only one run")
            continue
        va, vb = np.asarray(aa[key]), np.asarray(ab[key])
        if not _arrays_equal(va, vb):
            diffs.append(f"{where} attr {key}: {aa[key]!r} vs {ab[key]!r}")
    return diffs


def _compare_arrays(where: str, x: np.ndarray, y: np.ndarray) -> list[str]:
    if x.dtype != y.dtype:
        return [f"{where}: dtype {x.dtype} vs {y.dtype}"]
    if x.shape != y.shape:
        return [f"{where}: shape {x.shape} vs {y.shape}"]
    if _arrays_equal(x, y):
        return []
    rows = np.nonzero(~_elementwise_same(x, y).reshape(x.shape[0], -1).all(axis=1))[0]
    return [f"{where}: {rows.size} differing rows, first at row {int(rows[0])}"]


def _arrays_equal(x: np.ndarray, y: np.ndarray) -> bool:
    if x.dtype != y.dtype or x.shape != y.shape:
        return False
    return bool(_elementwise_same(x, y).all())


def _elementwise_same(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Element-wise equality; bitwise for numeric arrays (NaN == NaN, -0.0 != 0.0)."""
    if x.dtype.kind in "fciub" and x.dtype == y.dtype and x.shape == y.shape:
        item = (x.dtype.itemsize,)
        xb = np.ascontiguousarray(x).view(np.uint8).reshape(x.shape + item)
        yb = np.ascontiguousarray(y).view(np.uint8).reshape(y.shape + item)
        return np.asarray((xb == yb).all(axis=-1))
    return np.asarray(x == y)

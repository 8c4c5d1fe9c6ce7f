"""The run recorder: writes a run directory as a run goes, so a crash loses little.

Layout of a run directory (file names in :mod:`micropush.record.summary`)::

    experiment.yaml     resolved experiment, SI values        write_resolved()
    profile.yaml        resolved hardware profile, SI values  write_resolved()
    signals.h5          sampled signals and camera frames     append(), append_frames()
    events.jsonl        one JSON object per line              event()
    transitions.jsonl   one JSON object per line              transition()
    summary.json        written last, atomically              finish()

``signals.h5`` layout::

    /                   attrs: sample_rate_Hz, micropush_version, created (ISO 8601, UTC)
    /samples/<channel>  (n,) or (n, width), chunks of 4096 rows, attr unit
    /truth/<channel>    the same, for the simulator's truth (simulated rigs only)
    /frames/t           (n,) s
    /frames/pose        (n, 3) m, m, rad
    /frames/vertices    (n, k, 2) m           only when frame_vertices is given
    /committed          (3,) int64: the rows of samples, truth and frames that every
                        dataset of that group holds in full

Truth is kept apart from what the rig measured: the simulated rig sends it to
:meth:`Recorder.append_truth` through its own sink, and the runtime never reads it. Its
rows are written in the same batches as the samples', so both groups have the same
length after every flush.

Crash safety: the HDF5 file is written in SWMR mode (``libver="latest"``), so it is
consistent on disk after every flush; a reader can open it while it is written and a
process killed between flushes leaves a file readable up to the last flush (open it
with :func:`micropush.record.summary.open_signals`, or ``h5py.File(path, "r",
swmr=True)``: a plain read-only open refuses a file whose writer is running or died).
Datasets grow one after another, so at an instant between flushes one channel can be
longer than another; ``/committed`` is written after the rows it counts have been
flushed, so reading each group up to its committed count gives channels of one length
at any instant (:func:`micropush.record.read_signals` does). The file is
flushed whenever ``flush_interval_s`` of *run time* has passed since the last flush
(virtual time in a simulation, so flushing does not depend on how fast the host is) and
on close. Rows wait in memory between flushes and are written in one batch per dataset
at each flush (or as soon as 4096 sample rows / 256 frames have gathered). JSON lines
are flushed to the OS as each one is written (and fsync'ed with ``fsync=True``).

Determinism: no wall-clock value goes into a dataset. The only one in the file is the
root attribute ``created``, which ``deterministic=True`` leaves out; then two
recordings of the same data give byte-identical ``signals.h5`` files.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import enum
import errno
import json
import math
import os
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

import h5py
import numpy as np
import numpy.typing as npt
import yaml
from pydantic import ValidationError

from micropush.errors import RecordError, RunError
from micropush.record import (
    EVENTS_FILE,
    EXPERIMENT_FILE,
    PROFILE_FILE,
    SIGNALS_FILE,
    SUMMARY_FILE,
    TRANSITIONS_FILE,
    Summary,
)
from micropush.version import __version__

__all__ = [
    "DISK_RESERVE_BYTES",
    "SAMPLE_CHUNK_ROWS",
    "Channel",
    "Recorder",
    "left_unclean",
    "to_jsonable",
]

#: Rows per HDF5 chunk of a sample channel.
SAMPLE_CHUNK_ROWS = 4096

#: Free space, in bytes, that sample writes leave on the disk: for the signal file's
#: closing metadata, the last event lines and ``summary.json``.
DISK_RESERVE_BYTES = 256 * 1024

#: Rows per HDF5 chunk of the frame datasets (camera frames are far rarer than samples).
_FRAME_CHUNK_ROWS = 256

#: Slack on the flush cadence, in s of run time: run times built by adding up block
#: durations come out a hair short (10 × 0.01 s = 0.0999…), which must still count.
_FLUSH_SLACK_S = 1e-9

_RESOLVED_HEADER = (
    "# micropush resolved {what}; all values are in SI units (m, s, N, kg, rad, Hz)\n"
)


@dataclass(frozen=True)
class Channel:
    """One sampled signal: a dataset ``/samples/<name>`` in ``signals.h5``.

    Attributes:
        name: dataset name; non-empty, no ``/``.
        unit: SI unit, stored as the dataset attribute ``unit`` (e.g. ``"N"``, ``"m"``,
            ``"m,m,rad"`` for a pose; ``""`` for a dimensionless or integer flag).
        dtype: element type (numeric or bool); normalised to a :class:`numpy.dtype`.
        width: values per row; 1 gives a dataset of shape (n,), more gives (n, width).
    """

    name: str
    unit: str
    dtype: npt.DTypeLike = np.float64
    width: int = 1

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name or self.name in {".", ".."}:
            raise RunError(f"channel name {self.name!r}: must be non-empty and contain no '/'")
        if not isinstance(self.width, int) or isinstance(self.width, bool) or self.width < 1:
            raise RunError(f"channel {self.name!r}: width must be an int >= 1, got {self.width!r}")
        try:
            dtype = np.dtype(self.dtype)
        except TypeError as exc:
            raise RunError(f"channel {self.name!r}: bad dtype {self.dtype!r}") from exc
        if dtype.kind not in "biuf":
            raise RunError(f"channel {self.name!r}: dtype must be bool, int or float, got {dtype}")
        object.__setattr__(self, "dtype", dtype)

    @property
    def np_dtype(self) -> np.dtype[Any]:
        """The element type as a :class:`numpy.dtype`."""
        return np.dtype(self.dtype)

    @property
    def row_shape(self) -> tuple[int, ...]:
        """Shape of one row: ``()`` for width 1, else ``(width,)``."""
        return () if self.width == 1 else (self.width,)


class Recorder:
    """Writes one run directory; see the module docstring for the layout.

    Use as a context manager, or call :meth:`finish` (normal end) or :meth:`close`.
    On an exception inside ``with`` the signal file is still flushed and closed; no
    ``summary.json`` is written unless :meth:`finish` was called.

    Args:
        run_dir: directory of the run; created if missing, must not hold a run already.
        channels: the sampled signals, in order; names must be unique.
        frame_vertices: vertices per outline in ``/frames/vertices``, or ``None`` if the
            run records no outlines (frames then carry only ``t`` and ``pose``).
        flush_interval_s: run time between flushes of ``signals.h5``, in s (>= 0; 0
            flushes on every :meth:`append`).
        sample_rate_Hz: nominal sample rate, in Hz, stored as a root attribute (NaN if
            not given).
        deterministic: leave out the wall-clock ``created`` attribute, so identical
            inputs give byte-identical files.
        fsync: ``os.fsync`` every JSON line (and the directory on :meth:`finish`);
            slower, survives a power loss rather than just a process crash.
        on_flush: called with the run time (s) after each flush of ``signals.h5``.

    Raises:
        RunError: bad arguments, or ``run_dir`` already holds a run record.
    """

    def __init__(
        self,
        run_dir: Path | str,
        channels: Sequence[Channel],
        frame_vertices: int | None,
        flush_interval_s: float = 0.1,
        *,
        sample_rate_Hz: float | None = None,
        deterministic: bool = False,
        fsync: bool = False,
        on_flush: Callable[[float], None] | None = None,
        truth_channels: Sequence[Channel] = (),
    ) -> None:
        self._run_dir = Path(run_dir)
        self._channels: tuple[Channel, ...] = tuple(channels)
        _check_channels(self._channels)
        self._truth_channels: tuple[Channel, ...] = tuple(truth_channels)
        if self._truth_channels:
            _check_channels(self._truth_channels)
        self._pending_truth: list[dict[str, np.ndarray]] = []
        self._truth_ds: dict[str, h5py.Dataset] = {}
        self._written_truth = 0
        self._truth_rows = 0
        if frame_vertices is not None and (
            not isinstance(frame_vertices, int)
            or isinstance(frame_vertices, bool)
            or frame_vertices < 1
        ):
            raise RunError(f"frame_vertices must be None or an int >= 1, got {frame_vertices!r}")
        if not (math.isfinite(flush_interval_s) and flush_interval_s >= 0.0):
            raise RunError(f"flush_interval_s must be finite and >= 0, got {flush_interval_s!r}")
        rate = math.nan if sample_rate_Hz is None else float(sample_rate_Hz)
        self._frame_vertices = frame_vertices
        self._flush_interval_s = float(flush_interval_s)
        self._fsync = fsync
        self._on_flush = on_flush

        self._samples = 0
        self._frames = 0
        # Rows wait in memory and reach the file in batches (at each flush, or once a
        # chunk's worth has gathered): far fewer HDF5 calls than one write per block.
        self._pending_samples: list[dict[str, np.ndarray]] = []
        self._sample_ds: dict[str, h5py.Dataset] = {}
        self._frame_ds: dict[str, h5py.Dataset] = {}
        self._committed_ds: h5py.Dataset | None = None
        self._pending_sample_rows = 0
        self._written_samples = 0
        self._pending_frames: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]] = []
        self._pending_frame_rows = 0
        self._written_frames = 0
        self._flush_count = 0
        self._last_run_time_s = -math.inf
        self._last_flush_run_time_s = 0.0
        self._finished = False
        self._failure = ""
        self._h5: h5py.File | None = None
        self._events: IO[bytes] | None = None
        self._transitions: IO[bytes] | None = None

        self._run_dir.mkdir(parents=True, exist_ok=True)
        existing = [
            name
            for name in (SIGNALS_FILE, EVENTS_FILE, TRANSITIONS_FILE, SUMMARY_FILE)
            if (self._run_dir / name).exists()
        ]
        if existing:
            raise RunError(
                f"{self._run_dir}: already holds a run record ({', '.join(existing)}); "
                "use a new run directory"
            )
        try:
            with self._writing("the run directory"):
                self._h5 = self._create_signal_file(rate, deterministic)
                self._events = open(self._run_dir / EVENTS_FILE, "xb")  # noqa: SIM115
                self._transitions = open(self._run_dir / TRANSITIONS_FILE, "xb")  # noqa: SIM115
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ properties

    @property
    def run_dir(self) -> Path:
        """The run directory."""
        return self._run_dir

    @property
    def channels(self) -> tuple[Channel, ...]:
        """The sampled signals, in order."""
        return self._channels

    @property
    def samples(self) -> int:
        """Sample rows appended so far."""
        return self._samples

    @property
    def frames(self) -> int:
        """Camera frames appended so far."""
        return self._frames

    @property
    def recorded_samples(self) -> int:
        """Sample rows the file will hold: every row appended, or after a failed write
        (:attr:`failure`) those written before it."""
        return self._written_samples if self._failure else self._samples

    @property
    def recorded_frames(self) -> int:
        """Camera frames the file will hold (as :attr:`recorded_samples`)."""
        return self._written_frames if self._failure else self._frames

    @property
    def flush_count(self) -> int:
        """Flushes of ``signals.h5`` so far, counting the one when it was created."""
        return self._flush_count

    @property
    def closed(self) -> bool:
        """Whether the recorder has been closed (by :meth:`close` or :meth:`finish`)."""
        return self._h5 is None

    @property
    def signals_path(self) -> Path:
        """Path of ``signals.h5``."""
        return self._run_dir / SIGNALS_FILE

    # ------------------------------------------------------------------ writing

    def write_resolved(self, experiment: Mapping[str, Any], profile: Mapping[str, Any]) -> None:
        """Write ``experiment.yaml`` and ``profile.yaml`` (atomically, each).

        Args:
            experiment: the resolved experiment, every value in SI units.
            profile: the resolved hardware profile, every value in SI units.

        Raises:
            RunError: a value cannot be written as YAML.
        """
        for name, what, data in (
            (EXPERIMENT_FILE, "experiment", experiment),
            (PROFILE_FILE, "profile", profile),
        ):
            plain = to_jsonable(data, where=what)
            body = yaml.safe_dump(plain, sort_keys=False, allow_unicode=True)
            text = _RESOLVED_HEADER.format(what=what) + body
            with self._writing(name):
                _write_atomic(self._run_dir / name, text.encode("utf-8"), fsync_dir=self._fsync)

    def append(self, block: Mapping[str, npt.ArrayLike], run_time_s: float) -> None:
        """Append one block of rows to every channel, flushing if it is time to.

        Args:
            block: channel name → values, one entry per channel and nothing else; every
                entry has the same number of rows n: shape (n,) (or (n, 1)) for a width-1
                channel, (n, width) otherwise. Values are cast to the channel's dtype
                (same kind only: no float into an int channel).
            run_time_s: run time at the end of the block, in s; must not go backwards.

        Raises:
            RunError: the recorder is closed, a channel is missing or unknown, shapes,
                lengths or dtypes do not fit, or the run time went backwards.
        """
        h5 = self._require_open("append samples")
        run_time_s = self._check_run_time(run_time_s)
        arrays = _rows_of(self._channels, block, "append")
        n = next(iter(arrays.values())).shape[0]
        if self._failure:  # a write failed: later rows are counted, not kept
            self._samples += n
            self._last_run_time_s = run_time_s
            return
        if n:
            self._pending_samples.append(arrays)
            self._pending_sample_rows += n
            self._samples += n
            if self._pending_sample_rows >= SAMPLE_CHUNK_ROWS:
                with self._writing(SIGNALS_FILE):
                    self._write_pending(h5)
        self._last_run_time_s = run_time_s
        self._maybe_flush(run_time_s)

    def append_truth(self, block: Mapping[str, npt.ArrayLike]) -> None:
        """Append one block of rows to every truth channel (written with the samples).

        Raises:
            RunError: closed, no truth channels, or channels, shapes or dtypes that do
                not fit (as :meth:`append`).
        """
        self._require_open("append truth")
        if not self._truth_channels:
            raise RunError("append_truth: this run records no truth channels")
        arrays = _rows_of(self._truth_channels, block, "append_truth")
        n = next(iter(arrays.values())).shape[0]
        if n and not self._failure:
            self._pending_truth.append(arrays)
            self._truth_rows += n

    def append_frames(
        self,
        t: npt.ArrayLike,
        vertices: npt.ArrayLike | None,
        pose: npt.ArrayLike,
        run_time_s: float | None = None,
    ) -> None:
        """Append camera frames.

        Args:
            t: frame times, in s: shape (m,), or a scalar for one frame.
            vertices: workpiece outline per frame, in m: (m, k, 2), or (k, 2) for one
                frame, with k = ``frame_vertices``; ``None`` when ``frame_vertices`` is
                ``None``.
            pose: measured pose per frame (x m, y m, theta rad): (m, 3), or (3,).
            run_time_s: run time now, in s; if given, a flush happens when due (and the
                run time must not go backwards).

        Raises:
            RunError: closed, shapes that do not fit, or non-float values.
        """
        h5 = self._require_open("append frames")
        tt = _float_array("frames t", t)
        single = tt.ndim == 0
        tt = tt.reshape(1) if single else tt
        if tt.ndim != 1:
            raise RunError(f"append_frames: t must have shape (m,), got {tt.shape}")
        m = tt.shape[0]
        pp = _float_array("frames pose", pose)
        if pp.shape == (3,) and m == 1:
            pp = pp.reshape(1, 3)
        if pp.shape != (m, 3):
            raise RunError(f"append_frames: pose must have shape ({m}, 3), got {pp.shape}")
        k = self._frame_vertices
        vv: np.ndarray | None = None
        if k is None:
            if vertices is not None:
                raise RunError("append_frames: this run records no outlines (frame_vertices=None)")
        else:
            if vertices is None:
                raise RunError(f"append_frames: vertices required, shape ({m}, {k}, 2)")
            vv = _float_array("frames vertices", vertices)
            if vv.shape == (k, 2) and m == 1:
                vv = vv.reshape(1, k, 2)
            if vv.shape != (m, k, 2):
                raise RunError(
                    f"append_frames: vertices must have shape ({m}, {k}, 2), got {vv.shape}"
                )
        if run_time_s is not None:
            run_time_s = self._check_run_time(run_time_s)
        if m and self._failure:
            self._frames += m
        elif m:
            self._pending_frames.append((tt.copy(), pp.copy(), None if vv is None else vv.copy()))
            self._pending_frame_rows += m
            self._frames += m
            if self._pending_frame_rows >= _FRAME_CHUNK_ROWS:
                with self._writing(SIGNALS_FILE):
                    self._write_pending(h5)
        if run_time_s is not None:
            self._last_run_time_s = run_time_s
            self._maybe_flush(run_time_s)

    def event(self, record: Mapping[str, Any]) -> None:
        """Append one record to ``events.jsonl`` and flush it.

        Args:
            record: a mapping with string keys; numpy scalars and arrays, tuples, paths
                and enums are converted; non-finite floats are written as ``null``.

        Raises:
            RunError: closed, or a value that cannot be written as JSON.
        """
        self._write_line(self._events, "event", record)

    def transition(self, record: Mapping[str, Any]) -> None:
        """Append one record to ``transitions.jsonl`` and flush it; as :meth:`event`."""
        self._write_line(self._transitions, "transition", record)

    def flush(self, run_time_s: float | None = None) -> None:
        """Flush ``signals.h5`` now; the flush cadence restarts from ``run_time_s``.

        Args:
            run_time_s: run time now, in s; defaults to the latest one appended.
        """
        h5 = self._require_open("flush")
        if self._failure:
            return
        if run_time_s is None:
            run_time_s = max(self._last_run_time_s, self._last_flush_run_time_s)
        with self._writing(SIGNALS_FILE):
            self._commit(h5)
        self._flush_count += 1
        self._last_flush_run_time_s = float(run_time_s)
        if self._on_flush is not None:
            self._on_flush(float(run_time_s))

    def finish(self, summary: Summary | Mapping[str, Any]) -> Path:
        """End the run: close every file, then write ``summary.json`` atomically.

        ``samples``, ``frames`` and ``micropush_version`` are filled in from the
        recorder when the mapping leaves them out.

        Args:
            summary: the summary (see :class:`micropush.record.summary.Summary`).

        Returns:
            Path of ``summary.json``.

        Raises:
            RunError: already finished or closed, or the summary does not validate (the
                files are closed anyway, and no summary is written).
        """
        if self._finished:
            raise RunError(f"{self._run_dir}: finish() called twice")
        self._require_open("finish")
        try:
            if isinstance(summary, Summary):
                model = summary
            else:
                data = dict(to_jsonable(summary, where="summary"))
                data.setdefault("samples", self._samples)
                data.setdefault("frames", self._frames)
                data.setdefault("micropush_version", __version__)
                try:
                    model = Summary.model_validate(data)
                except ValidationError as exc:
                    raise RunError(f"{self._run_dir}: invalid run summary:\n{exc}") from exc
        finally:
            self.close()
        path = self._run_dir / SUMMARY_FILE
        text = model.model_dump_json(indent=2) + "\n"
        self._finished = True
        self._failure = ""  # the summary is worth trying even after a failed write
        with self._writing(SUMMARY_FILE):
            _write_atomic(path, text.encode("utf-8"), fsync_dir=self._fsync)
        return path

    def close(self) -> None:
        """Flush and close every file; safe to call more than once. After a failed write
        (:attr:`failure`) the files are closed as far as they still can be, silently:
        the failure was raised where it happened."""
        h5, self._h5 = self._h5, None
        events, self._events = self._events, None
        transitions, self._transitions = self._transitions, None
        failed = bool(self._failure)
        try:
            if h5 is not None:
                try:
                    if h5.id.valid and h5.mode != "r" and not failed:
                        with self._writing(SIGNALS_FILE):
                            self._commit(h5)
                        self._flush_count += 1
                finally:
                    self._close_signal_file(h5, failed)
        finally:
            for fh in (events, transitions):
                if fh is not None:
                    with contextlib.suppress(OSError):
                        fh.close()

    def _close_signal_file(self, h5: h5py.File, failed: bool) -> None:
        """Close ``signals.h5``; one that an HDF5 write failed on is left open, its
        objects kept alive (see :func:`left_unclean`)."""
        objects = [h5, *self._sample_ds.values(), *self._truth_ds.values()]
        objects += [*self._frame_ds.values(), self._committed_ds]
        self._sample_ds, self._truth_ds, self._frame_ds = {}, {}, {}
        self._committed_ds = None
        if any(path == self.signals_path for path, _ in _UNCLEAN):
            _UNCLEAN.append((self.signals_path, objects))
            return
        try:
            h5.close()
        except (OSError, RuntimeError) as exc:
            _UNCLEAN.append((self.signals_path, objects))
            if not failed:
                self._failure = f"cannot close {SIGNALS_FILE}: {_why(exc)}"
                exc.__traceback__ = None
                raise RecordError(f"{self._run_dir}: {self._failure}") from None

    @property
    def failure(self) -> str:
        """Why a write of the record failed (``cannot write signals.h5: No space left on
        device``), or ``""``."""
        return self._failure

    @contextlib.contextmanager
    def _writing(self, name: str) -> Iterator[None]:
        """Turn an OS or HDF5 write error into :class:`RecordError`, naming the file."""
        try:
            yield
        except RecordError:
            raise
        except (OSError, RuntimeError) as exc:
            self._failure = f"cannot write {name}: {_why(exc)}"
            if name == SIGNALS_FILE and not getattr(exc, "refused_here", False):
                _UNCLEAN.append((self.signals_path, []))
            # The traceback's frames hold HDF5 objects of a file that can no longer be
            # closed cleanly; freeing them later, at garbage collection, crashes HDF5.
            exc.__traceback__ = None
            raise RecordError(f"{self._run_dir}: {self._failure}") from None

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else "open"
        return f"Recorder({str(self._run_dir)!r}, {self._samples} samples, {state})"

    # ------------------------------------------------------------------ internals

    def _create_signal_file(self, sample_rate_Hz: float, deterministic: bool) -> h5py.File:
        h5 = h5py.File(self._run_dir / SIGNALS_FILE, "w-", libver="latest")
        try:
            # Attributes and datasets must all exist before SWMR mode is switched on.
            h5.attrs["sample_rate_Hz"] = np.float64(sample_rate_Hz)
            h5.attrs["micropush_version"] = __version__
            if not deterministic:
                now = _dt.datetime.now(_dt.UTC)
                h5.attrs["created"] = now.isoformat(timespec="seconds")
            _create_channels(h5, "samples", self._channels)
            if self._truth_channels:
                _create_channels(h5, "truth", self._truth_channels)
            frames = _create_group(h5, "frames")
            frame_sets: list[tuple[str, tuple[int, ...], str]] = [
                ("t", (), "s"),
                ("pose", (3,), "m,m,rad"),
            ]
            if self._frame_vertices is not None:
                frame_sets.append(("vertices", (self._frame_vertices, 2), "m"))
            for name, row, unit in frame_sets:
                rows = max(1, min(_FRAME_CHUNK_ROWS, 2**16 // max(1, math.prod(row))))
                ds = frames.create_dataset(
                    name,
                    shape=(0, *row),
                    maxshape=(None, *row),
                    chunks=(rows, *row),
                    dtype=np.float64,
                    track_times=False,
                )
                ds.attrs["unit"] = unit
            committed = h5.create_dataset(
                "committed", data=np.zeros(3, dtype=np.int64), track_times=False
            )
            committed.attrs["rows_of"] = "samples,truth,frames"
            h5.swmr_mode = True
            # Every object a write touches is opened once, here: an HDF5 object freed
            # after a failed write reports an error of its own.
            self._sample_ds = _datasets(h5, "samples", self._channels)
            if self._truth_channels:
                self._truth_ds = _datasets(h5, "truth", self._truth_channels)
            self._frame_ds = {name: h5["frames"][name] for name in h5["frames"]}
            self._committed_ds = h5["committed"]
            h5.flush()
            self._flush_count += 1
        except BaseException:
            h5.close()
            raise
        return h5

    def _commit(self, h5: h5py.File) -> None:
        """Write the waiting rows and flush them, then count them in ``/committed`` and
        flush that: a reader never sees a count ahead of the rows."""
        self._write_pending(h5)
        h5.flush()
        counts = np.array(
            [self._written_samples, self._written_truth, self._written_frames], dtype=np.int64
        )
        committed = self._committed_ds
        assert committed is not None
        if not np.array_equal(committed[()], counts):
            committed[...] = counts
            h5.flush()

    def _write_pending(self, h5: h5py.File) -> None:
        """Move the rows waiting in memory into the HDF5 datasets (no flush), if the disk
        has room for them and :data:`DISK_RESERVE_BYTES` besides."""
        self._check_room()
        if self._pending_samples:
            blocks, self._pending_samples = self._pending_samples, []
            self._pending_sample_rows = 0
            self._written_samples = _write_rows(self._sample_ds, blocks, self._written_samples)
        if self._pending_truth:
            blocks, self._pending_truth = self._pending_truth, []
            self._written_truth = _write_rows(self._truth_ds, blocks, self._written_truth)
        if self._pending_frames:
            pending, self._pending_frames = self._pending_frames, []
            m, self._pending_frame_rows = self._pending_frame_rows, 0
            start = self._written_frames
            for i, name in enumerate(("t", "pose", "vertices")):
                parts: list[np.ndarray] = []
                for f in pending:
                    part = f[i]
                    if part is not None:
                        parts.append(part)
                if len(parts) < len(pending):
                    continue
                ds = self._frame_ds[name]
                ds.resize(start + m, axis=0)
                ds[start:] = np.concatenate(parts, axis=0)
            self._written_frames = start + m

    def _check_room(self) -> None:
        """Refuse (ENOSPC) a write of waiting rows that would leave less than the reserve
        free: HDF5 cannot close a file cleanly once one of its writes has failed, and the
        reserve still takes the file's closing metadata, the event lines and the summary."""
        need = _new_chunk_bytes(self._channels, self._written_samples, self._pending_sample_rows)
        truth_rows = sum(len(next(iter(b.values()))) for b in self._pending_truth)
        need += _new_chunk_bytes(self._truth_channels, self._written_truth, truth_rows)
        need += sum(sum(a.nbytes for a in f if a is not None) for f in self._pending_frames)
        if not need:
            return
        free = _free_bytes(self._run_dir)
        if free is not None and free < need + DISK_RESERVE_BYTES:
            refused = OSError(
                errno.ENOSPC,
                f"No space left on device ({_kB(free)} kB free; the next write needs "
                f"{_kB(need)} kB and the record keeps {_kB(DISK_RESERVE_BYTES)} kB in reserve)",
            )
            refused.refused_here = True  # type: ignore[attr-defined]  # a mark on the exception, read where it is caught
            raise refused

    def _require_open(self, action: str) -> h5py.File:
        if self._h5 is None:
            raise RunError(f"{self._run_dir}: cannot {action}, the recorder is closed")
        return self._h5

    def _check_run_time(self, run_time_s: float) -> float:
        value = float(run_time_s)
        if not math.isfinite(value):
            raise RunError(f"run_time_s must be finite, got {run_time_s!r}")
        if value < self._last_run_time_s:
            raise RunError(
                f"run_time_s went backwards: {value!r} s after {self._last_run_time_s!r} s"
            )
        return value

    def _maybe_flush(self, run_time_s: float) -> None:
        if run_time_s - self._last_flush_run_time_s >= self._flush_interval_s - _FLUSH_SLACK_S:
            self.flush(run_time_s)

    def _write_line(self, fh: IO[bytes] | None, what: str, record: Mapping[str, Any]) -> None:
        if fh is None:
            raise RunError(f"{self._run_dir}: cannot write {what}, the recorder is closed")
        if not isinstance(record, Mapping):
            raise RunError(f"{what}: record must be a mapping, got {type(record).__name__}")
        plain = to_jsonable(record, where=what)
        line = json.dumps(plain, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
        with self._writing(EVENTS_FILE if fh is self._events else TRANSITIONS_FILE):
            fh.write(line.encode("utf-8") + b"\n")
            fh.flush()
            if self._fsync:
                os.fsync(fh.fileno())


# ---------------------------------------------------------------------- helpers


def to_jsonable(value: Any, where: str = "value") -> Any:
    """Convert ``value`` to plain JSON types (dict, list, str, int, float, bool, None).

    numpy scalars become Python scalars, arrays and tuples become lists, paths become
    strings, enums their value; non-finite floats become ``None`` (JSON has no NaN).

    Raises:
        RunError: a mapping key is not a string, or a value has no JSON form; the
            message names where in ``value`` it is.
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.generic):
        return to_jsonable(value.item(), where)
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), where)
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for key, item in value.items():
            if isinstance(key, np.str_):
                key = str(key)
            if not isinstance(key, str):
                raise RunError(f"{where}: key {key!r} is not a string")
            out[key] = to_jsonable(item, f"{where}.{key}")
        return out
    if isinstance(value, list | tuple):
        return [to_jsonable(item, f"{where}[{i}]") for i, item in enumerate(value)]
    if isinstance(value, enum.Enum):
        return to_jsonable(value.value, where)
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise RunError(f"{where}: {type(value).__name__} value {value!r} is not JSON-serialisable")


def _new_chunk_bytes(channels: Sequence[Channel], start: int, rows: int) -> int:
    """Bytes the chunks that ``rows`` more rows after row ``start`` open take on disk
    (rows that fit in chunks already allocated take none)."""
    new = -(-(start + rows) // SAMPLE_CHUNK_ROWS) - -(-start // SAMPLE_CHUNK_ROWS)
    return new * SAMPLE_CHUNK_ROWS * sum(c.np_dtype.itemsize * c.width for c in channels)


#: Signal files an HDF5 write failed on inside the library, with the HDF5 objects kept
#: alive so that they are never freed (see :func:`left_unclean`).
_UNCLEAN: list[tuple[Path, list[Any]]] = []


def left_unclean() -> list[Path]:
    """Signal files an HDF5 write failed on in this process (a disk that filled up under
    the recorder, a file-size limit). HDF5 cannot close such a file, and freeing its
    objects at interpreter exit can crash the process: a command line that sees any
    should end with ``os._exit`` once its output is flushed."""
    return list(dict.fromkeys(path for path, _ in _UNCLEAN))


def _kB(n: int) -> int:
    return -(-n // 1024)


def _free_bytes(path: Path) -> int | None:
    """Bytes an unprivileged writer may still use on ``path``'s file system (None if the
    system cannot say)."""
    try:
        st = os.statvfs(path)
    except (OSError, AttributeError):
        return None
    return int(st.f_bavail) * int(st.f_frsize)


def _why(exc: BaseException) -> str:
    """The operating system's reason inside an OS or HDF5 error (HDF5 wraps it)."""
    text = str(exc)
    found = re.search(r"error message = '([^']+)'", text)
    if found:
        return found.group(1)
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return text[:200] or type(exc).__name__


def _check_channels(channels: tuple[Channel, ...]) -> None:
    if not channels:
        raise RunError("a recorder needs at least one channel")
    seen: set[str] = set()
    for c in channels:
        if not isinstance(c, Channel):
            raise RunError(f"channels must be Channel objects, got {type(c).__name__}")
        if c.name in seen:
            raise RunError(f"channel {c.name!r} given twice")
        seen.add(c.name)


def _rows_of(
    channels: tuple[Channel, ...], block: Mapping[str, npt.ArrayLike], what: str
) -> dict[str, np.ndarray]:
    """One block's rows of every channel, checked: no channel missing or unknown, one
    length for all."""
    names = {c.name for c in channels}
    missing = [c.name for c in channels if c.name not in block]
    unknown = sorted(str(k) for k in block if k not in names)
    if missing or unknown:
        parts = []
        if missing:
            parts.append(f"missing channel(s) {', '.join(missing)}")
        if unknown:
            parts.append(f"unknown channel(s) {', '.join(unknown)}")
        raise RunError(
            f"{what}: {'; '.join(parts)} (expected {', '.join(c.name for c in channels)})"
        )
    arrays = {c.name: _as_rows(c, block[c.name]) for c in channels}
    lengths = {name: a.shape[0] for name, a in arrays.items()}
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{k}={v}" for k, v in lengths.items())
        raise RunError(f"{what}: channels have different numbers of rows ({listed})")
    return arrays


def _as_rows(channel: Channel, values: npt.ArrayLike) -> np.ndarray:
    """``values`` as rows of ``channel``: shape (n, *row_shape), the channel's dtype."""
    arr = np.asarray(values)
    if channel.width == 1 and arr.ndim == 2 and arr.shape[1] == 1:
        arr = arr.reshape(arr.shape[0])
    expected = "(n,)" if channel.width == 1 else f"(n, {channel.width})"
    if arr.ndim != 1 + len(channel.row_shape) or arr.shape[1:] != channel.row_shape:
        raise RunError(
            f"append: channel {channel.name!r} must have shape {expected}, got {arr.shape}"
        )
    target = channel.np_dtype
    if arr.size == 0:
        return arr.astype(target)  # nothing to lose; an empty list comes in as float64
    if not np.can_cast(arr.dtype, target, casting="same_kind"):
        raise RunError(f"append: channel {channel.name!r} holds {target}, cannot store {arr.dtype}")
    if target.kind in "iu" and arr.dtype.kind in "iu" and arr.size:
        info = np.iinfo(target)
        lo, hi = int(arr.min()), int(arr.max())
        if lo < info.min or hi > info.max:
            raise RunError(
                f"append: channel {channel.name!r} ({target}) cannot hold values in [{lo}, {hi}]"
            )
    return np.array(arr, dtype=target, copy=True)  # the caller may reuse its buffer


def _float_array(what: str, values: npt.ArrayLike) -> np.ndarray:
    arr = np.asarray(values)
    if arr.size and arr.dtype.kind not in "iuf":
        raise RunError(f"append_frames: {what} must be numeric, got {arr.dtype}")
    return arr.astype(np.float64, copy=False)


def _create_channels(h5: h5py.File, group: str, channels: tuple[Channel, ...]) -> None:
    """One growable, chunked dataset per channel under ``/<group>``, with its unit."""
    parent = _create_group(h5, group)
    for c in channels:
        ds = parent.create_dataset(
            c.name,
            shape=(0, *c.row_shape),
            maxshape=(None, *c.row_shape),
            chunks=(SAMPLE_CHUNK_ROWS, *c.row_shape),
            dtype=c.np_dtype,
            track_times=False,
        )
        ds.attrs["unit"] = c.unit


def _datasets(h5: h5py.File, group: str, channels: tuple[Channel, ...]) -> dict[str, h5py.Dataset]:
    return {c.name: h5[group][c.name] for c in channels}


def _write_rows(
    datasets: dict[str, h5py.Dataset], blocks: list[dict[str, np.ndarray]], start: int
) -> int:
    """Append the blocks' rows to every dataset from row ``start``; the new row count.
    If a write fails (a full disk), every dataset is cut back to ``start`` rows first."""
    n = 0
    try:
        for name, ds in datasets.items():
            data = np.concatenate([b[name] for b in blocks], axis=0)
            n = data.shape[0]
            ds.resize(start + n, axis=0)
            ds[start:] = data
    except BaseException:
        for ds in datasets.values():
            with contextlib.suppress(Exception):
                ds.resize(start, axis=0)
        raise
    return start + n


def _create_group(parent: h5py.Group, name: str) -> h5py.Group:
    """Create a group without object timestamps, so the file bytes are reproducible."""
    gcpl = h5py.h5p.create(h5py.h5p.GROUP_CREATE)
    gcpl.set_obj_track_times(False)
    gid = h5py.h5g.create(parent.id, name.encode("utf-8"), gcpl=gcpl)
    return h5py.Group(gid)


def _write_atomic(path: Path, data: bytes, *, fsync_dir: bool) -> None:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``; the
    temporary file does not outlive a failed write."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    if fsync_dir and hasattr(os, "O_DIRECTORY"):
        fd = os.open(path.parent, os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

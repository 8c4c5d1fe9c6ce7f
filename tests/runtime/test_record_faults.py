"""Tests of a record under strain: a full disk, a failed write, a reader between flushes."""

from __future__ import annotations

import resource
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from micropush.errors import RecordError
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_signals, read_summary, read_truth
from micropush.report.check import record_problems
from micropush.resources import builtin_file
from micropush.runtime import recorder as recorder_module
from micropush.runtime.recorder import DISK_RESERVE_BYTES, Channel, Recorder
from micropush.runtime.session import run_experiment

PUSH_ONCE = builtin_file("experiments", "push_once")
CHANNELS = [Channel("t", "s"), Channel("force", "N")]


def _block(start: int, n: int) -> dict[str, np.ndarray]:
    t = np.arange(start, start + n) / 1e4
    return {"t": t, "force": np.sin(t)}


def test_committed_counts_the_rows_every_channel_holds(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "run", CHANNELS, None, flush_interval_s=0.01)
    rec.append(_block(0, 150), 0.015)  # flushed
    rec.append(_block(150, 30), 0.018)  # waiting in memory
    with h5py.File(rec.signals_path, "r", swmr=True) as f:
        assert list(f["committed"][()]) == [150, 0, 0]
        assert len(f["samples/t"]) == len(f["samples/force"]) == 150
    rec.close()
    with h5py.File(rec.signals_path, "r") as f:
        assert list(f["committed"][()]) == [180, 0, 0]


def test_readers_take_the_committed_rows_of_a_file_caught_between_two_writes(
    tmp_path: Path,
) -> None:
    rec = Recorder(tmp_path / "run", CHANNELS, None, flush_interval_s=0.01)
    rec.append(_block(0, 100), 0.01)
    rec.close()
    with h5py.File(rec.signals_path, "a") as f:  # one channel grown, the other not yet
        f["samples/t"].resize(160, axis=0)
    signals = read_signals(tmp_path / "run")
    assert {k: len(v) for k, v in signals.items()} == {"t": 100, "force": 100}
    with h5py.File(rec.signals_path, "a") as f:  # a file from before the count existed
        del f["committed"]
    signals = read_signals(tmp_path / "run")
    assert {k: len(v) for k, v in signals.items()} == {"t": 100, "force": 100}


def test_a_failed_write_rolls_every_channel_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(recorder_module, "_UNCLEAN", [])  # this test's broken file only
    rec = Recorder(tmp_path / "run", CHANNELS, None, flush_interval_s=1.0)
    rec.append(_block(0, 100), 0.01)
    rec.flush()
    ds = rec._sample_ds["force"]
    real = type(ds).__setitem__

    def fail_on_force(self: h5py.Dataset, key: object, value: object) -> None:
        if self.name == "/samples/force":
            raise OSError(28, "No space left on device")
        real(self, key, value)

    pytest.MonkeyPatch().setattr(type(ds), "__setitem__", fail_on_force)
    try:
        rec.append(_block(100, 50), 0.02)
        with pytest.raises(RecordError, match=r"cannot write signals\.h5: No space left"):
            rec.flush()
    finally:
        pytest.MonkeyPatch().setattr(type(ds), "__setitem__", real)
    rec.close()
    assert recorder_module.left_unclean() == [rec.signals_path]
    with h5py.File(rec.signals_path, "r", swmr=True) as f:
        assert len(f["samples/t"]) == len(f["samples/force"]) == 100


def test_the_recorder_stops_short_of_a_full_disk_and_the_summary_still_fits(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert PUSH_ONCE is not None
    room = {"bytes": 10**12}
    monkeypatch.setattr(recorder_module, "_free_bytes", lambda _path: room["bytes"])
    calls = {"n": 0}

    def filling(_t: float, _path: str) -> None:
        calls["n"] += 1
        if calls["n"] == 20:
            room["bytes"] = DISK_RESERVE_BYTES + 1000

    result = run_experiment(
        load_experiment(PUSH_ONCE),
        resolve_profile("simulated"),
        resolve_macro,
        out_dir=tmp_path / "run",
        on_block=filling,
    )
    run = result.run_dir
    assert result.record_error == ""
    s = read_summary(run)
    assert s.status == "aborted"
    assert s.reason.startswith("the run record failed: cannot write signals.h5: No space left")
    assert record_problems(run) == []  # the file closed cleanly, and says what it holds
    assert 0 < s.samples == len(read_signals(run)["t"]) == len(read_truth(run)["force_true"])
    assert run / "signals.h5" not in recorder_module.left_unclean()


def test_a_temporary_file_does_not_outlive_a_failed_atomic_write(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(*_args: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(recorder_module.os, "replace", refuse)
    with pytest.raises(OSError):
        recorder_module._write_atomic(tmp_path / "x.json", b"{}", fsync_dir=False)
    assert list(tmp_path.iterdir()) == []


def _limited(size: int) -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))


@pytest.mark.parametrize("size", [40_000, 700_000])
def test_a_write_that_fails_inside_hdf5_aborts_cleanly_without_a_crash(
    tmp_path: Path, size: int
) -> None:
    # A file-size limit makes HDF5's own write fail, as a disk filled by another
    # process would: no traceback, exit 1, a clear reason. The kernels are compiled and
    # cached first, without the limit, whatever ran before: numba's cache is files too.
    def run(out: Path, limit: int | None) -> subprocess.CompletedProcess[str]:
        command = [sys.executable, "-m", "micropush", "run", str(PUSH_ONCE), "--out", str(out)]
        return subprocess.run(
            [*command, "--no-progress"],
            capture_output=True,
            text=True,
            preexec_fn=None if limit is None else (lambda: _limited(limit)),
            timeout=300,
        )

    warm = run(tmp_path / "warm", None)
    assert warm.returncode == 0, warm.stderr
    out = tmp_path / "run"
    proc = run(out, size)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    s = read_summary(out)
    assert s.status == "aborted"
    assert s.reason == "the run record failed: cannot write signals.h5: File too large"
    assert "File too large" in proc.stdout
    signals = read_signals(out)
    assert len(set(map(len, signals.values()))) == 1

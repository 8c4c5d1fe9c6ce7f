"""Tests of the run recorder: round trip, flush cadence, crash safety, determinism, errors."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import yaml

from micropush import __version__
from micropush.errors import RunError
from micropush.record import (
    compare_runs,
    open_signals,
    read_events,
    read_frames,
    read_signals,
    read_summary,
    read_transitions,
    read_truth,
)
from micropush.runtime.recorder import SAMPLE_CHUNK_ROWS, Channel, Recorder

RATE_HZ = 10_000.0
BLOCK = 100  # rows per block: 0.01 s at 10 kHz

CHANNELS = [
    Channel("t", "s"),
    Channel("force", "N"),
    Channel("force_true", "N"),
    Channel("stage", "m", width=2),
    Channel("stage_actual", "m", width=2),
    Channel("pose_true", "m,m,rad", width=3),
    Channel("contact", "", np.int8),
]


def make_block(i: int, n: int = BLOCK) -> dict[str, np.ndarray]:
    """Block ``i`` of a synthetic run: n rows at 10 kHz, deterministic values."""
    t = (np.arange(n) + i * n) / RATE_HZ
    return {
        "t": t,
        "force": 2e-6 * np.sin(40 * t),
        "force_true": 2e-6 * np.sin(40 * t + 0.1),
        "stage": np.column_stack([1e-4 * t, -1e-4 * t]),
        "stage_actual": np.column_stack([1e-4 * t + 1e-9, -1e-4 * t]),
        "pose_true": np.column_stack([t, 2 * t, np.zeros(n)]) * 1e-6,
        "contact": (np.sin(40 * t) > 0).astype(np.int8),
    }


def block_end(i: int, n: int = BLOCK) -> float:
    """Run time at the end of block ``i``, in s."""
    return (i + 1) * n / RATE_HZ


def summary_dict(**overrides: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "status": "succeeded",
        "reason": "goal reached",
        "seed": 7,
        "virtual_time_s": 0.2,
        "wall_time_s": time.perf_counter(),
        "final_pose": {"x_um": 1.0, "y_um": 2.0, "theta_deg": 3.0},
        "goal": {"x_um": 1.0, "y_um": 2.0, "theta_deg": 3.5},
        "error": {"position_um": 0.0, "angle_deg": 0.5},
        "max_force_uN": np.float64(5.8),
        "force_limit_uN": 20.0,
        "events": {"contact": 2},
        "experiment": "001-push",
        "profile": "sim-default",
    }
    data.update(overrides)
    return data


def record_run(run_dir: Path, blocks: int = 20, *, deterministic: bool = True) -> Path:
    """A complete synthetic run written to ``run_dir``."""
    with Recorder(run_dir, CHANNELS, 4, sample_rate_Hz=RATE_HZ, deterministic=deterministic) as rec:
        rec.write_resolved(
            {"name": "001-push", "speed_m_per_s": 1e-5, "goal": (1e-6, 2e-6, 0.06)},
            {"name": "sim-default", "stiffness_N_per_m": np.float64(8.0)},
        )
        rec.transition({"t": 0.0, "source": "idle", "dest": "approach", "trigger": "start"})
        for i in range(blocks):
            rec.append(make_block(i), block_end(i))
            if i % 5 == 0:
                rec.event(
                    {"kind": "contact", "t": np.float64(block_end(i)), "wall_time_s": time.time()}
                )
                square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float) * 5e-4
                rec.append_frames(block_end(i), square, [0.0, 0.0, 0.01 * i])
        rec.transition({"t": block_end(blocks - 1), "source": "approach", "dest": "done"})
        rec.finish(summary_dict())
    return run_dir


# --------------------------------------------------------------------------- round trip


def test_round_trip(tmp_path: Path) -> None:
    run = record_run(tmp_path / "run", blocks=10, deterministic=False)

    signals = read_signals(run)
    assert set(signals) == {c.name for c in CHANNELS}
    for name in signals:
        expected = np.concatenate([make_block(i)[name] for i in range(10)])
        np.testing.assert_array_equal(signals[name], expected)
    assert signals["contact"].dtype == np.int8
    assert signals["stage"].shape == (10 * BLOCK, 2)
    assert signals["pose_true"].shape == (10 * BLOCK, 3)

    with h5py.File(run / "signals.h5", "r") as f:
        assert f.attrs["sample_rate_Hz"] == RATE_HZ
        assert f.attrs["micropush_version"] == __version__
        assert "created" in f.attrs
        assert f["samples/force"].attrs["unit"] == "N"
        assert f["samples/pose_true"].attrs["unit"] == "m,m,rad"
        assert f["samples/force"].chunks == (SAMPLE_CHUNK_ROWS,)
        assert f["samples/stage"].chunks == (SAMPLE_CHUNK_ROWS, 2)
        assert f["samples/force"].compression is None
        assert f["samples/force"].maxshape == (None,)
        assert f["frames/vertices"].attrs["unit"] == "m"

    frames = read_frames(run)
    assert frames["t"].shape == (2,)
    assert frames["vertices"].shape == (2, 4, 2)
    assert frames["pose"].shape == (2, 3)
    np.testing.assert_array_equal(frames["pose"][:, 2], [0.0, 0.05])

    events = read_events(run)
    assert [e["kind"] for e in events] == ["contact", "contact"]
    assert isinstance(events[0]["t"], float)
    transitions = read_transitions(run)
    assert [t["dest"] for t in transitions] == ["approach", "done"]

    experiment_text = (run / "experiment.yaml").read_text()
    assert experiment_text.startswith("#") and "SI" in experiment_text.splitlines()[0]
    experiment = yaml.safe_load(experiment_text)
    assert experiment == {"name": "001-push", "speed_m_per_s": 1e-5, "goal": [1e-6, 2e-6, 0.06]}
    assert yaml.safe_load((run / "profile.yaml").read_text())["stiffness_N_per_m"] == 8.0

    summary = read_summary(run)
    assert summary.status == "succeeded"
    assert summary.samples == 10 * BLOCK  # filled in by the recorder
    assert summary.frames == 2
    assert summary.micropush_version == __version__
    assert not list(run.glob(".*.tmp"))


def test_width_one_column_and_bool_are_accepted(tmp_path: Path) -> None:
    chans = [Channel("force", "N"), Channel("contact", "", np.int8)]
    with Recorder(tmp_path / "run", chans, None) as rec:
        rec.append({"force": [[1.0], [2.0]], "contact": [True, False]}, 0.0)
        rec.append({"force": np.empty(0), "contact": []}, 0.0)
        with pytest.raises(RunError, match="no outlines"):
            rec.append_frames(0.0, np.zeros((3, 2)), [0, 0, 0])
        rec.append_frames([0.0, 0.1], None, np.zeros((2, 3)))
    signals = read_signals(tmp_path / "run")
    np.testing.assert_array_equal(signals["force"], [1.0, 2.0])
    np.testing.assert_array_equal(signals["contact"], np.array([1, 0], dtype=np.int8))
    frames = read_frames(tmp_path / "run")
    assert set(frames) == {"t", "pose"}
    assert frames["t"].shape == (2,)


def test_json_lines_convert_numpy_and_nan(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run", CHANNELS[:1], None) as rec:
        rec.event(
            {
                "i": np.int16(3),
                "ok": np.bool_(True),
                "v": np.arange(3.0),
                "pair": (1, 2),
                "nan": math.nan,
                "inf": np.float32("inf"),
                "path": Path("/x/y"),
                "nested": {"µ": np.float32(0.5)},
            }
        )
    line = (tmp_path / "run" / "events.jsonl").read_text(encoding="utf-8")
    assert line.endswith("\n") and line.count("\n") == 1
    assert "NaN" not in line and "Infinity" not in line  # strict JSON
    assert json.loads(line) == {
        "i": 3,
        "ok": True,
        "v": [0.0, 1.0, 2.0],
        "pair": [1, 2],
        "nan": None,
        "inf": None,
        "path": "/x/y",
        "nested": {"µ": 0.5},
    }


# --------------------------------------------------------------------------- flushing


def test_flush_cadence_follows_run_time(tmp_path: Path) -> None:
    flushed_at: list[float] = []
    rec = Recorder(tmp_path / "run", CHANNELS, None, 0.1, on_flush=flushed_at.append)
    assert rec.flush_count == 1  # the file is flushed once on creation
    run_time = 0.0
    for i in range(35):  # 0.35 s of run time in 0.01 s steps, accumulated (so inexact)
        run_time += 0.01
        rec.append(make_block(i), run_time)
    assert len(flushed_at) == 3
    np.testing.assert_allclose(flushed_at, [0.1, 0.2, 0.3], atol=1e-9)
    # Many tiny blocks in little run time do not flush.
    for i in range(35, 45):
        rec.append(make_block(i, n=1), run_time + 1e-4 * (i - 34))
    assert len(flushed_at) == 3
    count = rec.flush_count
    rec.close()
    assert rec.flush_count == count + 1  # and once on close
    rec.close()  # idempotent
    assert rec.flush_count == count + 1


def test_zero_interval_flushes_every_append(tmp_path: Path) -> None:
    flushed_at: list[float] = []
    with Recorder(tmp_path / "run", CHANNELS, None, 0.0, on_flush=flushed_at.append) as rec:
        for i in range(3):
            rec.append(make_block(i), block_end(i))
    assert len(flushed_at) == 3


_READER = textwrap.dedent(
    """
    import sys
    from micropush.record import read_signals
    print(read_signals(sys.argv[1])["force"].shape[0])
    """
)


def _rows_seen_by_other_process(run_dir: Path) -> int:
    out = subprocess.run(
        [sys.executable, "-c", _READER, str(run_dir)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return int(out.stdout.strip())


def test_flushed_rows_are_visible_to_a_live_reader(tmp_path: Path) -> None:
    run = tmp_path / "run"
    with Recorder(run, CHANNELS, 4, 0.1) as rec:
        assert _rows_seen_by_other_process(run) == 0  # readable right after creation
        for i in range(10):  # exactly 0.1 s of run time
            rec.append(make_block(i), block_end(i))
        assert rec.flush_count == 2
        assert _rows_seen_by_other_process(run) == 10 * BLOCK
        # An in-process SWMR reader sees the same, and more after a refresh.
        with open_signals(run) as f:
            ds = f["samples/force"]
            assert ds.shape == (10 * BLOCK,)
            for i in range(10, 20):
                rec.append(make_block(i), block_end(i))
            ds.refresh()
            assert ds.shape == (20 * BLOCK,)
            np.testing.assert_array_equal(ds[-BLOCK:], make_block(19)["force"])


# --------------------------------------------------------------------------- crash safety

_WRITER = textwrap.dedent(
    """
    import os, sys
    import numpy as np
    from micropush.runtime.recorder import Channel, Recorder

    run_dir, mode = sys.argv[1], sys.argv[2]
    rate, n = 10_000.0, 100
    chans = [Channel("t", "s"), Channel("force", "N"), Channel("stage", "m", width=2)]

    def report(run_time_s):
        print(f"flushed {rec.samples}", flush=True)

    rec = Recorder(run_dir, chans, None, 0.1, on_flush=report)
    i = 0
    while True:
        t = (np.arange(n) + i * n) / rate
        rec.append({"t": t, "force": np.cos(t), "stage": np.column_stack([t, -t])},
                   (i + 1) * n / rate)
        rec.event({"kind": "block", "i": i})
        i += 1
        if mode == "exit" and i == 25:  # 0.25 s: last flush at 0.2 s, 50 rows unflushed
            os._exit(1)
    """
)


def _check_prefix(run_dir: Path, at_least: int) -> None:
    signals = read_signals(run_dir)
    rows = signals["t"].shape[0]
    assert rows >= at_least
    t = np.arange(rows) / 10_000.0
    np.testing.assert_array_equal(signals["t"], t)
    np.testing.assert_array_equal(signals["force"], np.cos(t))
    np.testing.assert_array_equal(signals["stage"], np.column_stack([t, -t]))


def test_process_exit_without_close_keeps_flushed_rows(tmp_path: Path) -> None:
    run = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-c", _WRITER, str(run), "exit"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1, proc.stderr
    flushed = [int(line.split()[1]) for line in proc.stdout.splitlines()]
    assert flushed[-1] == 20 * BLOCK
    _check_prefix(run, flushed[-1])
    events = read_events(run)
    assert [e["i"] for e in events] == list(range(25))  # every line was flushed
    assert not (run / "summary.json").exists()


def test_sigkill_mid_run_keeps_flushed_rows(tmp_path: Path) -> None:
    run = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(run), "forever"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    last_flushed = 0
    try:
        assert proc.stdout is not None
        for _ in range(8):  # wait for some flushes, then kill without warning
            line = proc.stdout.readline()
            assert line.startswith("flushed"), proc.stderr.read() if proc.stderr else line
            last_flushed = int(line.split()[1])
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
        if proc.stdout is not None:
            proc.stdout.close()
        if proc.stderr is not None:
            proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    assert last_flushed >= 8 * 10 * BLOCK - 10 * BLOCK
    _check_prefix(run, last_flushed)
    events = read_events(run)  # a line cut short by the kill would be skipped
    assert [e["i"] for e in events] == list(range(len(events)))
    # The block that triggered the last flush may not have logged its event yet.
    assert len(events) >= last_flushed // BLOCK - 1


def test_exception_in_with_block_still_closes(tmp_path: Path) -> None:
    run = tmp_path / "run"
    rec = Recorder(run, CHANNELS, None, flush_interval_s=10.0)
    with pytest.raises(ZeroDivisionError), rec:
        rec.append(make_block(0), block_end(0))  # not yet flushed (interval 10 s)
        _ = 1 / 0
    assert rec.closed
    # Closed properly: a plain (non-SWMR) open works and holds the rows.
    with h5py.File(run / "signals.h5", "r") as f:
        assert f["samples/force"].shape == (BLOCK,)
    assert not (run / "summary.json").exists()


# --------------------------------------------------------------------------- determinism


def test_identical_recordings_are_identical(tmp_path: Path) -> None:
    a = record_run(tmp_path / "a")
    b = record_run(tmp_path / "b")
    assert compare_runs(a, b) == []
    # wall_time_s differs in summary and events, yet nothing else does:
    assert read_summary(a).wall_time_s != read_summary(b).wall_time_s
    with h5py.File(a / "signals.h5", "r") as fa, h5py.File(b / "signals.h5", "r") as fb:
        assert "created" not in fa.attrs
        assert set(fa["samples"]) == set(fb["samples"])
        for name in fa["samples"]:
            x, y = fa["samples"][name][()], fb["samples"][name][()]
            assert x.dtype == y.dtype
            assert x.tobytes() == y.tobytes()
    # With deterministic=True the whole file is byte-identical.
    assert (a / "signals.h5").read_bytes() == (b / "signals.h5").read_bytes()


def test_created_attribute_does_not_count_as_a_difference(tmp_path: Path) -> None:
    a = record_run(tmp_path / "a", deterministic=False)
    b = record_run(tmp_path / "b", deterministic=False)
    assert compare_runs(a, b) == []


# --------------------------------------------------------------------------- bad input


def test_missing_channel_is_an_error(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run", CHANNELS, None) as rec:
        block = make_block(0)
        del block["force_true"]
        with pytest.raises(RunError, match=r"missing channel.*force_true"):
            rec.append(block, 0.01)
        assert rec.samples == 0


def test_unknown_channel_is_an_error(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run", CHANNELS, None) as rec:
        block = make_block(0)
        block["torque"] = np.zeros(BLOCK)
        with pytest.raises(RunError, match=r"unknown channel.*torque"):
            rec.append(block, 0.01)


def test_length_mismatch_is_an_error(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run", CHANNELS, None) as rec:
        block = make_block(0)
        block["force"] = block["force"][:-1]
        with pytest.raises(RunError, match=r"different numbers of rows.*force=99"):
            rec.append(block, 0.01)
        assert rec.samples == 0
    assert read_signals(tmp_path / "run")["t"].shape == (0,)


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("stage", np.zeros(BLOCK), r"'stage' must have shape \(n, 2\)"),
        ("force", np.zeros((BLOCK, 2)), r"'force' must have shape \(n,\)"),
        ("contact", np.full(BLOCK, 0.5), "cannot store float64"),
        ("contact", np.full(BLOCK, 300), "cannot hold values"),
        ("force", np.array(["x"] * BLOCK), "cannot store"),
    ],
)
def test_bad_channel_values(tmp_path: Path, name: str, value: np.ndarray, message: str) -> None:
    with Recorder(tmp_path / "run", CHANNELS, None) as rec:
        block = make_block(0)
        block[name] = value
        with pytest.raises(RunError, match=message):
            rec.append(block, 0.01)


def test_run_time_must_not_go_backwards(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run", CHANNELS, None) as rec:
        rec.append(make_block(0), 0.02)
        with pytest.raises(RunError, match="backwards"):
            rec.append(make_block(1), 0.01)
        with pytest.raises(RunError, match="finite"):
            rec.append(make_block(1), math.nan)


def test_bad_frames(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run", CHANNELS, 4) as rec:
        with pytest.raises(RunError, match="vertices required"):
            rec.append_frames(0.0, None, [0, 0, 0])
        with pytest.raises(RunError, match=r"vertices must have shape \(1, 4, 2\)"):
            rec.append_frames(0.0, np.zeros((5, 2)), [0, 0, 0])
        with pytest.raises(RunError, match=r"pose must have shape \(2, 3\)"):
            rec.append_frames([0.0, 1.0], np.zeros((2, 4, 2)), [0, 0, 0])
        assert rec.frames == 0


def test_bad_json_record(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run", CHANNELS, None) as rec:
        with pytest.raises(RunError, match=r"event\.obj: object value"):
            rec.event({"obj": object()})
        with pytest.raises(RunError, match="not a string"):
            rec.transition({1: "x"})
        with pytest.raises(RunError, match="must be a mapping"):
            rec.event(["not", "a", "mapping"])  # type: ignore[arg-type]
    assert (tmp_path / "run" / "events.jsonl").read_text() == ""


def test_bad_construction(tmp_path: Path) -> None:
    with pytest.raises(RunError, match="given twice"):
        Recorder(tmp_path / "a", [Channel("t", "s"), Channel("t", "s")], None)
    with pytest.raises(RunError, match="at least one channel"):
        Recorder(tmp_path / "b", [], None)
    with pytest.raises(RunError, match="frame_vertices"):
        Recorder(tmp_path / "c", CHANNELS, 0)
    with pytest.raises(RunError, match="flush_interval_s"):
        Recorder(tmp_path / "d", CHANNELS, None, -1.0)
    with pytest.raises(RunError, match="no '/'"):
        Channel("a/b", "m")
    with pytest.raises(RunError, match="width"):
        Channel("a", "m", width=0)
    with pytest.raises(RunError, match="dtype"):
        Channel("a", "m", dtype=np.str_)


def test_refuses_to_overwrite_a_run(tmp_path: Path) -> None:
    run = record_run(tmp_path / "run", blocks=2)
    with pytest.raises(RunError, match="already holds a run record"):
        Recorder(run, CHANNELS, None)
    assert read_summary(run).samples == 2 * BLOCK  # untouched


def test_use_after_close_and_finish(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "run", CHANNELS, None)
    rec.finish(summary_dict())
    with pytest.raises(RunError, match="twice"):
        rec.finish(summary_dict())
    with pytest.raises(RunError, match="closed"):
        rec.append(make_block(0), 0.01)
    with pytest.raises(RunError, match="closed"):
        rec.event({"kind": "late"})
    rec.close()  # still fine


def test_invalid_summary_closes_and_writes_nothing(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "run", CHANNELS, None)
    rec.append(make_block(0), 0.01)
    with pytest.raises(RunError, match="invalid run summary"):
        rec.finish(summary_dict(status="done", colour="red"))
    assert rec.closed
    assert not (tmp_path / "run" / "summary.json").exists()
    assert read_signals(tmp_path / "run")["t"].shape == (BLOCK,)


def test_caller_may_reuse_its_buffers(tmp_path: Path) -> None:
    buf = make_block(0)
    with Recorder(tmp_path / "run", CHANNELS, 4, flush_interval_s=10.0) as rec:
        rec.append(buf, 0.01)
        for array in buf.values():
            array[...] = 0
        square = np.ones((4, 2))
        rec.append_frames(0.01, square, np.ones(3))
        square[...] = 0
    signals = read_signals(tmp_path / "run")
    for name, expected in make_block(0).items():
        np.testing.assert_array_equal(signals[name], expected)
    np.testing.assert_array_equal(read_frames(tmp_path / "run")["vertices"], np.ones((1, 4, 2)))


def test_long_interval_still_writes_everything_on_close(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run", CHANNELS, None, flush_interval_s=100.0) as rec:
        for i in range(50):  # 5000 rows: more than one chunk waits between flushes
            rec.append(make_block(i), block_end(i))
        assert rec.flush_count == 1
    expected = np.concatenate([make_block(i)["stage"] for i in range(50)])
    np.testing.assert_array_equal(read_signals(tmp_path / "run")["stage"], expected)


def test_truth_goes_to_its_own_group_in_step_with_the_samples(tmp_path: Path) -> None:
    truth_channels = [Channel("force_true", "N"), Channel("pose_workpiece", "m,m,rad", width=3)]
    rec = Recorder(
        tmp_path / "run",
        CHANNELS,
        frame_vertices=4,
        flush_interval_s=0.0,
        truth_channels=truth_channels,
    )
    for i in range(3):
        n = BLOCK
        rec.append_truth({"force_true": np.full(n, float(i)), "pose_workpiece": np.zeros((n, 3))})
        rec.append(make_block(i), block_end(i))
        with h5py.File(tmp_path / "run" / "signals.h5", "r", swmr=True) as f:
            # a reader never sees the truth and the samples at different lengths
            assert f["truth/force_true"].shape[0] == f["samples/t"].shape[0] == (i + 1) * n
            assert f["truth/force_true"].attrs["unit"] == "N"
    with pytest.raises(RunError, match="missing channel"):
        rec.append_truth({"force_true": np.zeros(3)})
    rec.close()
    truth = read_truth(tmp_path / "run")
    assert set(truth) == {"force_true", "pose_workpiece"} and truth["force_true"][-1] == 2.0
    bare = Recorder(tmp_path / "bare", CHANNELS, frame_vertices=4)
    with pytest.raises(RunError, match="no truth channels"):
        bare.append_truth({"force_true": np.zeros(3)})
    bare.close()
    assert read_truth(tmp_path / "bare") == {}

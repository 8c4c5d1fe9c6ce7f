"""Tests of ``micropush plot``: the PNG files, what the figures show, bad run directories."""

from __future__ import annotations

import contextlib
import io
import shutil
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from matplotlib.image import imread
from matplotlib.patches import Polygon
from matplotlib.text import Text
from PIL import Image
from repo_paths import REPO

from micropush.cli import main
from micropush.report.plot import (
    FORCE_FILE,
    PATH_FILE,
    POSE_FILE,
    RunRecord,
    StateSpan,
    envelope,
    force_figure,
    load_run,
    path_figure,
    pose_figure,
    state_spans,
)

ROOT = REPO.root
PUSH_ONCE = ROOT / "experiments" / "push_once.yaml"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PLOTS = (FORCE_FILE, PATH_FILE, POSE_FILE)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh push_once run on the simulator (about two seconds of run time)."""
    out = tmp_path_factory.mktemp("plot") / "run"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        status = main(["run", str(PUSH_ONCE), "--out", str(out), "--no-progress"])
    assert status == 0
    return out


@pytest.fixture(scope="module")
def run(run_dir: Path) -> RunRecord:
    return load_run(run_dir)


def texts(fig: object) -> list[str]:
    return [t.get_text().strip() for t in fig.findobj(Text)]  # type: ignore[attr-defined]


# --------------------------------------------------------------------------- command


def check_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    assert path.stat().st_size > 20_000, f"{path} is suspiciously small"
    with Image.open(path) as image:
        image.verify()
    with Image.open(path) as image:
        width, height = image.size
    assert width >= 800 and height >= 600
    pixels = imread(path)
    assert pixels.shape[:2] == (height, width)
    assert pixels.std() > 0.02, f"{path} is nearly blank"


def test_plot_writes_the_three_pngs_into_the_run_directory(
    run_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name in PLOTS:
        (run_dir / name).unlink(missing_ok=True)
    assert main(["plot", str(run_dir)]) == 0
    out, err = capsys.readouterr()
    assert out.splitlines() == [str(run_dir / name) for name in PLOTS]
    assert err == ""
    for name in PLOTS:
        check_png(run_dir / name)


def test_plot_out_writes_elsewhere_and_creates_the_directory(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "figures" / "push"
    assert main(["plot", str(run_dir), "--out", str(target)]) == 0
    out, _ = capsys.readouterr()
    assert len(out.splitlines()) == 3
    assert sorted(p.name for p in target.iterdir()) == sorted(PLOTS)
    for name in PLOTS:
        check_png(target / name)


@pytest.mark.parametrize("kind", ["empty", "missing", "no_signals"])
def test_not_a_run_directory_is_a_one_line_config_error(
    kind: str, run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad"
    if kind == "empty":
        bad.mkdir()
    elif kind == "no_signals":
        bad.mkdir()
        shutil.copy(run_dir / "summary.json", bad / "summary.json")
    assert main(["plot", str(bad)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"{bad}:") and "not a run directory" in lines[0]
    if kind == "no_signals":
        assert "signals.h5" in lines[0] and "summary.json" not in lines[0]
    assert not (bad / FORCE_FILE).exists()


def test_a_crashed_run_is_plotted_up_to_its_last_flush_and_says_so(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    crashed = tmp_path / "crashed"
    shutil.copytree(run_dir, crashed)
    (crashed / "summary.json").unlink()
    for name in PLOTS:
        (crashed / name).unlink(missing_ok=True)
    assert main(["plot", str(crashed)]) == 0
    out, err = capsys.readouterr()
    assert err.strip() == (
        f"notice: {crashed} has no summary.json: the run crashed or is still going; "
        "plotting its record up to the last flush"
    )
    assert out.split() == [str(crashed / name) for name in PLOTS]
    record = load_run(crashed)
    assert record.summary.reason.startswith("crashed: no summary.json")
    assert record.summary.experiment == "push_once" and record.summary.seed == 1
    assert record.summary.force_limit_uN == pytest.approx(20.0)
    title = force_figure(record)._suptitle.get_text()  # type: ignore[union-attr]
    assert "crashed" in title
    for name in PLOTS:
        check_png(crashed / name)


def test_a_signal_in_an_unexpected_unit_is_refused(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    with h5py.File(copy / "signals.h5", "r+") as f:
        f["samples/force"].attrs["unit"] = "uN"
    assert main(["plot", str(copy)]) == 1
    _, err = capsys.readouterr()
    assert "/samples/force" in err and "'uN'" in err and "Traceback" not in err


# --------------------------------------------------------------------------- force


def test_force_figure_names_every_event_and_state(run: RunRecord) -> None:
    fig = force_figure(run)
    labels = texts(fig)
    assert "contact" in labels  # the contact detector's event (detector = type: named once)
    assert labels.count("tare") >= 3 + 1  # three tare events and the tare state
    for state in ("approach", "push", "retract"):
        assert state in labels, state
    title = fig._suptitle.get_text()  # type: ignore[union-attr]
    assert "push_once" in title and "succeeded" in title and run.summary.reason in title


def test_force_axis_fits_the_signal_and_notes_a_far_force_limit(run: RunRecord) -> None:
    (ax,) = [a for a in force_figure(run).axes if a.get_ylabel() == "force (µN)"]
    peak = float(run.truth["force_true"].max()) * 1e6
    assert run.summary.force_limit_uN > 2 * peak  # push_once: about 7 of 20 uN
    assert not [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert ax.get_ylim()[1] < 1.5 * peak  # the signal fills the panel, labels above it
    notes = [t.get_text() for t in ax.texts]
    assert any("force limit 20 µN (above the plot)" in n for n in notes), notes


def test_force_figure_draws_a_near_force_limit_and_event_lines(run: RunRecord) -> None:
    peak = float(run.truth["force_true"].max()) * 1e6
    near = replace(run, summary=run.summary.model_copy(update={"force_limit_uN": 1.2 * peak}))
    (ax,) = [a for a in force_figure(near).axes if a.get_ylabel() == "force (µN)"]
    lines = ax.get_lines()
    limit = [ln for ln in lines if ln.get_linestyle() == "--"]
    assert len(limit) == 1
    assert np.allclose(np.asarray(limit[0].get_ydata(), dtype=float), 1.2 * peak)
    event_times = sorted(float(e["t"]) for e in run.events)
    vertical = sorted(
        float(np.asarray(ln.get_xdata(), dtype=float)[0])
        for ln in lines
        if len(ln.get_xdata()) == 2 and np.ptp(np.asarray(ln.get_xdata(), dtype=float)) == 0
    )
    assert vertical == pytest.approx(event_times)
    assert ax.get_ylim()[1] > 1.2 * peak


def test_force_figure_plots_tared_measured_and_true_force_in_uN(run: RunRecord) -> None:
    (ax,) = [a for a in force_figure(run).axes if a.get_ylabel() == "force (µN)"]
    (band,) = [c for c in ax.collections if c.get_label().startswith("measured force, tared")]
    band_y = np.concatenate([p.vertices[:, 1] for p in band.get_paths()])
    # The runtime's maximum is of the tared force; the raw signal is higher by the offset.
    assert float(band_y.max()) == pytest.approx(run.summary.max_force_uN, rel=1e-9)
    assert float(run.signals["force"].max()) * 1e6 > run.summary.max_force_uN + 0.1
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    mean = lines["measured force, tared: mean"]
    true = lines["true force: range"]
    assert float(np.max(true.get_ydata())) == pytest.approx(
        float(run.truth["force_true"].max()) * 1e6
    )
    # the true contact is marked on the time axis, where the tip first touched
    (mark,) = [ln for ln in ax.get_lines() if ln.get_label() == "true contact"]
    touched = run.signals["t"][int(np.argmax(run.truth["contact"] > 0))]
    assert float(np.asarray(mark.get_xdata())[0]) == pytest.approx(touched)
    # Downsampled to pixel columns, not one point per sample.
    assert len(mean.get_xdata()) <= 2000 < run.signals["t"].size // 5
    # The mean pushing force is about 2 uN while pushing (Zesch & Fearing: 2.2 uN).
    t, y = (np.asarray(v, dtype=float) for v in mean.get_data())
    pushing = (t > 1.0) & (t < 2.0)
    assert 1.0 < float(y[pushing].mean()) < 4.0


# --------------------------------------------------------------------------- path, pose


def test_path_figure_shows_the_outline_at_start_and_end(run: RunRecord) -> None:
    fig = path_figure(run)
    ax = fig.axes[0]
    polygons = {p.get_label(): p.get_xy() for p in ax.patches if isinstance(p, Polygon)}
    start = polygons["part at start (true)"]
    end = polygons["part at end (true)"]
    # push_once: a 500 um square at the origin, pushed about 300 um along +y.
    assert start[:, 0].min() == pytest.approx(-250.0) and start[:, 0].max() == pytest.approx(250)
    assert start[:, 1].min() == pytest.approx(-250.0) and start[:, 1].max() == pytest.approx(250)
    centre = end[:-1].mean(axis=0)
    final = run.summary.final_pose_true
    assert final is not None
    assert centre == pytest.approx([final.x_um, final.y_um], abs=1e-6)
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert "stage (pusher) path" in labels and "centre of mass (true)" in labels
    stage = next(ln for ln in ax.get_lines() if ln.get_label() == "stage start")
    assert np.asarray(stage.get_ydata(), dtype=float)[0] == pytest.approx(-600.0)
    assert ax.get_aspect() == 1.0


def test_pose_figure_has_x_y_theta_and_camera_dots(run: RunRecord) -> None:
    fig = pose_figure(run)
    assert fig is not None
    panels = [a for a in fig.axes if a.get_ylabel()]
    assert [a.get_ylabel() for a in panels] == ["x (µm)", "y (µm)", "θ (deg)"]
    n_frames = len(run.frames["t"])
    for ax in panels:
        dots = [ln for ln in ax.get_lines() if ln.get_label() == "camera estimate"]
        assert len(dots) == 1 and len(dots[0].get_xdata()) == n_frames
    y_true = next(ln for ln in panels[1].get_lines() if ln.get_label() == "true")
    assert run.summary.final_pose_true is not None
    assert float(np.asarray(y_true.get_ydata())[-1]) == pytest.approx(
        run.summary.final_pose_true.y_um, abs=1e-6
    )


def test_pose_figure_is_skipped_without_the_true_pose(run: RunRecord) -> None:
    hardware_like = RunRecord(
        run_dir=run.run_dir,
        summary=run.summary,
        signals=run.signals,
        events=run.events,
        transitions=run.transitions,
        experiment=run.experiment,
    )
    assert pose_figure(hardware_like) is None
    (ax,) = [a for a in force_figure(hardware_like).axes if a.get_ylabel() == "force (µN)"]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert labels and not any(label.startswith("true force") for label in labels)
    path_labels = [ln.get_label() for ln in path_figure(hardware_like).axes[0].get_lines()]
    assert "centre of mass (true)" not in path_labels and "stage (pusher) path" in path_labels


# --------------------------------------------------------------------------- helpers


def test_envelope_keeps_single_sample_peaks() -> None:
    n = 100_000
    t = np.arange(n) * 1e-4
    y = np.sin(t)
    y[12_345] = 5.0
    y[77_777] = -4.0
    te, ye = envelope(t, y, columns=1000)
    assert len(te) <= 2000
    assert ye.max() == 5.0 and ye.min() == -4.0
    assert te[np.argmax(ye)] == t[12_345]
    assert np.all(np.diff(te) >= 0)
    assert np.isin(te, t).all() and np.array_equal(ye, y[np.searchsorted(t, te)])


def test_envelope_leaves_short_signals_alone() -> None:
    t = np.linspace(0, 1, 300)
    y = np.cos(t)
    te, ye = envelope(t, y, columns=1000)
    assert np.array_equal(te, t) and np.array_equal(ye, y)


def test_state_spans_follow_nested_machines() -> None:
    transitions = [
        {"t": 0.02, "machine": "run", "from": "tare", "to": "align"},
        {"t": 0.61, "machine": "run.align/apr", "from": "approach", "to": "push"},
        {"t": 1.01, "machine": "run.align/apr", "from": "push", "to": "retract"},
        {"t": 1.11, "machine": "run.align/apr", "from": "retract", "to": "succeeded"},
        {"t": 1.11, "machine": "run", "from": "align", "to": "succeeded"},
    ]
    assert state_spans(transitions, 0.0, 1.11) == [
        StateSpan("run", "tare", 0.0, 0.02, 0),
        StateSpan("run", "align", 0.02, 1.11, 0),
        StateSpan("run.align/apr", "approach", 0.02, 0.61, 1),
        StateSpan("run.align/apr", "push", 0.61, 1.01, 1),
        StateSpan("run.align/apr", "retract", 1.01, 1.11, 1),
    ]


def test_state_spans_of_an_aborted_run_last_to_the_end() -> None:
    transitions = [
        {"t": 0.02, "machine": "run", "from": "tare", "to": "approach"},
        {"t": 0.61, "machine": "run", "from": "approach", "to": "push"},
    ]
    spans = state_spans(transitions, 0.0, 0.7)
    assert spans[-1] == StateSpan("run", "push", 0.61, 0.7, 0)
    assert state_spans([], 0.0, 0.3, initial="tare") == [StateSpan("run", "tare", 0.0, 0.3, 0)]


def test_every_scene_object_and_the_true_obstacle_are_drawn(tmp_path: Path) -> None:
    out = tmp_path / "run"
    obstacle = ROOT / "experiments" / "push_until_obstacle.yaml"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["run", str(obstacle), "--out", str(out), "--no-progress"]) == 0
    run = load_run(out)
    ax = path_figure(run).axes[0]
    polygons = {p.get_label(): p.get_xy() for p in ax.patches if isinstance(p, Polygon)}
    ref = polygons["reference at start (true)"]
    # the hexagon of 530 um side, its flat near edge 809 - 459 = 350 um from the origin
    assert ref[:-1, 1].min() == pytest.approx(809 - 530 * np.sin(np.pi / 3), abs=0.1)
    assert np.ptp(ref[:-1, 0]) == pytest.approx(2 * 530, abs=0.1)
    assert "reference at end (true)" in polygons
    (force_ax,) = [a for a in force_figure(run).axes if a.get_ylabel() == "force (µN)"]
    (mark,) = [ln for ln in force_ax.get_lines() if ln.get_label() == "true obstacle"]
    met = run.signals["t"][int(np.argmax(run.truth["obstacle"] > 0))]
    assert float(np.asarray(mark.get_xdata())[0]) == pytest.approx(met)
    stop = next(e for e in run.events if e["type"] == "obstacle")
    assert 0 < stop["t"] - met < 0.03  # the event comes after the true contact

"""Plots of a run directory: the force trace, the path in the plane and the part's pose.

:func:`plot_run` reads a run directory (see :mod:`micropush.record.summary`) and writes

``force.png``
    measured force over time, minus the tare offset in effect (the force the runtime's
    detectors and force limit saw); in the simulator also the true force, and the true
    contact and obstacle times as marks along the time axis. Every recorded event is a
    vertical line with its name, the state-machine states are shaded spans (one row per
    machine, nested macros below their caller), the force limit is a dashed line.
``path.png``
    the stage path in the plane, with its start and end; in the simulator also the true
    outline of every part of the scene (the workpiece, a reference part) at the start
    and at the end, and the workpiece's centre-of-mass track.
``pose.png``
    simulator only: the part's true x, y and theta over time, with the camera's pose
    estimates as dots.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas, so plotting
never touches pyplot's global state or an interactive backend. Long signals are reduced
to a min/max envelope per pixel column before plotting, which keeps stick-slip peaks.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle
from matplotlib.transforms import blended_transform_factory
from numpy.typing import NDArray

from micropush.errors import ConfigError, Issue, RunError
from micropush.record import (
    SIGNALS_FILE,
    SUMMARY_FILE,
    Summary,
    committed_rows,
    open_signals,
    read_events,
    read_frames,
    read_resolved,
    read_summary,
    read_transitions,
)
from micropush.spec import ShapeSpec
from micropush.units import SI_CONTEXT

__all__ = [
    "FORCE_FILE",
    "PATH_FILE",
    "POSE_FILE",
    "RunRecord",
    "StateSpan",
    "envelope",
    "force_figure",
    "load_run",
    "onsets",
    "path_figure",
    "plot_run",
    "pose_figure",
    "state_spans",
    "tared_force",
]

FORCE_FILE = "force.png"
PATH_FILE = "path.png"
POSE_FILE = "pose.png"

#: Pixel columns the time axis is reduced to (two points, min and max, per column).
_COLUMNS = 2000
#: Output resolution, dots per inch.
_DPI = 110

#: The SI unit each channel must carry for the scale factors below to be right.
_UNITS = {
    "t": "s",
    "force": "N",
    "zero": "N",
    "stage": "m",
}
_TRUTH_UNITS = {"force_true": "N", "stage_actual": "m", "pose_workpiece": "m,m,rad"}
_FRAME_UNITS = {"t": "s", "pose": "m,m,rad"}

_UM, _UN = 1e6, 1e6  # m -> µm, N -> µN

_MEASURED = "#1f4e9a"
_MEASURED_BAND = "#a9bfe3"
_TRUE = "#d1495b"
_LIMIT = "#b00020"
_STATE_COLORS = (
    "#8ecae6",
    "#ffb703",
    "#90be6d",
    "#f4a3a8",
    "#cdb4db",
    "#a3c4bc",
    "#f9c74f",
    "#b5838d",
    "#bde0fe",
    "#e9c46a",
)
_EVENT_COLORS = ("#c1121f", "#6a4c93", "#2a9d8f", "#e76f51", "#264653", "#8338ec")
_TARE_COLOR = "#808080"


@dataclass(frozen=True)
class RunRecord:
    """Everything the plots read from one run directory.

    Attributes:
        run_dir: the run directory.
        summary: its ``summary.json``.
        signals: ``/samples`` channels, SI (force in N, positions in m, angles in rad).
        truth: ``/truth`` channels of a simulated run (empty otherwise).
        frames: ``/frames`` datasets (``t``, ``pose``, maybe ``vertices``); may be empty.
        events: the ``events.jsonl`` records.
        transitions: the ``transitions.jsonl`` records.
        experiment: the resolved experiment (``experiment.yaml``), SI strings.
    """

    run_dir: Path
    summary: Summary
    signals: dict[str, NDArray[Any]]
    truth: dict[str, NDArray[Any]] = field(default_factory=dict)
    frames: dict[str, NDArray[Any]] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    transitions: list[dict[str, Any]] = field(default_factory=list)
    experiment: dict[str, Any] = field(default_factory=dict)

    @property
    def simulated(self) -> bool:
        """Whether the record holds the simulator's truth (``/truth``)."""
        return "pose_workpiece" in self.truth

    @property
    def span(self) -> tuple[float, float]:
        """First and last sample time, s (0, 0 for an empty record)."""
        t = self.signals.get("t")
        if t is None or t.size == 0:
            return 0.0, 0.0
        return float(t[0]), float(t[-1])


@dataclass(frozen=True)
class StateSpan:
    """One stay of one state machine in one state.

    Attributes:
        machine: the machine's path as recorded (``run``, ``run.align/approach_push_retract``).
        state: the state's name.
        start: when the state was entered, s.
        end: when it was left (or the record ended), s.
        depth: nesting level of the machine: 0 for the experiment's own machine.
    """

    machine: str
    state: str
    start: float
    end: float
    depth: int


# --------------------------------------------------------------------------- reading


def load_run(run_dir: Path | str) -> RunRecord:
    """Read what the plots need from a run directory.

    Raises:
        ConfigError: ``run_dir`` is not a run directory (no ``summary.json`` or no
            ``signals.h5``).
        RunError: a file of the run is unreadable, or a channel is not in the SI unit
            the plots expect.
    """
    run_dir = Path(run_dir)
    if not (run_dir / SIGNALS_FILE).is_file():
        missing = [n for n in (SUMMARY_FILE, SIGNALS_FILE) if not (run_dir / n).is_file()]
        raise ConfigError(
            Issue(
                str(run_dir), 0, 0, "RUN_DIR", f"not a run directory: no {' and no '.join(missing)}"
            )
        )
    signals = _read_group(run_dir, "samples", _UNITS)
    if "t" not in signals or "force" not in signals:
        raise RunError(f"{run_dir / SIGNALS_FILE}: no /samples/t or /samples/force")
    truth = _read_group(run_dir, "truth", _TRUTH_UNITS)
    frames = read_frames(run_dir)
    if frames:
        _read_group(run_dir, "frames", _FRAME_UNITS)  # unit check only
    experiment, profile = read_resolved(run_dir)
    if (run_dir / SUMMARY_FILE).is_file():
        summary = read_summary(run_dir)
    else:
        summary = _crashed_summary(signals, experiment, profile)
    return RunRecord(
        run_dir=run_dir,
        summary=summary,
        signals=signals,
        truth=truth,
        frames=frames,
        events=read_events(run_dir),
        transitions=read_transitions(run_dir),
        experiment=experiment,
    )


def _crashed_summary(
    signals: dict[str, NDArray[Any]], experiment: dict[str, Any], profile: dict[str, Any]
) -> Summary:
    """A stand-in summary for a run that left none (its process died): what its record
    says, up to the last flush."""
    from micropush.units import parse_quantity

    t = signals["t"]
    end = float(t[-1]) if len(t) else 0.0
    limits = experiment.get("limits") or profile.get("limits") or {}
    try:
        limit = parse_quantity(str(limits.get("force")), "force") * 1e6
    except Exception:
        limit = math.nan
    force = signals["force"]
    finite = force[np.isfinite(force)]
    peak = float(np.max(np.abs(finite - finite[0]))) * 1e6 if finite.size else 0.0
    seed = experiment.get("seed")
    return Summary.model_construct(
        status="aborted",
        reason=f"crashed: no summary.json; the record up to its last flush, t = {end:.3f} s",
        seed=seed if isinstance(seed, int) else -1,
        virtual_time_s=end,
        wall_time_s=math.nan,
        final_pose=None,
        final_pose_true=None,
        goal=None,
        error=None,
        error_true=None,
        stops=None,
        max_force_uN=peak,
        force_limit_uN=limit,
        events={},
        experiment=str(experiment.get("name", "unknown experiment")),
        profile=str(profile.get("name", "unknown profile")),
        samples=len(t),
        frames=0,
        micropush_version="",
    )


def _read_group(run_dir: Path, group_name: str, units: dict[str, str]) -> dict[str, NDArray[Any]]:
    """Read a group of ``signals.h5``, checking the ``unit`` attribute of known datasets."""
    out: dict[str, h5py.Dataset] = {}
    with open_signals(run_dir) as f:
        group = f.get(group_name)
        if group is None:
            return out
        for name in group:
            ds = group[name]
            ds.refresh()
            unit = ds.attrs.get("unit")
            unit = unit.decode() if isinstance(unit, bytes) else unit
            if name in units and unit != units[name]:
                raise RunError(
                    f"{run_dir / SIGNALS_FILE}: /{group_name}/{name} is in {unit!r}, "
                    f"expected {units[name]!r}"
                )
            out[name] = ds
        rows = committed_rows(f, group_name)
        if rows is None:
            rows = min((len(ds) for ds in out.values()), default=0)
        return {name: np.asarray(ds[:rows]) for name, ds in out.items()}


# --------------------------------------------------------------------------- helpers


def envelope(
    t: NDArray[Any], y: NDArray[Any], columns: int = _COLUMNS
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Reduce a long signal to its minimum and maximum in each of ``columns`` bins.

    Each bin contributes its two extreme samples, in time order, so a line through the
    result draws the same envelope as the full signal at that resolution: short peaks
    (stick-slip drops, break-away) are kept, not averaged away.

    Args:
        t: sample times, shape (n,).
        y: values, shape (n,).
        columns: number of bins; signals up to ``2 * columns`` samples pass unchanged.

    Returns:
        ``(t, y)`` of at most ``2 * columns`` points.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = y.size
    if n <= 2 * columns:
        return t, y
    k = math.ceil(n / columns)
    bins = math.ceil(n / k)
    pad = bins * k - n
    blocks = np.pad(y, (0, pad), mode="edge").reshape(bins, k)
    start = np.arange(bins) * k
    lo = np.minimum(start + np.argmin(blocks, axis=1), n - 1)
    hi = np.minimum(start + np.argmax(blocks, axis=1), n - 1)
    index = np.column_stack([np.minimum(lo, hi), np.maximum(lo, hi)]).ravel()
    return t[index], y[index]


def _columns(
    t: NDArray[Any], y: NDArray[Any], columns: int = _COLUMNS
) -> tuple[NDArray[np.float64], ...] | None:
    """Per-bin centre time, minimum, maximum and mean of a long signal; None if short.

    The bins are ``ceil(n / columns)`` samples wide (the last one padded with its last
    value); a signal of at most ``2 * columns`` samples is not binned.
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    if n <= 2 * columns:
        return None
    k = math.ceil(n / columns)
    bins = math.ceil(n / k)
    blocks = np.pad(y, (0, bins * k - n), mode="edge").reshape(bins, k)
    times = np.pad(np.asarray(t, dtype=float), (0, bins * k - n), mode="edge")
    times = times.reshape(bins, k)[:, :1]
    centre = 0.5 * (times[:, 0] + times[:, -1])
    return centre, blocks.min(axis=1), blocks.max(axis=1), blocks.mean(axis=1)


def tared_force(run: RunRecord) -> NDArray[np.float64]:
    """The measured force less the tare offset in effect, N (as the force limit and the
    summary's maximum take it).

    Each ``tare`` event holds the offset it measured (``value``) and its last sample
    (``sample``); the offset applies from the next sample on. Samples before the first
    tare are left raw. (The event detectors also take out the tracked drift; the
    ``zero`` channel holds their zero.)
    """
    force = np.asarray(run.signals["force"], dtype=float).copy()
    offset = np.zeros_like(force)
    tares = sorted(
        (int(e["sample"]), float(e["value"]))
        for e in run.events
        if e.get("type") == "tare"
        and isinstance(e.get("sample"), int)
        and isinstance(e.get("value"), int | float)
    )
    for sample, value in tares:
        offset[sample + 1 :] = value
    return force - offset


def _decimate(n: int, points: int = 4 * _COLUMNS) -> NDArray[np.intp]:
    """Indices of at most about ``points`` evenly spaced samples, first and last included."""
    if n <= points:
        return np.arange(n)
    index = np.arange(0, n, math.ceil(n / points))
    return index if index[-1] == n - 1 else np.append(index, n - 1)


def state_spans(
    transitions: Sequence[dict[str, Any]],
    t_start: float,
    t_end: float,
    initial: str | None = None,
) -> list[StateSpan]:
    """The states each machine was in, from the transition records.

    Each transition ends its machine's current state at its time and starts the next.
    A machine's first state starts when the machine was started: at ``t_start`` for
    the experiment's own machine, else when its parent entered the state that runs it.
    A state still current at the end of the record (an aborted run) lasts to ``t_end``;
    a nested machine's last state lasts until its parent leaves the calling state.
    Stays of zero length (a terminal state reached at the very end) are left out.

    Args:
        transitions: ``transitions.jsonl`` records (``t``, ``machine``, ``from``, ``to``).
        t_start: first sample time, s.
        t_end: last sample time, s.
        initial: the top machine's initial state, used when no transition was recorded.
    """
    spans: list[StateSpan] = []
    current: dict[str, tuple[str, float]] = {}  # machine -> (state, since)

    def close(machine: str, until: float) -> None:
        state, since = current.pop(machine)
        if until > since:
            spans.append(StateSpan(machine, state, since, until, machine.count("/")))

    def close_children(machine: str, state: str, until: float) -> None:
        prefix = f"{machine}.{state}/"
        for child in [m for m in current if m.startswith(prefix)]:
            if child in current:
                close_children(child, current[child][0], until)
                close(child, until)

    for record in transitions:
        machine = str(record.get("machine", "run"))
        t = float(record.get("t", t_start))
        if machine not in current:
            start = _machine_start(machine, current, t_start)
            current[machine] = (str(record.get("from", "?")), start)
        state, _since = current[machine]
        close_children(machine, state, t)
        close(machine, t)
        current[machine] = (str(record.get("to", "?")), t)
    if not transitions and initial:
        current["run"] = (initial, t_start)
    for machine in sorted(current, key=lambda m: -m.count("/")):
        if machine in current:
            close(machine, t_end)
    spans.sort(key=lambda s: (s.depth, s.start))
    return spans


def _machine_start(machine: str, current: dict[str, tuple[str, float]], t_start: float) -> float:
    """When a machine first seen now was started: when its parent entered its state."""
    if "/" not in machine:
        return t_start
    caller = machine.rsplit("/", 1)[0]  # "<parent machine>.<state>"
    parent, _, state = caller.rpartition(".")
    entered = current.get(parent)
    if entered is not None and entered[0] == state:
        return entered[1]
    return t_start


def _palette(names: Iterable[str], colors: Sequence[str]) -> dict[str, str]:
    """A stable colour per name, in order of first appearance."""
    out: dict[str, str] = {}
    for name in names:
        if name not in out:
            out[name] = colors[len(out) % len(colors)]
    return out


def _event_label(event: dict[str, Any]) -> str:
    kind = str(event.get("type", "event"))
    detector = event.get("detector")
    if detector and detector != "runtime" and detector != kind:
        return f"{kind} ({detector})"
    return kind


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _title(run: RunRecord, what: str) -> str:
    s = run.summary
    return f"{s.experiment} — {what}\n{s.status}: {s.reason}  (seed {s.seed}, {s.profile})"


def _place_labels(intervals: Sequence[tuple[float, float]], rows: int) -> list[int | None]:
    """Row for each label so that labels in one row do not overlap (None: no room).

    Args:
        intervals: ``(start, end)`` of each label along the time axis.
        rows: rows available.
    """
    ends = [-math.inf] * rows
    out: list[int | None] = [None] * len(intervals)
    for i in sorted(range(len(intervals)), key=lambda i: intervals[i][0]):
        start, end = intervals[i]
        row = next((r for r in range(rows) if start >= ends[r]), None)
        if row is not None:
            ends[row] = end
        out[i] = row
    return out


# --------------------------------------------------------------------------- force


def force_figure(run: RunRecord) -> Figure:
    """The force plot: measured (and true) force, events, states and the force limit."""
    s = run.signals
    t = s["t"]
    t0, t1 = run.span
    fig = _new_figure(12, 6.4)
    fig.suptitle(_title(run, "force"), fontsize=11)
    (ax,) = _panels_with_states(fig, run, [5.0])

    # Force. A long record is drawn per pixel column: the measured force as its
    # min-max band and mean, the true force as the band's two edges (thin lines).
    peak = run.summary.max_force_uN
    name = (
        "measured force, tared"
        if any(e.get("type") == "tare" for e in run.events)
        else "measured force"
    )
    measured = tared_force(run) * _UN
    true = run.truth["force_true"] * _UN if "force_true" in run.truth else None
    shown = [measured] if true is None else [measured, true]
    cols = _columns(t, measured)
    if cols is None:
        ax.plot(t, measured, color=_MEASURED, lw=0.9, zorder=4, label=f"{name} (max {peak:.2f} µN)")
        if true is not None:
            ax.plot(t, true, color=_TRUE, lw=0.6, zorder=5, label="true force")
    else:
        tc, lo, hi, mean = cols
        ax.fill_between(
            tc,
            lo,
            hi,
            color=_MEASURED_BAND,
            lw=0,
            zorder=3,
            label=f"{name}: range (max {peak:.2f} µN)",
        )
        ax.plot(tc, mean, color=_MEASURED, lw=0.9, zorder=4, label=f"{name}: mean")
        true_cols = _columns(t, true) if true is not None else None
        if true_cols is not None:
            _tc, tlo, thi, _mean = true_cols
            ax.plot(tc, thi, color=_TRUE, lw=0.5, zorder=5, label="true force: range")
            ax.plot(tc, tlo, color=_TRUE, lw=0.5, zorder=5)
    ax.axhline(0.0, color="0.4", lw=0.5, zorder=1)

    # Force limit: shown as a line when on a useful scale, else as a note.
    limit = run.summary.force_limit_uN
    values = np.concatenate(shown)
    values = values[np.isfinite(values)]
    top = float(values.max()) if values.size else 1.0
    bottom = float(values.min()) if values.size else 0.0
    if limit <= 1.5 * max(top, 1e-3):
        ax.axhline(limit, color=_LIMIT, ls="--", lw=1.2, label=f"force limit {limit:g} µN")
        top = max(top, limit)
    else:
        ax.text(
            0.995,
            0.01,
            f"force limit {limit:g} µN (above the plot)",
            ha="right",
            va="bottom",
            transform=ax.transAxes,
            fontsize=8,
            color=_LIMIT,
        )
    span_y = max(top - min(bottom, 0.0), 1e-3)
    ax.set_ylim(min(bottom, 0.0) - 0.05 * span_y, top + 0.32 * span_y)  # room for labels
    ax.set_xlim(t0, t1)

    _draw_events(ax, run.events, (t0, t1))
    _draw_truth_marks(ax, run)

    ax.set_xlabel("time (s)")
    ax.set_ylabel("force (µN)")
    ax.grid(True, color="0.88", lw=0.6)
    ax.set_axisbelow(True)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=4, fontsize=8, frameon=False)
    return fig


def _panels_with_states(fig: Figure, run: RunRecord, heights: Sequence[float]) -> list[Axes]:
    """Stacked time panels under a strip of state bars, states shaded in every panel.

    The strip has one row per machine level (the experiment's machine on top, macros it
    runs below); each panel is shaded with the innermost state at each time.

    Returns:
        The panels, top to bottom, sharing the time axis; only the last shows time labels.
    """
    t0, t1 = run.span
    initial = (run.experiment.get("run") or {}).get("initial")
    spans = state_spans(run.transitions, t0, t1, initial=initial)
    depth = max((sp.depth for sp in spans), default=-1) + 1
    ratios = [0.32 * depth, *heights] if depth else list(heights)
    grid = fig.add_gridspec(len(ratios), 1, height_ratios=ratios)
    first = 1 if depth else 0
    panels: list[Axes] = []
    for i in range(first, len(ratios)):
        panels.append(fig.add_subplot(grid[i], sharex=panels[0] if panels else None))
    colors = _palette((sp.state for sp in spans), _STATE_COLORS)
    if depth:
        strip = fig.add_subplot(grid[0], sharex=panels[0])
        _draw_state_rows(strip, spans, colors, depth, (t0, t1))
    innermost = [
        sp
        for sp in spans
        if not any(o.depth > sp.depth and o.start < sp.end and o.end > sp.start for o in spans)
    ]
    for ax in panels:
        for sp in innermost:
            ax.axvspan(sp.start, sp.end, color=colors[sp.state], alpha=0.16, lw=0, zorder=0)
        ax.set_xlim(t0, t1)
    for ax in panels[:-1]:
        ax.tick_params(axis="x", labelbottom=False)
    return panels


def _draw_state_rows(
    ax: Axes,
    spans: Sequence[StateSpan],
    colors: dict[str, str],
    depth: int,
    limits: tuple[float, float],
) -> None:
    """One row per machine level: each state a coloured bar with its name inside."""
    t0, t1 = limits
    char = max(t1 - t0, 1e-9) * 0.0062  # approximate width of one 8 pt character
    for sp in spans:
        row = depth - 1 - sp.depth
        ax.add_patch(
            Rectangle(
                (sp.start, row + 0.08),
                sp.end - sp.start,
                0.84,
                facecolor=colors[sp.state],
                edgecolor="white",
                lw=1.0,
            )
        )
        mid = 0.5 * (sp.start + sp.end)
        if (sp.end - sp.start) > char * len(sp.state):
            ax.text(mid, row + 0.5, sp.state, ha="center", va="center", fontsize=8)
            continue
        # Too narrow for its name written along the bar: written across it, small.
        ax.text(
            mid,
            row + 0.5,
            sp.state,
            ha="center",
            va="center",
            fontsize=6.5,
            rotation=90,
            color="0.15",
        )
    names: dict[int, str] = {}
    for sp in spans:
        names.setdefault(sp.depth, sp.machine.rsplit("/", 1)[-1])
    ax.set_ylim(0, depth)
    ax.set_yticks(
        [depth - 1 - d + 0.5 for d in sorted(names)], [names[d] for d in sorted(names)], fontsize=8
    )
    ax.tick_params(axis="x", labelbottom=False, length=0)
    ax.tick_params(axis="y", length=0)
    for side in ("top", "right", "bottom", "left"):
        ax.spines[side].set_visible(False)


def _draw_events(ax: Axes, events: Sequence[dict[str, Any]], limits: tuple[float, float]) -> None:
    """A vertical line per event and its name near the top, in non-overlapping rows.

    A name goes right of its line, or left of it where it would leave the plot.
    """
    if not events:
        return
    t0, t1 = limits
    char = max(t1 - t0, 1e-9) * 0.0062  # approximate width of one 8 pt character
    ordered = sorted(events, key=lambda e: float(e.get("t", 0.0)))
    labels = [_event_label(e) for e in ordered]
    times = [float(e.get("t", 0.0)) for e in ordered]
    widths = [char * (len(label) + 2) for label in labels]
    left = [t + w > t1 for t, w in zip(times, widths, strict=True)]
    intervals = [
        (t - w, t) if is_left else (t, t + w)
        for t, w, is_left in zip(times, widths, left, strict=True)
    ]
    rows = _place_labels(intervals, rows=4)
    colors = _palette(
        (str(e.get("type")) for e in ordered if e.get("type") != "tare"), _EVENT_COLORS
    )
    trans = blended_transform_factory(ax.transData, ax.transAxes)
    hidden = 0
    for event, label, t, row, is_left in zip(ordered, labels, times, rows, left, strict=True):
        tare = event.get("type") == "tare"
        color = _TARE_COLOR if tare else colors[str(event.get("type"))]
        ax.axvline(
            t,
            color=color,
            lw=0.7 if tare else 1.1,
            alpha=0.55 if tare else 0.9,
            ls=":" if tare else "-",
            zorder=2,
        )
        if row is None:
            hidden += 1
            continue
        ax.text(
            t,
            0.985 - 0.052 * row,
            f"{label} " if is_left else f" {label}",
            transform=trans,
            ha="right" if is_left else "left",
            va="top",
            fontsize=8,
            color=color,
            alpha=0.75 if tare else 1.0,
            fontweight="normal" if tare else "bold",
            zorder=6,
            bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 0.5},
        )
    if hidden:
        ax.text(
            0.995,
            0.015,
            f"{hidden} more event labels not shown",
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=7,
            color="0.35",
        )


def onsets(t: NDArray[Any], flag: NDArray[Any], gap_s: float = 3e-3) -> list[float]:
    """Times (s) at which ``flag`` turns on after being off for at least ``gap_s``."""
    on = np.asarray(flag) > 0
    if not on.any():
        return []
    k = np.flatnonzero(on[1:] & ~on[:-1]) + 1
    starts = [0] if on[0] else []
    starts += [int(i) for i in k]
    out: list[float] = []
    last_off = -math.inf
    offs = np.flatnonzero(~on[1:] & on[:-1]) + 1
    for i in starts:
        before = offs[offs <= i]
        last_off = float(t[before[-1]]) if len(before) else -math.inf
        if not out or float(t[i]) - last_off >= gap_s:
            out.append(float(t[i]))
    return out


def _draw_truth_marks(ax: Axes, run: RunRecord) -> None:
    """Triangles on the time axis where the tip truly touched the part and where the
    part truly met another object (simulated runs)."""
    t = run.signals["t"]
    trans = blended_transform_factory(ax.transData, ax.transAxes)
    for name, color, label in (
        ("contact", "#2a9d8f", "true contact"),
        ("obstacle", "#6a4c93", "true obstacle"),
    ):
        flag = run.truth.get(name)
        if flag is None or len(flag) != len(t):
            continue
        times = onsets(t, flag)
        if times:
            ax.plot(
                times,
                [0.0] * len(times),
                transform=trans,
                ls="none",
                marker="^",
                ms=8,
                color=color,
                clip_on=False,
                zorder=7,
                label=label,
            )


# --------------------------------------------------------------------------- path


def _outline(run: RunRecord, name: str = "workpiece") -> NDArray[np.float64] | None:
    """A scene object's outline in its object frame (m), from ``experiment.yaml``: the
    workpiece, or the part of the scene called ``name``; None if absent."""
    if name == "workpiece":
        shape = (run.experiment.get("workpiece") or {}).get("shape")
    else:
        objects = (run.experiment.get("scene") or {}).get("objects") or []
        shape = next(
            (o.get("shape") for o in objects if isinstance(o, dict) and o.get("name") == name),
            None,
        )
    if not isinstance(shape, dict):
        return None
    try:
        return ShapeSpec.model_validate(shape, context=SI_CONTEXT).vertices()
    except ValueError as exc:  # pydantic's ValidationError is a ValueError
        raise RunError(f"{run.run_dir}: shape of {name} unreadable: {exc}") from exc


def _placed(vertices: NDArray[np.float64], pose: NDArray[Any]) -> NDArray[np.float64]:
    """Vertices moved to pose ``(x, y, theta)``, in µm."""
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    rot = np.array([[c, -s], [s, c]])
    return (vertices @ rot.T + np.asarray(pose[:2], dtype=float)) * _UM


def path_figure(run: RunRecord) -> Figure:
    """The path plot: stage path, start and end; part outlines and CM track if simulated."""
    s = run.signals
    fig = _new_figure(8.5, 8.0)
    ax = fig.add_subplot()
    fig.suptitle(_title(run, "path in the plane"), fontsize=11)

    pose = run.truth.get("pose_workpiece")
    vertices = _outline(run) if pose is not None and len(pose) else None
    for channel, other in sorted(run.truth.items()):
        name = channel.removeprefix("pose_")
        if not channel.startswith("pose_") or name == "workpiece" or not len(other):
            continue
        outline = _outline(run, name)
        if outline is None:
            continue
        for k, style in ((0, {"ls": ":", "alpha": 0.5}), (-1, {"ls": "-", "alpha": 0.8})):
            poly = _placed(outline, other[k])
            ax.add_patch(
                Polygon(
                    poly,
                    closed=True,
                    fill=False,
                    edgecolor="#6a4c93",
                    lw=1.2,
                    label=f"{name} at {'start' if k == 0 else 'end'} (true)",
                    **style,
                )
            )
            ax.update_datalim(poly)
    if pose is not None and len(pose):
        if vertices is not None:
            start_poly = _placed(vertices, pose[0])
            end_poly = _placed(vertices, pose[-1])
            ax.add_patch(
                Polygon(
                    start_poly,
                    closed=True,
                    fill=True,
                    facecolor="0.85",
                    edgecolor="0.45",
                    ls="--",
                    lw=1.0,
                    alpha=0.6,
                    label="part at start (true)",
                )
            )
            ax.add_patch(
                Polygon(
                    end_poly,
                    closed=True,
                    fill=True,
                    facecolor="#ffd6a5",
                    edgecolor="#c26a00",
                    lw=1.4,
                    alpha=0.55,
                    label="part at end (true)",
                )
            )
            ax.update_datalim(np.vstack([start_poly, end_poly]))
        i = _decimate(len(pose))
        ax.plot(
            pose[i, 0] * _UM,
            pose[i, 1] * _UM,
            color="#c26a00",
            lw=1.3,
            label="centre of mass (true)",
        )
        ax.plot(*(pose[0, :2] * _UM), marker="+", color="0.3", ms=10, mew=1.5, ls="none")
        ax.plot(*(pose[-1, :2] * _UM), marker="+", color="#c26a00", ms=10, mew=1.5, ls="none")

    stage = s.get("stage")
    if stage is not None and len(stage):
        i = _decimate(len(stage))
        ax.plot(
            stage[i, 0] * _UM,
            stage[i, 1] * _UM,
            color=_MEASURED,
            lw=1.2,
            label="stage (pusher) path",
        )
        ax.plot(
            *(stage[0] * _UM), marker="o", color="#2a9d8f", ms=8, ls="none", label="stage start"
        )
        ax.plot(*(stage[-1] * _UM), marker="s", color=_TRUE, ms=7, ls="none", label="stage end")

    goal = run.summary.goal
    if goal is not None:
        ax.plot(
            goal.x_um,
            goal.y_um,
            marker="x",
            color="k",
            ms=9,
            mew=1.8,
            ls="none",
            label="goal (centre of mass)",
        )

    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.margins(0.06)
    ax.set_xlabel("x (µm)")
    ax.set_ylabel("y (µm)")
    ax.grid(True, color="0.88", lw=0.6)
    ax.set_axisbelow(True)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    p = run.summary.final_pose
    text = (
        f"final pose (estimate) x={p.x_um:.1f} µm  y={p.y_um:.1f} µm  θ={p.theta_deg:.2f}°"
        if p is not None
        else "no pose estimate"
    )
    ax.text(
        0.01,
        0.01,
        text,
        transform=ax.transAxes,
        fontsize=8,
        va="bottom",
        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8},
    )
    return fig


# --------------------------------------------------------------------------- pose


def pose_figure(run: RunRecord) -> Figure | None:
    """The pose plot: true x, y, theta of the part over time; None if not simulated."""
    pose = run.truth.get("pose_workpiece")
    if pose is None or not len(pose):
        return None
    t = run.signals["t"]
    frames = run.frames
    cam_t = frames.get("t")
    cam_pose = frames.get("pose")
    have_cam = cam_t is not None and cam_pose is not None and len(cam_t) > 0

    fig = _new_figure(11, 7.8)
    fig.suptitle(_title(run, "pose of the part"), fontsize=11)
    axes = _panels_with_states(fig, run, [3.0, 3.0, 3.0])
    goal = run.summary.goal
    rows = (
        (0, _UM, "x (µm)", goal.x_um if goal else None),
        (1, _UM, "y (µm)", goal.y_um if goal else None),
        (2, 180.0 / math.pi, "θ (deg)", goal.theta_deg if goal else None),
    )
    for ax, (col, scale, label, target) in zip(axes, rows, strict=True):
        values = pose[:, col]
        if col == 2:
            values = np.unwrap(values)
        tt, vv = envelope(t, values * scale)
        ax.plot(tt, vv, color="#c26a00", lw=1.0, label="true", zorder=4)
        if cam_t is not None and cam_pose is not None and have_cam:
            cam = cam_pose[:, col]
            cam = np.unwrap(cam) if col == 2 else cam
            ax.plot(
                cam_t,
                cam * scale,
                ls="none",
                marker="o",
                ms=3.2,
                color=_MEASURED,
                alpha=0.7,
                mew=0,
                label="camera estimate",
                zorder=3,
            )
        if target is not None:
            ax.axhline(target, color="k", ls=":", lw=1.0, label="goal", zorder=2)
        ax.set_ylabel(label)
        ax.grid(True, color="0.88", lw=0.6)
        ax.set_axisbelow(True)
    axes[0].legend(loc="upper left", fontsize=8, framealpha=0.9)
    axes[-1].set_xlabel("time (s)")
    return fig


# --------------------------------------------------------------------------- entry


def plot_run(run_dir: Path | str, out_dir: Path | str | None = None) -> list[Path]:
    """Write ``force.png``, ``path.png`` and (simulator only) ``pose.png``.

    Args:
        run_dir: the run directory to read.
        out_dir: where to write the files (created if needed); default ``run_dir``.

    Returns:
        The files written, in that order.

    Raises:
        ConfigError: ``run_dir`` is not a run directory.
        RunError: a file of the run cannot be read.
    """
    run = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else run.run_dir
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(
            Issue("command line", 0, 0, "--out", f"cannot write plots to {out}: {exc.strerror}")
        ) from None
    written: list[Path] = []
    for name, build in (
        (FORCE_FILE, force_figure),
        (PATH_FILE, path_figure),
        (POSE_FILE, pose_figure),
    ):
        fig = build(run)
        if fig is None:
            continue
        path = out / name
        fig.savefig(path, dpi=_DPI)
        written.append(path)
    return written

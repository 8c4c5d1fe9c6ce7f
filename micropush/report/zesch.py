"""Plots of ``micropush reproduce zesch --plots DIR``, like the pushing paper's figures.

``fig5_central_push.png``
    a) the angle theta over the push of the first traced central pushes from theta0
    near 0; b) the distribution of the final angle over every run (paper Fig. 5).
``fig7_straight_push.png``
    a) the part's path to the goal y = 0.5 mm, b) theta over time, for the paper's
    algorithm and micropush's (paper Fig. 7).
``fig8_align_force.png``
    the force the runtime saw while aligning against the reference, for the paper's
    algorithm and micropush's (paper Fig. 8a shows an uncontrolled one).
``fig9_align.png``
    a) theta over time while aligning; b) the part and the reference seen from above at
    the start and the end of one run, for each algorithm (paper Fig. 9).

Built on :class:`matplotlib.figure.Figure` with the Agg canvas, as
:mod:`micropush.report.plot`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

__all__ = ["plot_zesch"]

_ALGORITHMS = {"paper": "the paper's algorithm", "micropush": "micropush"}
_STRAIGHT = {"paper": "straight_push_paper", "micropush": "straight_push"}
_ALIGN = {"paper": "align_paper", "micropush": "align"}


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _placed(vertices: np.ndarray, pose: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return vertices @ np.array([[c, s], [-s, c]]) + pose[:2]


def _fig5(rep: Any) -> Figure:
    fig = _figure(10, 4)
    a, b = fig.subplots(1, 2)
    for tr in rep.traces.get(("central",), []):
        a.plot((tr.pose[:, 1] - tr.pose[0, 1]) * 1e6, np.degrees(tr.pose[:, 2]), lw=1)
    a.set(xlabel="part displacement along y (um)", ylabel="theta (deg)")
    a.set_title("a) theta during central pushes", loc="left")
    finals = rep.finals_deg.get(("central",), [])
    b.hist(finals, bins=max(5, len(finals) // 4), color="0.5", edgecolor="k")
    b.set(xlabel="theta after a 500 um push (deg)", ylabel="runs")
    sd = float(np.std(finals, ddof=1)) if len(finals) > 1 else math.nan
    b.set_title(f"b) final theta, {len(finals)} runs, sd {sd:.2f} deg", loc="left")
    return fig


def _fig7(rep: Any) -> Figure:
    fig = _figure(10, 7)
    axes = fig.subplots(2, 2)
    for col, (key, name) in enumerate(_ALGORITHMS.items()):
        path, theta = axes[0, col], axes[1, col]
        for tr in rep.traces.get(("straight", _STRAIGHT[key]), []):
            (line,) = path.plot(tr.pose[:, 0] * 1e6, tr.pose[:, 1] * 1e6, lw=1)
            for k in (0, len(tr.t) - 1):
                outline = _placed(tr.outline, tr.pose[k]) * 1e6
                path.add_patch(Polygon(outline, fill=False, ec=line.get_color(), lw=0.6))
            theta.plot(tr.t, np.degrees(tr.pose[:, 2]), lw=1, color=line.get_color())
        path.axhline(500, color="k", ls="--", lw=0.8)
        path.set(xlabel="x (um)", ylabel="y (um)", aspect="equal")
        path.set_title(f"a) {name}: path to y = 0.5 mm", loc="left")
        theta.axhline(0, color="k", lw=0.6)
        theta.set(xlabel="t (s)", ylabel="theta (deg)")
        theta.set_title(f"b) {name}: theta", loc="left")
    return fig


def _fig8(rep: Any) -> Figure:
    fig = _figure(10, 5)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, (key, name) in zip(axes, _ALGORITHMS.items(), strict=True):
        traces = rep.traces.get(("align", _ALIGN[key]), [])
        if traces:
            tr = traces[0]
            ax.plot(tr.t, tr.force * 1e6, lw=0.7, color="C0")
        ax.set(ylabel="force (uN)")
        ax.set_title(f"{name}: pushing force while aligning (first run)", loc="left")
    axes[-1].set(xlabel="t (s)")
    return fig


def _outlines(ax: Axes, tr: Any, k: int, style: str) -> None:
    ax.add_patch(Polygon(_placed(tr.outline, tr.pose[k]) * 1e6, fill=False, ls=style, ec="C0"))
    if tr.reference is not None and tr.reference_outline is not None:
        ref = _placed(tr.reference_outline, tr.reference[k]) * 1e6
        ax.add_patch(Polygon(ref, fill=False, ls=style, ec="C3"))


def _fig9(rep: Any) -> Figure:
    fig = _figure(10, 7)
    axes = fig.subplots(2, 2)
    for col, (key, name) in enumerate(_ALGORITHMS.items()):
        theta, top = axes[0, col], axes[1, col]
        traces = rep.traces.get(("align", _ALIGN[key]), [])
        for tr in traces:
            rel = tr.pose[:, 2] - (tr.reference[:, 2] if tr.reference is not None else 0.0)
            theta.plot(tr.t, np.degrees(rel), lw=1)
        theta.axhline(0, color="k", lw=0.6)
        theta.set(xlabel="t (s)", ylabel="theta - theta_R (deg)")
        theta.set_title(f"a) {name}: angle to the reference", loc="left")
        if traces:
            _outlines(top, traces[0], 0, ":")
            _outlines(top, traces[0], len(traces[0].t) - 1, "-")
        top.set(xlabel="x (um)", ylabel="y (um)", aspect="equal", xlim=(-600, 600))
        top.set_ylim(-300, 1300)
        top.set_title(f"b) {name}: start (dotted) and end, first run", loc="left")
    return fig


def plot_zesch(rep: Any, out_dir: Path | str) -> list[Path]:
    """Write the four figures of a :class:`~micropush.bench.zesch.Reproduction` made
    with traces into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, make in (
        ("fig5_central_push.png", _fig5),
        ("fig7_straight_push.png", _fig7),
        ("fig8_align_force.png", _fig8),
        ("fig9_align.png", _fig9),
    ):
        path = out / name
        make(rep).savefig(path)
        written.append(path)
    return written

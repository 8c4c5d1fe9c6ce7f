"""``micropush reproduce zesch``: the pushing paper's macro results on the simulator, the
paper's algorithm beside micropush's, over seeds.

Each figure runs a built-in ``zesch_*`` experiment with the macro swapped (the paper's
algorithm: ``orient_paper``, ``straight_push_paper``, ``align_paper``; micropush's:
``orient``, ``straight_push``, ``align``) and, where the paper draws its start, the
start drawn from the run's seed; the part's support set is drawn from the run's seed
too. Errors are measured against simulation truth:

* Table 1: the final angle after one orienting push from theta0 = -30 deg (the paper's
  +30 deg in micropush's frame) for alpha = 0, 30 and 45 deg; the paper's figures are
  its Table 1's trend (a larger alpha turns the part further towards 0).
* the spread of the final angle after central pushes of 500 um (paper Fig. 5b);
* straight push from theta0 uniform in (-25, 25) deg to y = 0.5 mm and theta = 0: the
  success ratio (ended ``succeeded`` within 7 um along y and 2 deg, the paper's
  accuracy) and the 95th percentiles of the final errors along y (um) and in angle;
  micropush's also with the profile's rotation stage enabled (``straight_push_rotary``);
* alignment against the hexagonal reference from theta0 uniform in (-10, 10) deg: how
  many runs ended ``succeeded``, the spread (standard deviation over those) of the
  part's far edge along y and of its angle relative to the reference, and the
  reference's largest displacement in any run;
* the same straight push on parts the macros were not written for (:data:`PARTS`: a
  hexagon and squares of 300 and 1000 um, weight, adhesion and, for a larger part, the
  force limit in proportion to the area): the success ratio and the error percentiles;
* the runs whose measured force passed the limit.

Every run is seeded, so the figures do not depend on ``jobs``, the number of processes
the runs are shared among. With ``traces`` > 0 the first that many runs of each
figure also return their trajectories (:class:`Trace`), which
:mod:`micropush.report.zesch` plots like the paper's Fig. 5, 7, 8 and 9.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "FIGURES",
    "PAPER",
    "Job",
    "Reproduction",
    "Run",
    "Trace",
    "condition_jobs",
    "figure_jobs",
    "format_conditions",
    "format_zesch",
    "reproduce_conditions",
    "reproduce_zesch",
    "run_all",
    "zesch_rows",
]

#: The paper's figures (pushing paper, sec. 4 and 5).
PAPER: dict[str, Any] = {
    "straight_push": {"success_rate": 0.9, "error_um": 7.0, "error_deg": 2.0},
    "align": {"spread_um": 2.89, "spread_deg": 0.090},
    "central_spread_deg": "2-5",
}
ALPHAS_DEG = (0.0, 30.0, 45.0)
SUCCESS_UM, SUCCESS_DEG = 7.0, 2.0
APOTHEM = 530e-6 * math.sqrt(3) / 2
HALF = 250e-6
#: Trajectories are kept at this rate, Hz.
TRACE_RATE = 1000.0
#: Parts beyond the 500 um square: their outline and their area over the square's.
PARTS: dict[str, tuple[dict[str, Any], float]] = {
    "hexagon_300": ({"regular": {"sides": 6, "side": "300 um"}}, 1.5 * math.sqrt(3) * 0.36),
    "square_300": ({"rectangle": {"width": "300 um", "height": "300 um"}}, 0.36),
    "square_1000": ({"rectangle": {"width": "1000 um", "height": "1000 um"}}, 4.0),
}


@dataclass(frozen=True)
class Trace:
    """One run's trajectories at :data:`TRACE_RATE`: time (s), the part's true pose
    (m, m, rad), the reference's (or None), the force the runtime saw (measured less
    its zero, N), and the part's outline (object frame, m)."""

    t: np.ndarray
    pose: np.ndarray
    reference: np.ndarray | None
    force: np.ndarray
    outline: np.ndarray
    reference_outline: np.ndarray | None


@dataclass(frozen=True)
class Run:
    """What one run gives the figures."""

    status: str
    pose: np.ndarray
    reference: np.ndarray | None
    over_limit: bool
    trace: Trace | None = None


@dataclass(frozen=True)
class Job:
    """One run of a figure: its group (figure, macro, setting), the experiment as YAML
    data, its seed, whether to keep its trajectories, and the operating condition of
    the detector benches to run it at (None: the profile as it is)."""

    group: tuple[Any, ...]
    data: dict[str, Any]
    seed: int
    trace: bool = False
    condition: Any = None
    rotation_stage: bool = False


def _experiment(name: str) -> dict[str, Any]:
    """A built-in experiment's data, as its file has it."""
    from micropush.loader import read_document
    from micropush.resources import builtin_file

    path = builtin_file("experiments", name)
    assert path is not None, name
    data: dict[str, Any] = read_document(path).data
    return data


def _posed(data: dict[str, Any], theta_deg: float) -> dict[str, Any]:
    """``data`` with the part (and the plan's prior) at ``theta_deg``."""
    out = dict(data)
    out["workpiece"] = {**data["workpiece"], "nominal_pose": {**data["workpiece"]["nominal_pose"]}}
    out["scene"] = {**data["scene"], "pose": {**data["scene"]["pose"]}}
    out["workpiece"]["nominal_pose"]["theta"] = f"{theta_deg} deg"
    out["scene"]["pose"]["theta"] = f"{theta_deg} deg"
    return out


def _trace(out: Path, spec: Any) -> Trace:
    from micropush.record import read_signals, read_truth

    signals, truth = read_signals(out), read_truth(out)
    step = max(1, round(1.0 / (float(signals["t"][1] - signals["t"][0]) * TRACE_RATE)))
    pick = slice(None, None, step)
    ref = truth.get("pose_reference")
    objects = [o for o in spec.scene.objects if getattr(o, "name", "") == "reference"]
    return Trace(
        t=np.asarray(signals["t"][pick], dtype=float),
        pose=np.asarray(truth["pose_workpiece"][pick], dtype=float),
        reference=None if ref is None else np.asarray(ref[pick], dtype=float),
        force=np.asarray((signals["force"] - signals["zero"])[pick], dtype=float),
        outline=spec.workpiece.shape.vertices(),
        reference_outline=objects[0].shape.vertices() if objects else None,
    )


def _run(job: Job) -> Run:
    """Run one experiment (as YAML data) and read back what the figures need."""
    from micropush.loader import resolve_macro, resolve_profile
    from micropush.record import read_summary, read_truth
    from micropush.runtime import run_experiment
    from micropush.spec import ExperimentSpec
    from micropush.spec.profile import SimulatedProfileSpec

    spec = ExperimentSpec.model_validate(job.data)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        profile = resolve_profile(spec.profile)
        if job.condition is not None:
            from micropush.bench.traces import condition_profile

            profile = condition_profile(profile, job.condition)
        if job.rotation_stage:
            if not isinstance(profile, SimulatedProfileSpec):
                raise TypeError(f"a rotation stage needs a simulated profile, got {profile.kind}")
            stage = profile.rotation_stage.model_copy(update={"enabled": True})
            profile = profile.model_copy(update={"rotation_stage": stage})
        run_experiment(spec, profile, resolve_macro, seed=job.seed, out_dir=out)
        summary = read_summary(out)
        truth = read_truth(out)
        trace = _trace(out, spec) if job.trace else None
    ref = truth.get("pose_reference")
    return Run(
        status=summary.status,
        pose=np.asarray(truth["pose_workpiece"][-1], dtype=float),
        reference=None if ref is None else np.asarray(ref, dtype=float),
        over_limit=summary.max_force_uN > summary.force_limit_uN or "force limit" in summary.reason,
        trace=trace,
    )


def _with_macro(data: dict[str, Any], macro: str, **values: str) -> dict[str, Any]:
    return {**data, "run": {"use": macro, "with": {**data["run"].get("with", {}), **values}}}


def _part(data: dict[str, Any], name: str) -> dict[str, Any]:
    """``data`` with the workpiece made the part ``name`` of :data:`PARTS`: its weight and
    adhesion scaled with its area, and so the force limit for a larger part (a part of
    four times the area breaks away near 23 uN, past the 500 um square's 20 uN), the
    pusher as far before its near edge as before the square's."""
    from micropush.spec import ShapeSpec

    shape, area = PARTS[name]
    vertices = ShapeSpec.model_validate(shape).vertices()
    friction = data["scene"].get("friction", {})
    out = dict(data)
    out["workpiece"] = {**data["workpiece"], "shape": shape, "weight": f"{1.1 * area} uN"}
    start = data["scene"]["pusher_start"]
    below = -HALF - float(vertices[:, 1].min())
    out["scene"] = {
        **data["scene"],
        "friction": {**friction, "adhesion": f"{4.9 * area} uN"},
        "pusher_start": [start[0], f"{-600.0 - below * 1e6} um"],
    }
    limit = float(data["limits"]["force"].split()[0])
    out["limits"] = {**data["limits"], "force": f"{limit * max(1.0, area)} uN"}
    return out


def _conditioned(data: dict[str, Any], cond: Any, macro: str) -> dict[str, Any]:
    """``data`` at a detector bench condition: every kinetic friction coefficient of the
    scene and the part's weight scaled, a square of the condition's size (weight and
    adhesion with its area), its force limit, and the pushes at its speed (the meeting
    push of an alignment). The condition's contact offset is the macro's to choose."""
    from micropush.spec.scene import FrictionSpec

    out = dict(data)
    area = (cond.size / 500e-6) ** 2
    if cond.size != 500e-6:
        side = f"{cond.size * 1e6} um"
        square = {"rectangle": {"width": side, "height": side}}
        out["workpiece"] = {**out["workpiece"], "shape": square}
    kinetic = FrictionSpec().kinetic * cond.friction
    scene = dict(out["scene"])
    scene["friction"] = {
        **scene.get("friction", {}),
        "kinetic": kinetic,
        "adhesion": f"{4.9 * area} uN",
    }
    scene["objects"] = [
        {**o, "friction": {**o.get("friction", {}), "kinetic": kinetic}}
        if o.get("kind") == "part"
        else o
        for o in scene.get("objects", [])
    ]
    below = -HALF + cond.size / 2
    start = scene["pusher_start"]
    scene["pusher_start"] = [start[0], f"{-600.0 - below * 1e6} um"]
    out["scene"] = scene
    out["workpiece"] = {**out["workpiece"], "weight": f"{1.1 * area * cond.weight} uN"}
    if cond.force_limit is not None:
        out["limits"] = {**out.get("limits", {}), "force": f"{cond.force_limit * 1e6} uN"}
    speed = f"{cond.speed * 1e3} mm/s"
    return _with_macro(out, macro, speed=speed)


def _start(seed: int, limit_deg: float) -> float:
    return float(np.random.default_rng([seed, 9]).uniform(-limit_deg, limit_deg))


def figure_jobs(runs: int, traces: int) -> list[Job]:
    """Every run of every figure, grouped by figure, macro and setting."""
    out: list[Job] = []
    orient = _experiment("zesch_orient_table1")
    for macro in ("orient_paper", "orient"):
        for alpha in ALPHAS_DEG:
            data = _with_macro(orient, macro, alpha=f"{alpha} deg")
            out += [Job(("orient", macro, alpha), data, s, s < traces) for s in range(runs)]
    central = _experiment("zesch_central_push_spread")
    out += [Job(("central",), central, s, s < traces) for s in range(runs)]
    straight = _experiment("zesch_straight_push")
    for macro in ("straight_push_paper", "straight_push"):
        for s in range(runs):
            data = _with_macro(_posed(straight, _start(s, 25.0)), macro)
            out.append(Job(("straight", macro), data, s, s < traces))
    for s in range(runs):
        data = _with_macro(_posed(straight, _start(s, 25.0)), "straight_push_rotary")
        out.append(Job(("straight", "straight_push_rotary"), data, s, rotation_stage=True))
    for name in PARTS:
        part = _part(straight, name)
        for macro in ("straight_push_paper", "straight_push"):
            for s in range(runs):
                data = _with_macro(_posed(part, _start(s, 25.0)), macro)
                out.append(Job(("parts", name, macro), data, s))
    align = _experiment("zesch_align")
    for macro in ("align_paper", "align"):
        for s in range(runs):
            data = _with_macro(_posed(align, _start(s, 10.0)), macro)
            out.append(Job(("align", macro), data, s, s < traces))
    return out


#: The macros the condition grid runs, with the figure each belongs to.
CONDITION_MACROS = (("straight", "straight_push"), ("align", "align"))


def condition_jobs(runs: int, conditions: Iterable[Any]) -> list[Job]:
    """micropush's straight push and alignment, ``runs`` seeds each, at each of the
    detector benches' ``conditions``."""
    out: list[Job] = []
    bases = {"straight": _experiment("zesch_straight_push"), "align": _experiment("zesch_align")}
    limits = {"straight": 25.0, "align": 10.0}
    for cond in conditions:
        for figure, macro in CONDITION_MACROS:
            for s in range(runs):
                data = _conditioned(_posed(bases[figure], _start(s, limits[figure])), cond, macro)
                out.append(Job(("condition", cond.name, figure), data, s, condition=cond))
    return out


def reproduce_conditions(
    conditions: Iterable[Any],
    runs: int = 10,
    progress: Callable[[str], None] | None = None,
    jobs: int = 1,
) -> dict[str, Any]:
    """Per condition, micropush's straight push and alignment figures (as
    :func:`reproduce_zesch` gives them) and the runs over the force limit."""
    chosen = list(conditions)
    todo = condition_jobs(runs, chosen)
    (progress or (lambda _: None))(f"{len(todo)} runs in {jobs} process(es)")
    made = run_all(todo, jobs, progress)
    grouped: dict[tuple[Any, ...], list[Run]] = {}
    for job, run in zip(todo, made, strict=True):
        grouped.setdefault(job.group, []).append(run)
    out: dict[str, Any] = {}
    for cond in chosen:
        straight = grouped[("condition", cond.name, "straight")]
        align = grouped[("condition", cond.name, "align")]
        out[cond.name] = {
            "straight_push": _straight(straight),
            "align": _align(align),
            "runs_over_force_limit": sum(r.over_limit for r in (*straight, *align)),
        }
    return out


def run_all(
    jobs: Iterable[Job], processes: int = 1, progress: Callable[[str], None] | None = None
) -> list[Run]:
    """The runs of ``jobs``, in order, made in ``processes`` processes."""
    todo = list(jobs)
    say = progress or (lambda _: None)
    if processes > 1 and len(todo) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=processes) as pool:
            done: list[Run] = []
            for i, run in enumerate(pool.map(_run, todo, chunksize=1)):
                done.append(run)
                if (i + 1) % 50 == 0:
                    say(f"{i + 1} of {len(todo)} runs")
            return done
    done = []
    for i, job in enumerate(todo):
        done.append(_run(job))
        if (i + 1) % 50 == 0:
            say(f"{i + 1} of {len(todo)} runs")
    return done


def _sd(values: list[float]) -> float:
    return float(np.std(values, ddof=1)) if len(values) > 1 else math.nan


def _orient_rows(runs: dict[tuple[Any, ...], list[Run]], macro: str) -> list[dict[str, float]]:
    rows = []
    for alpha in ALPHAS_DEG:
        finals = [math.degrees(r.pose[2]) for r in runs[("orient", macro, alpha)]]
        rows.append(
            {
                "alpha_deg": alpha,
                "theta_f_mean_deg": float(np.mean(finals)),
                "theta_f_sd_deg": _sd(finals),
            }
        )
    return rows


def _straight(runs: list[Run], goal: float = 500e-6) -> dict[str, float]:
    err_um = [abs(r.pose[1] - goal) * 1e6 for r in runs]
    err_deg = [abs(math.degrees(r.pose[2])) for r in runs]
    ok = sum(
        r.status == "succeeded" and e <= SUCCESS_UM and d <= SUCCESS_DEG
        for r, e, d in zip(runs, err_um, err_deg, strict=True)
    )
    return {
        "runs": len(runs),
        "success_rate": ok / len(runs),
        "error_um_p95": float(np.percentile(err_um, 95)),
        "error_deg_p95": float(np.percentile(err_deg, 95)),
    }


def _align(runs: list[Run]) -> dict[str, float]:
    """The spread over the runs that ended ``succeeded`` (NaN with fewer than two), the
    reference's displacement over all of them."""
    edge, angle, moved = [], [], []
    for r in runs:
        ref = r.reference
        assert ref is not None
        moved.append(float(np.max(np.hypot(ref[:, 0] - ref[0, 0], ref[:, 1] - ref[0, 1]))) * 1e6)
        if r.status != "succeeded":
            continue
        _, y, theta = r.pose
        edge.append((y + HALF * math.cos(theta) - (ref[-1, 1] - APOTHEM)) * 1e6)
        angle.append(math.degrees(theta - ref[-1, 2]))
    return {
        "runs": len(runs),
        "succeeded": len(edge),
        "spread_um": _sd(edge),
        "spread_deg": _sd(angle),
        "reference_displacement_um_max": float(np.max(moved)),
    }


@dataclass
class Reproduction:
    """The figures (:attr:`figures`, the JSON of ``--json``) and, per figure and macro,
    the traced runs and every run's final angle (deg) for the plots."""

    figures: dict[str, Any]
    traces: dict[tuple[Any, ...], list[Trace]] = field(default_factory=dict)
    finals_deg: dict[tuple[Any, ...], list[float]] = field(default_factory=dict)


#: The figures, by the name ``--only`` takes, with the keys they fill.
FIGURES: dict[str, tuple[str, ...]] = {
    "orient": ("orient_table1",),
    "central": ("central_push_spread_deg",),
    "straight": ("straight_push",),
    "align": ("align",),
    "parts": ("parts",),
}


def _figures(grouped: dict[tuple[Any, ...], list[Run]], which: Iterable[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    chosen = set(which)
    if "straight" in chosen:
        out["straight_push"] = {
            "paper_algorithm": _straight(grouped[("straight", "straight_push_paper")]),
            "micropush": _straight(grouped[("straight", "straight_push")]),
            "micropush_rotation_stage": _straight(grouped[("straight", "straight_push_rotary")]),
        }
    if "align" in chosen:
        out["align"] = {
            "paper_algorithm": _align(grouped[("align", "align_paper")]),
            "micropush": _align(grouped[("align", "align")]),
        }
    if "orient" in chosen:
        out["orient_table1"] = {
            "paper_algorithm": _orient_rows(grouped, "orient_paper"),
            "micropush": _orient_rows(grouped, "orient"),
        }
    if "central" in chosen:
        finals = [math.degrees(r.pose[2]) for r in grouped[("central",)]]
        out["central_push_spread_deg"] = _sd(finals)
    if "parts" in chosen:
        out["parts"] = {
            name: {
                "paper_algorithm": _straight(grouped[("parts", name, "straight_push_paper")]),
                "micropush": _straight(grouped[("parts", name, "straight_push")]),
            }
            for name in PARTS
        }
    return out


def reproduce_zesch(
    runs: int = 50,
    progress: Callable[[str], None] | None = None,
    jobs: int = 1,
    traces: int = 0,
    only: Iterable[str] | None = None,
) -> Reproduction:
    """Every figure (or those of ``only``, names of :data:`FIGURES`) over ``runs`` seeds
    (see the module docstring), the runs shared among ``jobs`` processes, the first
    ``traces`` of each figure traced. Each run is seeded on its own, so a figure comes
    out the same whichever others run with it."""
    say = progress or (lambda _: None)
    which = list(FIGURES) if only is None else list(only)
    todo = [job for job in figure_jobs(runs, traces) if job.group[0] in which]
    say(f"{len(todo)} runs in {jobs} process(es)")
    made = run_all(todo, jobs, say)
    grouped: dict[tuple[Any, ...], list[Run]] = {}
    for job, run in zip(todo, made, strict=True):
        grouped.setdefault(job.group, []).append(run)
    figures = {
        **_figures(grouped, which),
        "runs_over_force_limit": sum(r.over_limit for r in made),
        "runs_over_force_limit_by_group": {
            " ".join(str(g) for g in group): n
            for group, runs_of in grouped.items()
            if (n := sum(r.over_limit for r in runs_of))
        },
        "paper": PAPER,
    }
    return Reproduction(
        figures,
        {k: [r.trace for r in v if r.trace is not None] for k, v in grouped.items()},
        {k: [math.degrees(r.pose[2]) for r in v] for k, v in grouped.items()},
    )


def _p95(s: dict[str, float]) -> str:
    return f"{s['error_um_p95']:.1f}, {s['error_deg_p95']:.2f}"


def zesch_rows(r: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """The table of ``micropush reproduce zesch``: (figure, the paper's, the paper's
    algorithm, micropush's) for each figure ``r`` holds."""
    rows: list[tuple[str, str, str, str]] = []
    if "orient_table1" in r:
        table = r["orient_table1"]
        for p, m in zip(table["paper_algorithm"], table["micropush"], strict=True):
            rows.append(
                (
                    f"Table 1, alpha {p['alpha_deg']:g} deg: final theta (deg)",
                    "larger alpha, nearer 0",
                    f"{p['theta_f_mean_deg']:.2f} +- {p['theta_f_sd_deg']:.2f}",
                    f"{m['theta_f_mean_deg']:.2f} +- {m['theta_f_sd_deg']:.2f}",
                )
            )
    if "central_push_spread_deg" in r:
        rows.append(
            (
                "central push 500 um: sd of theta (deg)",
                str(PAPER["central_spread_deg"]),
                f"{r['central_push_spread_deg']:.2f}",
                "-",
            )
        )
    if "straight_push" in r:
        sp, sm = r["straight_push"]["paper_algorithm"], r["straight_push"]["micropush"]
        sr = r["straight_push"]["micropush_rotation_stage"]
        ps = PAPER["straight_push"]
        rows += [
            (
                "straight push: success",
                f"about {ps['success_rate']:.0%}",
                f"{sp['success_rate']:.0%}",
                f"{sm['success_rate']:.0%}",
            ),
            (
                "straight push: y error p95 (um)",
                f"{ps['error_um']:g}",
                f"{sp['error_um_p95']:.1f}",
                f"{sm['error_um_p95']:.1f}",
            ),
            (
                "straight push: theta error p95 (deg)",
                f"{ps['error_deg']:g}",
                f"{sp['error_deg_p95']:.2f}",
                f"{sm['error_deg_p95']:.2f}",
            ),
            ("straight push, rotation stage: success", "-", "-", f"{sr['success_rate']:.0%}"),
            ("straight push, rotation stage: p95 (um, deg)", "-", "-", _p95(sr)),
        ]
    if "align" in r:
        ap, am, pa = r["align"]["paper_algorithm"], r["align"]["micropush"], PAPER["align"]
        rows += [
            (
                "align: succeeded",
                "-",
                f"{ap['succeeded']} of {ap['runs']}",
                f"{am['succeeded']} of {am['runs']}",
            ),
            (
                "align: spread of the edge (um)",
                f"{pa['spread_um']:g}",
                f"{ap['spread_um']:.2f}",
                f"{am['spread_um']:.3f}",
            ),
            (
                "align: spread of theta (deg)",
                f"{pa['spread_deg']:g}",
                f"{ap['spread_deg']:.3f}",
                f"{am['spread_deg']:.4f}",
            ),
            (
                "align: reference displaced, max (um)",
                "-",
                f"{ap['reference_displacement_um_max']:.1f}",
                f"{am['reference_displacement_um_max']:.2f}",
            ),
        ]
    for name, part in r.get("parts", {}).items():
        pp, pm = part["paper_algorithm"], part["micropush"]
        label = f"straight push, {name.replace('_', ' ')} um"
        rows.append(
            (f"{label}: success", "-", f"{pp['success_rate']:.0%}", f"{pm['success_rate']:.0%}")
        )
        rows.append((f"{label}: p95 (um, deg)", "-", _p95(pp), _p95(pm)))
    return rows


def format_zesch(r: dict[str, Any]) -> str:
    """The table ``micropush reproduce zesch`` prints of the figures ``r`` holds, and the
    runs over the force limit."""
    rows = zesch_rows(r)
    width = max(len(row[0]) for row in rows)
    lines = [f"{'figure':<{width}}  {'paper':>22}  {'paper algorithm':>16}  {'micropush':>16}"]
    lines += [
        f"{name:<{width}}  {paper:>22}  {alg:>16}  {own:>16}" for name, paper, alg, own in rows
    ]
    lines.append(f"runs over the force limit, of all the above: {r['runs_over_force_limit']}")
    lines += [f"  {group}: {n}" for group, n in r["runs_over_force_limit_by_group"].items()]
    return "\n".join(lines)


def format_conditions(r: dict[str, Any]) -> str:
    """The table ``micropush reproduce zesch --conditions`` prints: the straight push and
    the alignment at each operating condition."""
    width = max(len(name) for name in r)
    lines = [
        f"{'condition':<{width}}  {'straight push':>13}  {'p95 um, deg':>12}  {'align':>7}  "
        f"{'spread um, deg':>15}  {'R moved um':>10}  {'over limit':>10}"
    ]
    for name, row in r.items():
        s, a = row["straight_push"], row["align"]
        lines.append(
            f"{name:<{width}}  {s['success_rate']:>13.0%}  "
            f"{s['error_um_p95']:>5.1f}, {s['error_deg_p95']:>4.2f}  "
            f"{a['succeeded']:>3}/{a['runs']:<3}  "
            f"{a['spread_um']:>7.3f}, {a['spread_deg']:>6.4f}  "
            f"{a['reference_displacement_um_max']:>10.2f}  {row['runs_over_force_limit']:>10}"
        )
    return "\n".join(lines)

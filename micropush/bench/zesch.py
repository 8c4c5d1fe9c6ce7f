"""``micropush reproduce zesch``: the pushing paper's macro results on the simulator, the
paper's algorithm beside micropush's, over seeds.

Each figure runs a built-in ``zesch_*`` experiment with the macro swapped (the paper's
algorithm: ``orient_paper``, ``straight_push_paper``, ``align_paper``; micropush's:
``orient``, ``straight_push``) and, where the paper draws its start, the start drawn
from the run's seed. Errors are measured against simulation truth:

* Table 1: the final angle after one orienting push from theta0 = -30 deg (the paper's
  +30 deg in micropush's frame) for alpha = 0, 30 and 45 deg; the paper's figures are
  its Table 1's trend (a larger alpha turns the part further towards 0).
* the spread of the final angle after central pushes of 500 um (paper Fig. 5b);
* straight push from theta0 uniform in (-25, 25) deg to y = 0.5 mm and theta = 0: the
  success ratio (ended ``succeeded`` within 7 um along y and 2 deg, the paper's
  accuracy) and the 95th percentiles of the final errors along y (um) and in angle;
* alignment against the hexagonal reference from theta0 uniform in (-10, 10) deg: how
  many runs ended ``succeeded``, the spread (standard deviation over those) of the
  part's far edge along y and of its angle relative to the reference, and the
  reference's largest displacement in any run;
* the runs whose measured force passed the limit.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["PAPER", "reproduce_zesch"]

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


def _run(data: dict[str, Any], seed: int) -> dict[str, Any]:
    """Run one experiment (as YAML data) and read back what the figures need."""
    from micropush.loader import resolve_macro, resolve_profile
    from micropush.report.summary import read_summary, read_truth
    from micropush.runtime import run_experiment
    from micropush.spec import ExperimentSpec

    spec = ExperimentSpec.model_validate(data)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        run_experiment(spec, resolve_profile(spec.profile), resolve_macro, seed=seed, out_dir=out)
        summary = read_summary(out)
        truth = read_truth(out)
    ref = truth.get("pose_reference")
    return {
        "status": summary.status,
        "pose": np.asarray(truth["pose_workpiece"][-1], dtype=float),
        "reference": None if ref is None else np.asarray(ref, dtype=float),
        "over_limit": summary.max_force_uN > summary.force_limit_uN
        or "force limit" in summary.reason,
    }


def _with_macro(data: dict[str, Any], macro: str, **values: str) -> dict[str, Any]:
    return {**data, "run": {"use": macro, "with": {**data["run"].get("with", {}), **values}}}


def _orient(runs: int, macro: str, counter: list[int]) -> list[dict[str, float]]:
    base = _experiment("zesch_orient_table1")
    rows = []
    for alpha in ALPHAS_DEG:
        finals = []
        for seed in range(runs):
            r = _run(_with_macro(base, macro, alpha=f"{alpha} deg"), seed)
            counter[0] += r["over_limit"]
            finals.append(math.degrees(r["pose"][2]))
        rows.append(
            {
                "alpha_deg": alpha,
                "theta_f_mean_deg": float(np.mean(finals)),
                "theta_f_sd_deg": float(np.std(finals, ddof=1)) if runs > 1 else 0.0,
            }
        )
    return rows


def _central(runs: int, counter: list[int]) -> float:
    base = _experiment("zesch_central_push_spread")
    finals = []
    for seed in range(runs):
        r = _run(base, seed)
        counter[0] += r["over_limit"]
        finals.append(math.degrees(r["pose"][2]))
    return float(np.std(finals, ddof=1)) if runs > 1 else 0.0


def _start(seed: int, limit_deg: float) -> float:
    return float(np.random.default_rng([seed, 9]).uniform(-limit_deg, limit_deg))


def _straight(runs: int, macro: str, counter: list[int]) -> dict[str, float]:
    base = _experiment("zesch_straight_push")
    goal = 500e-6
    ok, err_um, err_deg = 0, [], []
    for seed in range(runs):
        r = _run(_with_macro(_posed(base, _start(seed, 25.0)), macro), seed)
        counter[0] += r["over_limit"]
        e_um = abs(r["pose"][1] - goal) * 1e6
        e_deg = abs(math.degrees(r["pose"][2]))
        err_um.append(e_um)
        err_deg.append(e_deg)
        ok += r["status"] == "succeeded" and e_um <= SUCCESS_UM and e_deg <= SUCCESS_DEG
    return {
        "runs": runs,
        "success_rate": ok / runs,
        "error_um_p95": float(np.percentile(err_um, 95)),
        "error_deg_p95": float(np.percentile(err_deg, 95)),
    }


def _align(runs: int, macro: str, counter: list[int]) -> dict[str, float]:
    """The spread over the runs that ended ``succeeded`` (NaN with fewer than two), the
    reference's displacement over all of them."""
    base = _experiment("zesch_align")
    edge, angle, moved = [], [], []
    for seed in range(runs):
        r = _run(_with_macro(_posed(base, _start(seed, 10.0)), macro), seed)
        counter[0] += r["over_limit"]
        ref = r["reference"]
        moved.append(float(np.max(np.hypot(ref[:, 0] - ref[0, 0], ref[:, 1] - ref[0, 1]))) * 1e6)
        if r["status"] != "succeeded":
            continue
        _, y, theta = r["pose"]
        edge.append((y + HALF * math.cos(theta) - (ref[-1, 1] - APOTHEM)) * 1e6)
        angle.append(math.degrees(theta - ref[-1, 2]))

    def sd(values: list[float]) -> float:
        return float(np.std(values, ddof=1)) if len(values) > 1 else math.nan

    return {
        "runs": runs,
        "succeeded": len(edge),
        "spread_um": sd(edge),
        "spread_deg": sd(angle),
        "reference_displacement_um_max": float(np.max(moved)),
    }


def reproduce_zesch(
    runs: int = 50, progress: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Every figure over ``runs`` seeds (see the module docstring); the JSON of
    ``micropush reproduce zesch --json``."""
    say = progress or (lambda _: None)
    over = [0]
    say("orient (Table 1)")
    orient = {"paper_algorithm": _orient(runs, "orient_paper", over)}
    orient["micropush"] = _orient(runs, "orient", over)
    say("central pushes")
    central = _central(runs, over)
    say("straight push")
    straight = {
        "paper_algorithm": _straight(runs, "straight_push_paper", over),
        "micropush": _straight(runs, "straight_push", over),
    }
    say("alignment")
    align = {"paper_algorithm": _align(runs, "align_paper", over), "micropush": None}
    return {
        "straight_push": straight,
        "align": align,
        "orient_table1": orient,
        "central_push_spread_deg": central,
        "runs_over_force_limit": over[0],
        "paper": PAPER,
    }

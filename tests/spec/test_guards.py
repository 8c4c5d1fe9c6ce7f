"""Guards (``when:``), variables and ``set``, loop bounds, reachability and awaited
events: checked at load with the field's line and column, run by the executor."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
from repo_paths import REPO

from micropush import cli
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.runtime import run_experiment
from micropush.spec import ExpressionError, check_expression, evaluate
from micropush.spec.expressions import MAX_CHARS, EventView, PoseView

ROOT = REPO.root
BASE = (ROOT / "experiments" / "push_once.yaml").read_text()
HEAD = BASE[: BASE.index("# Judged on the camera")]


def _file(tmp_path: Path, run: str, name: str = "e.yaml") -> Path:
    """push_once's part and world with ``run`` (YAML, indented as under ``run:``)."""
    path = tmp_path / name
    path.write_text(HEAD + "run:\n" + textwrap.indent(textwrap.dedent(run).strip() + "\n", "  "))
    return path


#: The first two states of every machine here: tare, then touch the near edge.
TOUCH = """  tare:
    action: {kind: tare}
    on: {done: approach}
  approach:
    action: {kind: approach, edge: near, standoff: "50 um", max_distance: "200 um"}
    on: {contact: NEXT, distance: failed}
"""


def _run(path: Path, tmp_path: Path):  # type: ignore[no-untyped-def]
    """Load and run an experiment file on the simulated profile, into tmp_path/run."""
    experiment = load_experiment(path)
    return run_experiment(
        experiment, resolve_profile("simulated"), resolve_macro, out_dir=tmp_path / "run"
    )


STEPS = (
    """
initial: tare
variables:
  pushed: "0 um"
values:
  step: "20 um"
  goal: "60 um"
states:
"""
    + TOUCH.replace("NEXT", "push")
    + """  push:
    max_visits: 10
    action: {kind: move, distance: "20 um"}
    on: {done: count}
  count:
    action:
      kind: set
      values: {pushed: "pushed + step"}
    on:
      done:
        - when: "pushed < goal - 1 * um"
          to: push
        - to: succeeded
"""
)


def _validate(path: Path, capsys: pytest.CaptureFixture[str]) -> list[str]:
    assert cli.main(["validate", str(path)]) == 2
    return capsys.readouterr().out.strip().splitlines()


def _line_of(path: Path, needle: str) -> int:
    return next(i for i, t in enumerate(path.read_text().splitlines(), 1) if needle in t)


def test_a_guarded_loop_pushes_until_its_variable_reaches_the_goal(tmp_path: Path) -> None:
    path = _file(tmp_path, STEPS)
    result = _run(path, tmp_path)
    assert result.summary.status == "succeeded", result.summary.reason
    rows = [
        json.loads(x) for x in (tmp_path / "run" / "transitions.jsonl").read_text().splitlines()
    ]
    pushes = [r for r in rows if r["from"] == "push"]
    assert len(pushes) == 3
    assert [r["to"] for r in rows if r["from"] == "count"] == ["push", "push", "succeeded"]


def test_max_visits_ends_a_loop_as_failed(tmp_path: Path) -> None:
    path = _file(tmp_path, STEPS.replace("max_visits: 10", "max_visits: 2"))
    result = _run(path, tmp_path)
    assert result.summary.status == "failed"
    assert "entered more than 2 times" in result.summary.reason


@pytest.mark.parametrize(
    ("change", "needle", "message"),
    [
        (("pushed < goal - 1 * um", "pushed < gaol"), "when:", "unknown name 'gaol'"),
        (("pushed < goal - 1 * um", "pushed + 1"), "when:", "expected a condition"),
        (("pushed < goal - 1 * um", "event.type + 1 > 0"), "when:", "type error"),
        (("pushed < goal - 1 * um", "pose.z > 0"), "when:", "unknown field pose.z"),
        (("pushed < goal - 1 * um", "__import__('os')"), "when:", "unknown function"),
        (('{pushed: "pushed + step"}', "{count: 1}"), "values: {", "not a variable"),
        (('{pushed: "pushed + step"}', '{pushed: "step * side"}'), "values: {", "unknown name"),
        (("          to: push", "          to: pusj"), "to: pusj", "no state 'pusj'"),
    ],
)
def test_bad_guards_and_sets_are_one_located_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    change: tuple[str, str],
    needle: str,
    message: str,
) -> None:
    assert change[0] in STEPS
    path = _file(tmp_path, STEPS.replace(*change))
    (line,) = _validate(path, capsys)
    assert line.startswith(f"{path}:{_line_of(path, needle)}:"), line
    assert message in line


def test_a_loop_with_no_bound_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    unbounded = STEPS.replace("    max_visits: 10\n", "").replace(
        """      done:
        - when: "pushed < goal - 1 * um"
          to: push
        - to: succeeded""",
        "      done: push",
    )
    path = _file(tmp_path, unbounded)
    (line,) = _validate(path, capsys)
    assert "a loop with no bound: push -> count" in line
    row = _line_of(path, "    push:")
    assert any(line.startswith(f"{path}:{n}:") for n in (row, row + 1)), line
    bounded = unbounded.replace("  push:\n", "  push:\n    max_visits: 3\n")
    assert cli.main(["validate", str(_file(tmp_path, bounded, "ok.yaml"))]) == 0


def test_an_unreachable_state_and_an_unhandled_event_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    orphan = (
        STEPS
        + """  spare:
    action: {kind: wait, duration: "1 ms"}
    on: {done: succeeded}
"""
    )
    (line,) = _validate(_file(tmp_path, orphan), capsys)
    assert "no state leads to 'spare'" in line
    waits = STEPS.replace(
        'action: {kind: move, distance: "20 um"}',
        'action: {kind: move, distance: "20 um", until: [obstacle]}',
    )
    (line,) = _validate(_file(tmp_path, waits, "w.yaml"), capsys)
    assert "waits for 'obstacle' but the state has no exit for it" in line


def test_a_guard_sees_the_event_and_the_pose() -> None:
    names = {"event": EventView("obstacle", 1.5, 3e-6), "pose": PoseView(0.0, 1e-4, 0.2)}
    assert evaluate('event.type == "obstacle" and event.value > 2 * uN', names) is True
    assert evaluate("abs(pose.theta) > 6 * deg", names) is True
    assert evaluate("pose.y / um", names) == pytest.approx(100.0)


def test_expressions_are_bounded() -> None:
    with pytest.raises(ExpressionError, match="at most"):
        check_expression("1 + " * MAX_CHARS + "1", {}, "number")
    with pytest.raises(ExpressionError, match="at most 120 terms"):
        check_expression("+".join(["1"] * 70), {}, "number")
    with pytest.raises(ExpressionError, match="not allowed"):
        check_expression("[x for x in (1, 2)]", {}, "number")
    with pytest.raises(ExpressionError):
        evaluate("9 ** 9 ** 9", {})


TIMED = (
    """
initial: tare
states:
"""
    + TOUCH.replace("NEXT", "push")
    + """  push:
    timeout: "50 ms"
    action: {kind: move, distance: "300 um"}
    on: {done: failed, timeout: rest}
  rest:
    timeout: "20 ms"
    action: {kind: wait, duration: "1 s"}
    on: {done: failed, timeout: succeeded}
"""
)


def _transitions(run: Path) -> list[dict[str, object]]:
    return [json.loads(x) for x in (run / "transitions.jsonl").read_text().splitlines()]


def test_a_state_times_out_and_motion_stops(tmp_path: Path) -> None:
    path = _file(tmp_path, TIMED)
    result = _run(path, tmp_path)
    assert result.summary.status == "succeeded", result.summary.reason
    rows = _transitions(tmp_path / "run")
    entered = next(r["t"] for r in rows if r["to"] == "push")
    left = next(r for r in rows if r["from"] == "push")
    assert left["event"] == "timeout" and left["to"] == "rest"
    assert 0.05 <= left["t"] - entered < 0.06
    rested = next(r for r in rows if r["from"] == "rest")
    assert rested["event"] == "timeout"
    assert rested["t"] - left["t"] == pytest.approx(0.02, abs=1e-3)


def test_an_enclosing_state_s_timeout_ends_its_macro(tmp_path: Path) -> None:
    run = """
initial: tare
states:
  tare:
    action: {kind: tare}
    on: {done: pushing}
  pushing:
    use: approach_push_retract
    timeout: "0.5 s"
    on: {succeeded: failed, failed: failed, timeout: succeeded}
"""
    result = _run(_file(tmp_path, run), tmp_path)
    assert result.summary.status == "succeeded", result.summary.reason
    rows = _transitions(tmp_path / "run")
    inner = [r for r in rows if r["machine"] != "run"]
    assert inner[-1]["to"] == "failed" and inner[-1]["event"] == "timeout"
    outer = rows[-1]
    assert outer["from"] == "pushing" and outer["event"] == "timeout"


def test_a_timeout_needs_an_exit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _file(tmp_path, TIMED.replace("on: {done: failed, timeout: rest}", "on: {done: rest}"))
    (line,) = _validate(path, capsys)
    assert "the state waits for 'timeout' but has no exit for it" in line


COMPUTED = (
    """
initial: tare
variables:
  step: "10 um"
states:
"""
    + TOUCH.replace("NEXT", "grow")
    + """  grow:
    action: {kind: set, values: {step: "step * 3"}}
    on: {done: push}
  push:
    action: {kind: move, distance: "$step"}
    on: {done: succeeded}
"""
)


def _moved(run: Path, state: str) -> float:
    ends = [
        json.loads(x) for x in (run / "events.jsonl").read_text().splitlines() if '"move_end"' in x
    ]
    return next(e["value"] for e in ends if e["state"] == state)


def test_an_action_reads_a_variable_when_its_state_runs(tmp_path: Path) -> None:
    result = _run(_file(tmp_path, COMPUTED), tmp_path)
    assert result.summary.status == "succeeded", result.summary.reason
    assert _moved(tmp_path / "run", "run.push") == pytest.approx(30e-6, abs=0.1e-6)


def test_a_computed_value_out_of_range_aborts_the_run(tmp_path: Path) -> None:
    path = _file(tmp_path, COMPUTED.replace('"step * 3"', '"-step"'))
    result = _run(path, tmp_path)
    assert result.summary.status == "aborted"
    assert "run.push: its action from the variables: distance" in result.summary.reason


def test_a_variable_reference_is_checked_with_the_initial_value(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _file(tmp_path, COMPUTED.replace('step: "10 um"', 'step: "10 uN"'))
    (line,) = _validate(path, capsys)
    assert "distance: expected a length" in line


def test_an_expression_sees_the_part_s_size() -> None:
    from micropush.spec import ShapeSpec
    from micropush.spec.expressions import PartView

    hexagon = PartView.of(
        ShapeSpec.model_validate({"regular": {"sides": 6, "side": "300 um"}}).vertices()
    )
    assert hexagon.near_edge == pytest.approx(300e-6)
    assert hexagon.width == pytest.approx(600e-6)
    assert hexagon.height == pytest.approx(300e-6 * 3**0.5)
    wide = PartView.of(
        ShapeSpec.model_validate({"rectangle": {"width": "800 um", "height": "200 um"}}).vertices()
    )
    assert (wide.width, wide.height, wide.near_edge) == pytest.approx((800e-6, 200e-6, 800e-6))
    names = {"part": wide, "d": 200e-6}
    assert evaluate("min(d, 0.4 * part.near_edge)", names) == pytest.approx(200e-6)
    assert evaluate("min(d, 0.4 * part.height)", names) == pytest.approx(80e-6)
    with pytest.raises(ExpressionError, match=r"unknown field part\.depth; expected one of"):
        check_expression("part.depth > 0", {"d": 1.0}, "number")

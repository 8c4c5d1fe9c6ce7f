"""``micropush bench stream``: the figures from a record, and the command run short."""

from __future__ import annotations

import json

import numpy as np
import pytest

from micropush.bench.stream import FOLLOW_STEP_M, follow_figures
from micropush.cli import main
from micropush.loader import resolve_profile

RATE = 10_000.0


def _zigzag(lag: int, hold: int = 0) -> tuple[np.ndarray, list[dict[str, object]]]:
    """A stage that reverses along y ``lag`` samples after each command (and holds still
    ``hold`` samples at each reversal), with its command records."""
    every, changes, v = 330, 6, 0.1e-3
    events: list[dict[str, object]] = [{"type": "move", "sample": 0}]
    for k in range(changes):
        events.append(
            {
                "type": "command",
                "detail": "velocity",
                "sample": k * every,
                "velocity_um_per_s": [100.0, 100.0 * (-1) ** k],
            }
        )
    n = changes * every
    s = np.arange(n)
    k = np.maximum(0, (s - lag) // every)
    vy = v * (-1.0) ** k
    vy[((s - lag) % every < hold) & (s >= lag + every)] = 0.0  # held after each reversal
    y = np.concatenate([[0.0], np.cumsum(vy[1:]) / RATE])
    xy = np.column_stack([s * v / RATE, y])
    events.append({"type": "move_end", "sample": n - 1})
    return xy, events


@pytest.mark.parametrize("lag", [5, 40])
def test_follow_is_the_time_to_come_back_by_the_step(lag: int) -> None:
    xy, events = _zigzag(lag)
    figures = follow_figures(xy, RATE, events)
    assert figures["changes"] == 5 and figures["followed"] == 5
    # back by FOLLOW_STEP_M at 0.1 mm/s after the reversal
    expected = (lag + int(np.ceil(FOLLOW_STEP_M / (0.1e-3 / RATE))) + 1) / RATE * 1e3
    assert figures["follow_ms_median"] == pytest.approx(expected, abs=0.11)
    assert figures["stops"] == 0 and figures["false_events"] == 0


def test_a_stage_that_holds_still_between_changes_counts_as_stops() -> None:
    xy, events = _zigzag(5, hold=int(0.012 * RATE))
    xy[:, 0] = 0.0  # and x does not run on
    # held at each of the 5 reversals; the last comes after the last command, where the
    # stream's end would bring the stage to rest anyway, and is not counted
    assert follow_figures(xy, RATE, events)["stops"] == 4


def test_detector_events_and_re_arming_count_as_false() -> None:
    xy, events = _zigzag(5)
    events += [{"type": "contact", "sample": 500}, {"type": "move", "sample": 600}]
    assert follow_figures(xy, RATE, events)["false_events"] == 2


def test_bench_stream_json_on_the_simulated_profile(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "stream", "--profile", "simulated", "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    figures = json.loads(lines[-1])
    assert set(figures) == {"simulated"}
    sim = figures["simulated"]
    assert set(sim) == {"changes", "follow_ms_median", "follow_ms_p95", "stops", "false_events"}
    assert sim["changes"] >= 59 and sim["stops"] == 0 and sim["false_events"] == 0
    # within one servo period of the sensitive axis plus one sample
    y = resolve_profile("simulated").stages.y
    assert sim["follow_ms_p95"] <= 1e3 * (1.0 / float(y.bandwidth) + 1e-4)
    assert lines[0].startswith("profile")


def test_bench_stream_refuses_a_profile_that_is_not_built_in(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "stream", "--profile", "nowhere"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--profile" in err[0]

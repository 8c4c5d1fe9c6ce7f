"""``micropush reproduce zesch``: a short run of the whole reproduction."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from micropush import cli
from micropush.bench.zesch import condition_jobs, figure_jobs, run_all


def test_a_short_reproduction_prints_every_figure(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    plots = tmp_path / "plots"
    args = ["reproduce", "zesch", "--runs", "2", "--jobs", "2", "--plots", str(plots), "--json"]
    assert cli.main(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    r = json.loads(lines[-1])
    for key in ("paper_algorithm", "micropush"):
        s = r["straight_push"][key]
        assert s["runs"] == 2 and 0.0 <= s["success_rate"] <= 1.0
        assert s["error_um_p95"] >= 0.0 and s["error_deg_p95"] >= 0.0
    for key in ("paper_algorithm", "micropush"):
        a = r["align"][key]
        assert a["runs"] == 2 and 0 <= a["succeeded"] <= 2
        assert a["reference_displacement_um_max"] >= 0.0
        assert a["spread_um"] is None or a["spread_um"] >= 0.0
    assert set(r["parts"]) == {"hexagon_300", "square_300", "square_1000"}
    for part in r["parts"].values():
        assert part["micropush"]["runs"] == 2 and 0.0 <= part["micropush"]["success_rate"] <= 1
    table = r["orient_table1"]["paper_algorithm"]
    assert [row["alpha_deg"] for row in table] == [0.0, 30.0, 45.0]
    means = [row["theta_f_mean_deg"] for row in table]
    assert -30.0 < means[0] < means[1] < means[2] < 0.0
    assert isinstance(r["runs_over_force_limit"], int)
    text = "\n".join(lines[:-1])
    assert "Table 1, alpha 45 deg" in text and "align: spread of the edge (um)" in text
    assert "straight push, square 1000 um: success" in text
    names = sorted(p.name for p in plots.iterdir())
    assert names == [
        "fig5_central_push.png",
        "fig7_straight_push.png",
        "fig8_align_force.png",
        "fig9_align.png",
    ]
    assert all((plots / n).stat().st_size > 10_000 for n in names)


def test_the_runs_do_not_depend_on_the_processes() -> None:
    jobs = [job for job in figure_jobs(2, 0) if job.group == ("central",)]
    one, two = run_all(jobs, 1), run_all(jobs, 2)
    for a, b in zip(one, two, strict=True):
        assert a.status == b.status
        np.testing.assert_array_equal(a.pose, b.pose)
    assert not np.array_equal(one[0].pose, one[1].pose)  # the seeds differ


def test_too_few_runs_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["reproduce", "zesch", "--runs", "1"]) == 2
    assert capsys.readouterr().err.strip() == "command line: --runs: expected at least 2 runs"


def test_the_condition_grid_runs_the_macros_at_each_condition(
    capsys: pytest.CaptureFixture[str],
) -> None:
    args = ["reproduce", "zesch", "--conditions", "noise_3", "--runs", "2", "--json"]
    assert cli.main(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    r = json.loads(lines[-1])
    assert list(r) == ["noise_3"]
    row = r["noise_3"]
    assert row["straight_push"]["runs"] == 2 and row["align"]["runs"] == 2
    assert lines[1].startswith("noise_3")


def test_a_condition_changes_the_profile_and_the_scene() -> None:
    from micropush.bench.traces import CONDITIONS

    [straight, *_] = condition_jobs(1, [CONDITIONS["sticky_heavy_stiff"]])
    assert straight.condition.stiffness == 32.0
    scene, part = straight.data["scene"], straight.data["workpiece"]
    assert scene["friction"]["kinetic"] == pytest.approx(0.7)
    assert part["weight"] == "3.3000000000000003 uN"
    assert straight.data["run"]["with"]["speed"] == "0.2 mm/s"
    [small, *_] = condition_jobs(1, [CONDITIONS["part_300"]])
    assert small.data["workpiece"]["shape"] == {
        "rectangle": {"width": "300.0 um", "height": "300.0 um"}
    }


def test_only_some_figures(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["reproduce", "zesch", "--only", "central", "--runs", "2", "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    r = json.loads(lines[-1])
    assert "central_push_spread_deg" in r and "straight_push" not in r
    assert lines[1].startswith("central push 500 um")
    assert cli.main(["reproduce", "zesch", "--only", "central,bogus"]) == 2
    assert capsys.readouterr().err.strip() == (
        "command line: --only: unknown figure bogus; expected some of: orient, central, "
        "straight, align, parts"
    )

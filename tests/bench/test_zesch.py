"""``micropush reproduce zesch``: a short run of the whole reproduction."""

from __future__ import annotations

import json

import pytest

from micropush import cli


def test_a_short_reproduction_prints_every_figure(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["reproduce", "zesch", "--runs", "2", "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    r = json.loads(lines[-1])
    for key in ("paper_algorithm", "micropush"):
        s = r["straight_push"][key]
        assert s["runs"] == 2 and 0.0 <= s["success_rate"] <= 1.0
        assert s["error_um_p95"] >= 0.0 and s["error_deg_p95"] >= 0.0
    a = r["align"]["paper_algorithm"]
    assert a["runs"] == 2 and 0 <= a["succeeded"] <= 2
    assert a["reference_displacement_um_max"] >= 0.0
    assert a["spread_um"] is None or a["spread_um"] >= 0.0
    table = r["orient_table1"]["paper_algorithm"]
    assert [row["alpha_deg"] for row in table] == [0.0, 30.0, 45.0]
    means = [row["theta_f_mean_deg"] for row in table]
    assert -30.0 < means[0] < means[1] < means[2] < 0.0
    assert isinstance(r["runs_over_force_limit"], int)
    text = "\n".join(lines[:-1])
    assert "Table 1, alpha 45 deg" in text and "align: spread of the edge (um)" in text


def test_too_few_runs_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["reproduce", "zesch", "--runs", "1"]) == 2
    assert capsys.readouterr().err.strip() == "command line: --runs: expected at least 2 runs"

"""Bad detector configuration in YAML: one located line and exit 2 (issue: bad input)."""

from __future__ import annotations

from pathlib import Path

import pytest

from micropush.cli import main

HEAD = [
    "name: bad",
    "workpiece:",
    "  shape:",
    '    rectangle: {width: "500 um", height: "500 um"}',
    "run:",
    "  use: approach_push_retract",
    "detectors:",
    "  obstacle:",
]


def check(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    body: list[str],
    line: int,
    column: int,
    field: str,
    words: str,
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("\n".join(HEAD + body) + "\n")
    status = main(["validate", str(path)])
    out = capsys.readouterr()
    assert status == 2
    assert "Traceback" not in out.out + out.err
    lines = out.out.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{path}:{line}:{column}: {field}: "), lines[0]
    assert words in lines[0]


@pytest.mark.parametrize(
    ("body", "line", "column", "field", "words"),
    [
        (
            ["    kind: ratio", '    tau_fast: "0 ms"'],
            10,
            15,
            "detectors.obstacle.tau_fast",
            "positive",
        ),
        (["    kind: ratio", "    ratio: 1.0"], 10, 12, "detectors.obstacle.ratio", "> 1"),
        (
            ["    kind: threshold", '    threshold: "-1 uN"'],
            10,
            16,
            "detectors.obstacle.threshold",
            "negative",
        ),
        (["    kind: median"], 9, 11, "detectors.obstacle.kind", "median"),
        (
            ["    kind: envelope", '    offset: "2 um"'],
            10,
            13,
            "detectors.obstacle.offset",
            "force",
        ),
        (["    kind: level", "    floor: 0.3"], 10, 12, "detectors.obstacle.floor", "unit"),
        (["    kind: level", "    k_sigma: -1"], 10, 14, "detectors.obstacle.k_sigma", "negative"),
        (["    kind: level", "    release: 1.5"], 10, 14, "detectors.obstacle.release", "< 1"),
        (
            ["    kind: level", '    hold_travel: "1 ms"'],
            10,
            18,
            "detectors.obstacle.hold_travel",
            "length",
        ),
        (
            ["    kind: cusum", "    direction: sideways"],
            10,
            16,
            "detectors.obstacle.direction",
            "rising",
        ),
        (
            ["    kind: ratio", '    tau_fast: "20 ms"', '    tau_slow: "10 ms"'],
            11,
            15,
            "detectors.obstacle.tau_slow",
            "longer than tau_fast",
        ),
        (
            ["    kind: cusum", '    tau_fast: "80 ms"'],
            9,
            5,
            "detectors.obstacle.tau_slow",
            "longer than tau_fast",
        ),
        (["    kind: envelope", "    calm: 5"], 10, 11, "detectors.obstacle.calm", "< 1"),
        (
            ["    kind: envelope", '    tau_min: "2 ms"', '    tau_max: "1 ms"'],
            11,
            14,
            "detectors.obstacle.tau_max",
            "below tau_min",
        ),
    ],
    ids=[
        "tau<=0",
        "ratio<=1",
        "negative threshold",
        "unknown kind",
        "wrong dimension",
        "bare number",
        "negative k_sigma",
        "release above 1",
        "travel as a time",
        "bad direction",
        "slow not above fast",
        "default slow below fast",
        "calm not below 1",
        "tau range",
    ],
)
def test_bad_detector_config(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    body: list[str],
    line: int,
    column: int,
    field: str,
    words: str,
) -> None:
    check(tmp_path, capsys, body, line, column, field, words)

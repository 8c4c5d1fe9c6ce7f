"""Bad input of every kind ends in ``file:line:column: field: message`` and exit 2.

Each case writes a small file and checks the exact line and column of the
offending node as reported by ``micropush validate``.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest
from repo_paths import REPO

from micropush.cli import main

BASE = [
    "name: bad",
    "profile: simulated",
    "workpiece:",
    "  shape:",
    '    rectangle: {width: "500 um", height: "500 um"}',
    '  weight: "1.1 uN"',
    "run:",
    "  use: approach_push_retract",
]


def experiment(
    tmp_path: Path,
    replace: dict[int, str | None] | None = None,
    insert: dict[int, str] | None = None,
) -> Path:
    """BASE with 1-based lines replaced (None deletes) or inserted after line n."""
    lines: list[str] = []
    for n, line in enumerate(BASE, start=1):
        new = (replace or {}).get(n, line)
        if new is not None:
            lines.append(new)
        if insert and n in insert:
            lines.append(insert[n])
    path = tmp_path / "bad.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def validate(path: Path, capsys: pytest.CaptureFixture[str]) -> list[str]:
    """Run ``micropush validate path``; check exit 2 and no traceback; return stdout lines."""
    status = main(["validate", str(path)])
    captured = capsys.readouterr()
    assert status == 2
    assert "Traceback" not in captured.out + captured.err
    return captured.out.splitlines()


def test_base_is_valid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path)
    assert main(["validate", str(path)]) == 0
    assert capsys.readouterr().out == f"{path}: ok (experiment)\n"


def test_wrong_unit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path, {6: '  weight: "2 um"'})
    assert validate(path, capsys) == [
        f'{path}:6:11: workpiece.weight: expected a force (e.g. "2 uN"), got a length'
    ]


def test_wrong_unit_via_python_m(tmp_path: Path) -> None:
    path = experiment(tmp_path, {6: '  weight: "2 um"'})
    env = {**os.environ, "PYTHONPATH": str(REPO.root)}
    proc = subprocess.run(
        [sys.executable, "-m", "micropush", "validate", str(path)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stdout == (
        f'{path}:6:11: workpiece.weight: expected a force (e.g. "2 uN"), got a length\n'
    )
    assert "Traceback" not in proc.stdout + proc.stderr


def test_missing_unit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path, {6: "  weight: 1.1"})
    assert validate(path, capsys) == [
        f'{path}:6:11: workpiece.weight: expected a force with a unit, e.g. "2 uN"'
    ]


def test_missing_required_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path, {4: '  thickness: "200 um"', 5: None})
    assert validate(path, capsys) == [f"{path}:4:3: workpiece.shape: missing required field"]


def test_unknown_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path, insert={6: "  colour: red"})
    assert validate(path, capsys) == [
        f"{path}:7:3: workpiece.colour: unknown field 'colour';"
        " expected one of: nominal_pose, shape, thickness, weight"
    ]


def test_non_convex_polygon(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    polygon = '[["0 um", "0 um"], ["100 um", "0 um"], ["50 um", "10 um"], ["100 um", "100 um"]]'
    path = experiment(tmp_path, {5: f"    polygon: {polygon}"})
    assert validate(path, capsys) == [
        f"{path}:5:14: workpiece.shape.polygon: polygon is not convex at vertex [2]"
    ]


@pytest.mark.parametrize(
    ("polygon", "message"),
    [
        (
            '[["0 um", "0 um"], ["5 um", "0 um"], ["9 um", "0 um"]]',
            "polygon has (almost) zero area",
        ),
        ('[["0 um", "0 um"], ["0 um", "0 um"], ["9 um", "9 um"]]', "vertex [1] repeats vertex [0]"),
        ('[["0 um", "0 um"], ["5 um", "0 um"]]', "expected at least 3 vertices, got 2"),
    ],
    ids=["zero-area", "repeated-vertex", "two-vertices"],
)
def test_degenerate_polygon(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], polygon: str, message: str
) -> None:
    path = experiment(tmp_path, {5: f"    polygon: {polygon}"})
    assert validate(path, capsys) == [f"{path}:5:14: workpiece.shape.polygon: {message}"]


@pytest.mark.parametrize("value", [".inf", "-.inf", ".nan"])
@pytest.mark.parametrize(
    ("group", "field"),
    [("friction", "kinetic"), ("friction", "static_ratio"), ("field", "variation")],
)
def test_plain_numbers_must_be_finite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], group: str, field: str, value: str
) -> None:
    path = experiment(tmp_path, insert={6: f"scene:\n  {group}:\n    {field}: {value}"})
    assert validate(path, capsys) == [
        f"{path}:9:{7 + len(field)}: scene.{group}.{field}: expected a finite number"
    ]


def test_negative_seed_in_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path, insert={2: "seed: -1"})
    assert validate(path, capsys) == [f"{path}:3:7: seed: must not be negative"]


def test_negative_seed_on_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = experiment(tmp_path)
    status = main(["run", str(path), "--seed", "-1", "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert status == 2
    assert "Traceback" not in captured.out + captured.err
    lines = (captured.out + captured.err).strip().splitlines()
    assert lines == ["command line: --seed: expected a seed >= 0"]
    assert not (tmp_path / "out").exists()


def test_negative_stiffness(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "profile.yaml"
    path.write_text('name: stiff\nkind: simulated\npusher:\n  stiffness: "-8 N/m"\n')
    assert validate(path, capsys) == [f"{path}:4:14: pusher.stiffness: must be positive"]


def test_baseline_band_of_the_wrong_dimension(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "profile.yaml"
    path.write_text('name: drift\nkind: simulated\nbaseline:\n  band: "0.15 um"\n')
    (line,) = validate(path, capsys)
    assert line.startswith(f"{path}:4:9: baseline.band: ")
    assert "force" in line


def test_unknown_macro_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path, {8: "  use: nosuch"})
    [line] = validate(path, capsys)
    assert line.startswith(f"{path}:8:8: run.use: unknown macro 'nosuch'; built-in macros: ")
    assert "approach_push_retract" in line


def test_unknown_profile_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path, {2: "profile: nosuch"})
    [line] = validate(path, capsys)
    assert line.startswith(f"{path}:2:10: profile: unknown profile 'nosuch'; built-in profiles: ")
    assert "simulated" in line


def test_yaml_syntax_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path, {6: "  weight: a: b"})
    assert validate(path, capsys) == [
        f"{path}:6:12: invalid YAML: mapping values are not allowed here"
    ]


def test_not_yaml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "noise.yaml"
    data = random.Random(4).randbytes(512)
    path.write_bytes(data)
    nul = data.index(0)
    line = data.count(b"\n", 0, nul) + 1
    column = nul - (data.rfind(b"\n", 0, nul) + 1) + 1
    assert validate(path, capsys) == [
        f"{path}:{line}:{column}: not a YAML file: binary content (a NUL byte)"
    ]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "file is empty"),
        ("# only a comment\n", "file is empty"),
        ("- a\n- b\n", "not a YAML mapping of 'key: value' lines (got a list)"),
        ("just words\n", "not a YAML mapping of 'key: value' lines (got a single value)"),
    ],
)
def test_empty_or_not_a_mapping(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, message: str
) -> None:
    path = tmp_path / "odd.yaml"
    path.write_text(content)
    assert validate(path, capsys) == [f"{path}:1:1: {message}"]


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "absent.yaml"
    assert validate(path, capsys) == [f"{path}:1:1: file not found"]


def test_out_naming_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path)
    afile = tmp_path / "afile"
    afile.write_text("not a run\n")
    status = main(["run", str(path), "--out", str(afile)])
    captured = capsys.readouterr()
    assert status == 2
    assert (captured.out + captured.err).strip().splitlines() == [
        f"command line: --out: {afile} is a file; expected a run directory"
    ]
    assert afile.read_text() == "not a run\n"


def test_out_that_cannot_be_created(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path)
    afile = tmp_path / "afile"
    afile.write_text("")
    status = main(["run", str(path), "--out", str(afile / "run")])
    captured = capsys.readouterr()
    assert status == 2
    assert (captured.out + captured.err).strip().splitlines() == [
        f"command line: --out: cannot create {afile / 'run'}: Not a directory"
    ]


def test_default_run_dir_that_cannot_be_created(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    path = experiment(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    (work / "runs").write_text("")  # where the run directories would go
    monkeypatch.chdir(work)
    status = main(["run", str(path)])
    captured = capsys.readouterr()
    assert status == 2
    (line,) = (captured.out + captured.err).strip().splitlines()
    assert line.startswith("command line: --out: cannot create the run directory runs/bad-")
    assert line.endswith(": Not a directory; name one with --out")

"""Hostile and odd files: bounded YAML, foreign encodings, files of the wrong kind, huge
counts. Each is one located line and exit status 2, decided at once."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from test_bad_input import BASE, experiment, validate

from micropush.cli import main
from micropush.loader import MAX_DEPTH, MAX_FILE_BYTES, MAX_VALUES
from micropush.resources import builtin_file


def _decided_fast(path: Path, capsys: pytest.CaptureFixture[str]) -> list[str]:
    t0 = time.perf_counter()
    lines = validate(path, capsys)
    assert time.perf_counter() - t0 < 2.0
    return lines


def test_an_alias_bomb_is_refused_where_it_grows_too_big(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bomb = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    bomb += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(bomb + BASE) + "\n")
    (line,) = _decided_fast(path, capsys)
    # 10**5 values are reached within a4 (10**5 x's): line 5, at its 10th alias
    assert line.startswith(f"{path}:5:")
    assert line.endswith(f"expands to more than {MAX_VALUES} values (aliases of aliases?)")


def test_deep_nesting_is_refused_at_the_level_too_deep(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = experiment(tmp_path, insert={1: "description: " + "[" * 500 + "]" * 500})
    (line,) = _decided_fast(path, capsys)
    column = len("description: ") + MAX_DEPTH  # the root mapping is the first level
    assert line == f"{path}:2:{column}: nested more than {MAX_DEPTH} levels deep"


def test_a_file_too_big_is_refused_before_it_is_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = experiment(tmp_path, insert={1: "description: " + "x" * MAX_FILE_BYTES})
    (line,) = _decided_fast(path, capsys)
    assert line == f"{path}:1:1: file is 1.0 MB; a micropush YAML file is at most 1 MB"


@pytest.mark.parametrize(
    ("text", "field", "bound"),
    [
        ("  supports: {count: 100000000}", "scene.supports.count", "1000"),
        ("  field: {modes: 1000000}", "scene.field.modes", "256"),
    ],
)
def test_huge_counts_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, field: str, bound: str
) -> None:
    path = experiment(tmp_path, insert={6: "scene:\n" + text})
    (line,) = _decided_fast(path, capsys)
    assert line.startswith(f"{path}:8:")
    assert f"{field}: " in line and bound in line


def test_a_machine_of_too_many_states_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    states = [
        f"    s{i}: {{action: {{kind: wait, duration: 1 ms}}, on: {{done: s{i + 1}}}}}"
        for i in range(1100)
    ]
    states.append("    s1100: {action: {kind: wait, duration: 1 ms}, on: {done: succeeded}}")
    lines = [*BASE[:6], "run:", "  initial: s0", "  states:", *states]
    path = tmp_path / "many.yaml"
    path.write_text("\n".join(lines) + "\n")
    (line,) = _decided_fast(path, capsys)
    assert line == f"{path}:10:5: run.states: expected at most 1000 entries"


def test_a_latin_1_file_names_the_line_of_its_first_foreign_byte(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "latin.yaml"
    text = "\n".join([*BASE[:5], "# Kalibrierung für 20 °C", *BASE[5:]]) + "\n"
    path.write_bytes(text.encode("latin-1"))
    assert validate(path, capsys) == [
        f"{path}:6:17: not UTF-8: byte 0xfc (a Latin-1 or Windows-1252 file? save it as UTF-8)"
    ]


@pytest.mark.parametrize("bom", [True, False])
def test_a_utf_16_file_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bom: bool
) -> None:
    path = tmp_path / "wide.yaml"
    text = "\n".join(BASE) + "\n"
    path.write_bytes(text.encode("utf-16" if bom else "utf-16-le"))
    (line,) = validate(path, capsys)
    if bom:
        assert line == (
            f"{path}:1:1: the file is UTF-16 (it starts with a UTF-16 byte-order mark); "
            "save it as UTF-8"
        )
    else:
        assert line == f"{path}:1:2: a NUL byte: UTF-16 without a byte-order mark? save it as UTF-8"


def test_a_control_character_is_located(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = experiment(tmp_path, {1: "name: b\x07ad"})
    assert validate(path, capsys) == [
        f"{path}:1:8: a character YAML does not allow: '\\x07' (U+0007)"
    ]


def test_a_file_of_the_wrong_kind_says_what_it_is(capsys: pytest.CaptureFixture[str]) -> None:
    exp, prof = (
        builtin_file("experiments", "push_once"),
        builtin_file("hardware_profiles", "simulated"),
    )
    assert main(["run", str(exp), "--profile", str(exp)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.endswith(
        ": run: this file is an experiment (it has 'run:'), not a hardware profile"
    )
    assert main(["run", str(prof)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.endswith(
        ": kind: this file is a hardware profile (it has 'kind:'), not an experiment"
    )
    assert line.startswith(f"{prof}:")


def test_command_line_errors_carry_no_made_up_location(
    capsys: pytest.CaptureFixture[str],
) -> None:
    exp = builtin_file("experiments", "push_once")
    assert main(["run", str(exp), "--profile", "nosuch"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("command line: --profile: unknown profile 'nosuch'")

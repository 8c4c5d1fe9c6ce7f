"""``micropush validate`` and ``micropush schema``, and the CLI's error handling."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from repo_paths import REPO

from micropush import cli
from micropush.errors import HardwareError

ROOT = REPO.root
EXAMPLE = ROOT / "experiments" / "push_once.yaml"


def test_validate_ok(capsys: pytest.CaptureFixture[str]) -> None:
    files = [
        EXAMPLE,
        ROOT / "macros" / "approach_push_retract.yaml",
        ROOT / "hardware_profiles" / "simulated.yaml",
    ]
    assert cli.main(["validate", *map(str, files)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [
        f"{files[0]}: ok (experiment)",
        f"{files[1]}: ok (macro)",
        f"{files[2]}: ok (profile)",
    ]


def test_validate_reports_bad_files_and_checks_the_rest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: p\nkind: simulated\nblock: 3\n")
    assert cli.main(["validate", str(bad), str(EXAMPLE)]) == 2
    out = capsys.readouterr().out.splitlines()
    assert out == [
        f'{bad}:3:8: block: expected a time with a unit, e.g. "20 ms"',
        f"{EXAMPLE}: ok (experiment)",
    ]


@pytest.mark.parametrize("kind", ["experiment", "macro", "profile"])
def test_schema(kind: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["schema", kind]) == 0
    text = capsys.readouterr().out
    schema = json.loads(text)
    if kind == "profile":
        # one schema per kind of profile, told apart by `kind`
        assert schema["discriminator"]["propertyName"] == "kind"
        assert set(schema["discriminator"]["mapping"]) == {"pi", "rt", "simulated"}
        models = [
            schema["$defs"][ref.rsplit("/", 1)[1]]
            for ref in schema["discriminator"]["mapping"].values()
        ]
        assert all(m["additionalProperties"] is False for m in models)
    else:
        assert schema["type"] == "object"
        assert schema["additionalProperties"] is False
    assert text.startswith('{\n  "')


def test_no_command_prints_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    assert "validate" in capsys.readouterr().err


def test_usage_error_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["schema", "nonsense"]) == 2
    capsys.readouterr()


def test_every_registered_command_has_help() -> None:
    parser = cli.build_parser()
    for name, (_, handler) in cli.COMMANDS.items():
        assert handler.__doc__, name
    assert parser.parse_args(["validate", "x"]).handler is cli.COMMANDS["validate"][1]


def test_other_micropush_errors_exit_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def boom(_: object) -> int:
        raise HardwareError("stage x does not answer")

    monkeypatch.setitem(cli.COMMANDS, "validate", (cli.COMMANDS["validate"][0], boom))
    assert cli.main(["validate", "x"]) == 1
    captured = capsys.readouterr()
    assert captured.err == "stage x does not answer\n"


def test_internal_error_one_line_unless_debug(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def boom(_: object) -> int:
        raise RuntimeError("kaputt")

    monkeypatch.setitem(cli.COMMANDS, "validate", (cli.COMMANDS["validate"][0], boom))
    assert cli.main(["validate", "x"]) == 3
    err = capsys.readouterr().err
    assert err.splitlines() == [
        "internal error: RuntimeError: kaputt",
        "rerun with --debug for a traceback",
    ]
    assert cli.main(["--debug", "validate", "x"]) == 3
    assert "Traceback" in capsys.readouterr().err
    assert cli.main(["validate", "x", "--debug"]) == 3
    assert "Traceback" in capsys.readouterr().err

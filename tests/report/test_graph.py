"""``micropush graph``: the composed machine as a Mermaid state diagram."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from repo_paths import REPO

from micropush import cli
from micropush.loader import load_any, resolve_macro
from micropush.report.graph import mermaid
from micropush.spec import MachineSpec, MacroSpec

ROOT = REPO.root
FILES = sorted((ROOT / "experiments").glob("*.yaml")) + sorted((ROOT / "macros").glob("*.yaml"))
NESTED = ROOT / "tests" / "fixtures" / "nested_macro.yaml"

_STATE = re.compile(r'^\s*state "([^"]*)" as (s\d+)$')
_EDGE = re.compile(r"^\s*(\S+) --> (s\d+) : (\w+)$")
_START = re.compile(r"^\s*\[\*\] --> (s\d+)$")


def _parse(text: str) -> tuple[dict[str, str], set[tuple[str, str, str]], list[str]]:
    """Labels by id, edges as (source label, target label, event), the initial labels."""
    labels: dict[str, str] = {}
    raw: list[tuple[str, str, str]] = []
    starts: list[str] = []
    for line in text.splitlines():
        if m := _STATE.match(line):
            labels[m.group(2)] = m.group(1)
        elif m := _EDGE.match(line):
            raw.append((m.group(1), m.group(2), m.group(3)))
        elif m := _START.match(line):
            starts.append(m.group(1))
    edges = {(labels[a], labels[b], e) for a, b, e in raw}
    return labels, edges, [labels[s] for s in starts]


def _bind(name: str, values: dict[str, object]) -> MachineSpec:
    return resolve_macro(name, base_dir=ROOT / "tests" / "fixtures").bind(values)


def _expected(machine: MachineSpec) -> set[tuple[str, str, str]]:
    """Every edge of ``machine`` and of the macros it uses, by label."""
    out = set()
    for name, state in machine.states.items():
        label = f"{name}: {state.use}" if state.use else name
        for event, target in state.on.items():
            dest = machine.states.get(target)
            to = f"{target}: {dest.use}" if dest is not None and dest.use else target
            out.add((label, to, event))
        if state.use:
            out |= _expected(_bind(state.use, dict(state.with_)))
    return out


def test_every_edge_of_a_nested_machine_is_drawn_once() -> None:
    _, spec = load_any(NESTED)
    machine = spec.machine()
    text = mermaid(machine, _bind, "nested")
    _, edges, starts = _parse(text)
    assert text.splitlines()[3] == "stateDiagram-v2"
    assert edges == _expected(machine)
    inner = _bind("approach_push_retract", {})
    assert starts == [inner.initial, machine.initial] or starts == [machine.initial, inner.initial]


def test_a_composite_state_holds_its_macro_bound_by_its_with_values(tmp_path: Path) -> None:
    macro = tmp_path / "two_way.yaml"
    macro.write_text(
        "name: two_way\nparameters:\n  after:\n    default: back\ninitial: go\nstates:\n"
        "  go:\n    action: {kind: wait, duration: '1 ms'}\n    on: {done: succeeded}\n"
    )
    machine = MachineSpec.model_validate(
        {
            "initial": "outer",
            "states": {"outer": {"use": str(macro), "on": {"succeeded": "succeeded"}}},
        }
    )
    found = load_any(macro)[1]
    assert isinstance(found, MacroSpec)
    text = mermaid(machine, lambda name, values: found.bind(values))
    block = text[text.index("state s1 {") : text.index("}")]
    assert 'state "go" as' in block and ": wait" in block and 'state "succeeded"' in block
    assert text.count('state "succeeded"') == 2


def test_labels_are_escaped() -> None:
    machine = MachineSpec.model_validate(
        {"initial": 'say "hi" #1', "states": {'say "hi" #1': {"action": {"kind": "tare"}}}}
    )
    text = mermaid(machine, _bind)
    assert 'state "say #quot;hi#quot; #35;1" as s1' in text


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_shipped_experiment_and_macro_graphs(
    path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["graph", str(path)]) == 0
    labels, edges, starts = _parse(capsys.readouterr().out)
    _, spec = load_any(path)
    machine = spec.machine()
    if machine is None:
        machine = resolve_macro(spec.run.use).bind(dict(spec.run.with_))
    first = machine.states[machine.initial]
    assert (f"{machine.initial}: {first.use}" if first.use else machine.initial) in starts
    for name, state in machine.states.items():
        assert any(lab == name or lab.startswith(f"{name}: ") for lab in labels.values())
        assert len([e for e in edges if e[0].split(": ")[0] == name]) >= len(state.on)


def test_a_profile_or_a_missing_file_is_one_located_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    profile = ROOT / "hardware_profiles" / "simulated.yaml"
    assert cli.main(["graph", str(profile)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.match(rf"{re.escape(str(profile))}:\d+:\d+: kind: ", err[0])
    assert cli.main(["graph", str(tmp_path / "none.yaml")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    bad = tmp_path / "bad.yaml"
    bad.write_text(NESTED.read_text().replace("use: approach_push_retract", "use: no_such"))
    assert cli.main(["graph", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown macro 'no_such'" in err[0]


def test_a_guarded_exit_shows_its_guard() -> None:
    machine = MachineSpec.model_validate(
        {
            "initial": "a",
            "variables": {"n": 0},
            "states": {
                "a": {
                    "action": {"kind": "set", "values": {"n": "n + 1"}},
                    "on": {"done": [{"when": "n < 3", "to": "a"}, {"to": "succeeded"}]},
                }
            },
        }
    )
    lines = mermaid(machine, _bind).splitlines()
    assert "    s1 --> s1 : done [n #lt; 3]" in lines
    assert "    s1 --> s2 : done" in lines

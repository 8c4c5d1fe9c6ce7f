"""YAML loading with marks, kind detection, and name resolution."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from repo_paths import REPO

from micropush.errors import ConfigError, ResolutionError
from micropush.loader import (
    load_any,
    load_experiment,
    load_macro,
    load_profile,
    read_document,
    resolve_macro,
    resolve_macros,
    resolve_profile,
)
from micropush.spec import ExperimentSpec, MacroSpec, MoveAction, ProfileSpec

PART = 'workpiece: {shape: {rectangle: {width: "500 um", height: "500 um"}}}\n'


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def issues(excinfo: pytest.ExceptionInfo[ConfigError]) -> list[str]:
    return [str(i) for i in excinfo.value.issues]


def test_marks_are_one_based(tmp_path: Path) -> None:
    doc = read_document(write(tmp_path, "a.yaml", "a: 1\nb:\n  c: [x, y]\n"))
    assert doc.data == {"a": 1, "b": {"c": ["x", "y"]}}
    assert doc.marks[("a",)] == (1, 4)
    assert doc.key_marks[("b", "c")] == (3, 3)
    assert doc.marks[("b", "c", 1)] == (3, 10)
    assert doc.locate(("b", "c", 7)) == (3, 6)


def test_only_true_and_false_are_booleans(tmp_path: Path) -> None:
    doc = read_document(write(tmp_path, "a.yaml", "on: yes\nno: off\nt: true\n"))
    assert doc.data == {"on": "yes", "no": "off", "t": True}


def test_anchors_and_merge_keys(tmp_path: Path) -> None:
    doc = read_document(write(tmp_path, "a.yaml", "a: &x {p: 1, q: 2}\nb:\n  <<: *x\n  q: 3\n"))
    assert doc.data["b"] == {"p": 1, "q": 3}


def test_duplicate_key(tmp_path: Path) -> None:
    path = write(tmp_path, "a.yaml", "x:\n  a: 1\n  a: 2\n")
    with pytest.raises(ConfigError) as e:
        read_document(path)
    assert issues(e) == [f"{path}:3:3: x.a: duplicate key (first at line 2)"]


def test_load_each_kind_and_detection(tmp_path: Path) -> None:
    exp = write(tmp_path, "e.yaml", f"name: e\n{PART}run: {{use: approach_push_retract}}\n")
    assert isinstance(load_experiment(exp), ExperimentSpec)
    assert load_any(exp)[0] == "experiment"
    prof = write(tmp_path, "p.yaml", "name: p\nkind: simulated\n")
    assert isinstance(load_profile(prof), ProfileSpec)
    assert load_any(prof)[0] == "profile"
    mac = write(
        tmp_path,
        "m.yaml",
        "name: m\ninitial: a\nstates:\n  a: {action: {kind: tare}, on: {done: succeeded}}\n",
    )
    assert isinstance(load_macro(mac), MacroSpec)
    assert load_any(mac)[0] == "macro"


def test_unknown_kind_of_file(tmp_path: Path) -> None:
    path = write(tmp_path, "x.yaml", "name: what\n")
    with pytest.raises(ConfigError) as e:
        load_any(path)
    [line] = issues(e)
    assert line.startswith(f"{path}:1:1: cannot tell what this file is")
    assert "'run:'" in line and "'states:'" in line and "'kind:'" in line


def test_missing_field_is_located_at_the_mapping(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "e.yaml",
        'name: e\nworkpiece:\n  shape:\n    rectangle: {width: "1 um"}\n'
        "run: {use: approach_push_retract}\n",
    )
    with pytest.raises(ConfigError) as e:
        load_experiment(path)
    assert issues(e) == [f"{path}:4:16: workpiece.shape.rectangle.height: missing required field"]


def test_unknown_key_suggests_a_field(tmp_path: Path) -> None:
    path = write(tmp_path, "p.yaml", 'name: p\nkind: simulated\nsensor:\n  sensitivty: "1 V/uN"\n')
    with pytest.raises(ConfigError) as e:
        load_profile(path)
    assert issues(e) == [
        f"{path}:4:3: sensor.sensitivty: unknown field 'sensitivty'; did you mean 'sensitivity'?"
    ]


def test_all_errors_reported_sorted(tmp_path: Path) -> None:
    path = write(tmp_path, "p.yaml", 'name: p\nkind: simulated\nblock: 3\nsample_rate: "1 m"\n')
    with pytest.raises(ConfigError) as e:
        load_profile(path)
    assert [(i.line, i.column, i.field) for i in e.value.issues] == [
        (3, 8, "block"),
        (4, 14, "sample_rate"),
    ]


def test_a_kind_without_backend(tmp_path: Path, ghost_kind: str) -> None:
    path = write(tmp_path, "p.yaml", f"name: p\nkind: {ghost_kind}\n")
    with pytest.raises(ConfigError) as e:
        load_profile(path)
    (kind,) = issues(e)
    assert kind == (
        f"{path}:2:7: kind: no backend for kind 'ghost' is installed (its driver "
        "micropush_ghost_driver.rig is missing)"
    )


def test_a_field_of_another_kind(tmp_path: Path) -> None:
    path = write(tmp_path, "p.yaml", 'name: p\nkind: pi\npusher:\n  stiffness: "8 N/m"\n')
    with pytest.raises(ConfigError) as e:
        load_profile(path)
    (pusher,) = issues(e)
    assert pusher.startswith(
        f"{path}:3:1: pusher: belongs to simulated profiles, not to a pi profile; a pi "
        "profile has: axes, baseline, block, controller,"
    )
    path = write(tmp_path, "q.yaml", "name: q\nkind: lab\n")
    with pytest.raises(ConfigError) as e:
        load_profile(path)
    assert issues(e) == [
        f"{path}:2:7: kind: unknown kind 'lab'; expected one of: pi, rt, simulated"
    ]


def test_unknown_macro_in_nested_macro_is_located_in_that_macro(tmp_path: Path) -> None:
    outer = write(
        tmp_path,
        "outer.yaml",
        "name: outer\ninitial: a\nstates:\n  a:\n    use: inner.yaml\n"
        "    on: {succeeded: succeeded}\n",
    )
    inner = write(
        tmp_path,
        "inner.yaml",
        "name: inner\ninitial: b\nstates:\n  b:\n    use: nowhere\n    on: {failed: failed}\n",
    )
    exp = write(tmp_path, "e.yaml", f"name: e\n{PART}run:\n  use: outer.yaml\n")
    with pytest.raises(ResolutionError) as e:
        load_experiment(exp)
    [issue] = e.value.issues
    assert Path(issue.file).resolve() == inner.resolve()
    assert (issue.line, issue.column, issue.field) == (5, 10, "states.b.use")
    assert "unknown macro 'nowhere'" in issue.message
    assert outer.exists()


def test_macro_cycle(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "loop.yaml",
        "name: loop\ninitial: a\nstates:\n  a:\n    use: loop.yaml\n"
        "    on: {succeeded: succeeded}\n",
    )
    with pytest.raises(ResolutionError, match="macro uses itself: loop -> loop"):
        load_macro(path)


def test_bad_with_value_is_located_at_the_with_value(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "e.yaml",
        f'name: e\n{PART}run:\n  use: approach_push_retract\n  with:\n    push_distance: "3 s"\n',
    )
    with pytest.raises(ConfigError) as e:
        load_experiment(path)
    assert issues(e) == [
        f'{path}:6:20: run.with.push_distance: expected a length (e.g. "500 um"), got a time'
        " (for states.push.action.distance)"
    ]


def test_bad_default_is_located_at_the_default(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "m.yaml",
        "name: m\nparameters:\n  d: {default: 5}\ninitial: a\nstates:\n"
        "  a: {action: {kind: move, distance: $d}, on: {done: succeeded}}\n",
    )
    with pytest.raises(ConfigError) as e:
        load_macro(path)
    [issue] = e.value.issues
    assert (issue.line, issue.column, issue.field) == (3, 16, "parameters.d.default")


REQUIRED = (
    "name: m\nparameters:\n  d: {example: 20 um, description: how far}\ninitial: a\n"
    "states:\n  a: {action: {kind: move, distance: $d}, on: {done: succeeded}}\n"
)


def test_a_parameter_without_default_is_checked_with_its_example(tmp_path: Path) -> None:
    write(tmp_path, "m.yaml", REQUIRED)
    macro = load_macro(tmp_path / "m.yaml")
    assert macro.parameters["d"].required
    action = macro.machine().states["a"].action
    assert isinstance(action, MoveAction) and action.distance == pytest.approx(20e-6)
    bad = write(tmp_path, "b.yaml", REQUIRED.replace("20 um", "2 s"))
    with pytest.raises(ConfigError, match=r"states\.a\.action\.distance"):
        load_macro(bad)


def test_a_parameter_needs_a_default_or_an_example_not_both(tmp_path: Path) -> None:
    neither = write(tmp_path, "n.yaml", REQUIRED.replace("example: 20 um, ", ""))
    with pytest.raises(ConfigError) as e:
        load_macro(neither)
    [issue] = e.value.issues
    assert (issue.line, issue.field) == (3, "parameters.d")
    assert "needs a default, or" in issue.message
    both = write(tmp_path, "b.yaml", REQUIRED.replace("example:", "default: 1 um, example:"))
    with pytest.raises(ConfigError, match="not both"):
        load_macro(both)


def test_a_missing_with_parameter_is_located_at_the_use(tmp_path: Path) -> None:
    write(tmp_path, "m.yaml", REQUIRED)
    bare = write(tmp_path, "e.yaml", f"name: e\n{PART}run:\n  use: m.yaml\n")
    with pytest.raises(ConfigError) as e:
        load_experiment(bare)
    assert issues(e) == [f"{bare}:4:8: run.use: macro 'm.yaml' needs with: d (no default)"]
    other = write(tmp_path, "f.yaml", f"name: e\n{PART}run:\n  use: m.yaml\n  with: {{e: 1}}\n")
    with pytest.raises(ConfigError) as e:
        load_experiment(other)
    [issue] = e.value.issues
    assert "unknown parameter" in issue.message
    given = write(
        tmp_path, "g.yaml", f'name: e\n{PART}run:\n  use: m.yaml\n  with: {{d: "5 um"}}\n'
    )
    assert load_experiment(given).run.use == "m.yaml"
    with pytest.raises(ConfigError, match="needs with: d"):
        load_macro(tmp_path / "m.yaml").bind({})


def test_resolve_builtin_and_paths(tmp_path: Path) -> None:
    assert resolve_profile("simulated").kind == "simulated"
    macro = resolve_macro("approach_push_retract")
    push = macro.bind({"push_distance": "1 mm"}).states["push"].action
    assert isinstance(push, MoveAction) and push.distance == pytest.approx(1e-3)
    prof = write(tmp_path, "mine.yaml", "name: mine\nkind: simulated\n")
    assert resolve_profile(prof).name == "mine"
    assert resolve_profile("mine.yaml", base_dir=tmp_path).name == "mine"


def test_resolve_unknown_names_list_builtins() -> None:
    with pytest.raises(ResolutionError) as e:
        resolve_profile("nosuch")
    assert str(e.value) == (
        "<argument>: profile: unknown profile 'nosuch'; built-in profiles: pi_p611_e727, "
        "rt_target_can, simulated"
        " (or a path to a .yaml file)"
    )
    with pytest.raises(ResolutionError, match="approach_push_retract"):
        resolve_macro("nosuch")


def test_resolve_macros_collects_the_closure() -> None:
    spec = load_experiment(REPO.experiments / "push_once.yaml")
    assert resolve_macros(spec) == {}
    macro_user = ExperimentSpec.model_validate(
        {
            "name": "e",
            "workpiece": spec.workpiece.model_dump(mode="json"),
            "run": {"use": "approach_push_retract"},
        }
    )
    assert set(resolve_macros(macro_user)) == {"approach_push_retract"}

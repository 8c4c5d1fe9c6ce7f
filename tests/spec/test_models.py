"""The spec models: defaults in SI, geometry checks, machines and macros."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError
from repo_paths import REPO

import micropush.spec as spec_pkg
from micropush.errors import ConfigError
from micropush.spec import (
    ExperimentSpec,
    LimitsSpec,
    MachineSpec,
    MacroSpec,
    MoveAction,
    PiProfileSpec,
    RtProfileSpec,
    RunUseSpec,
    SceneSpec,
    ShapeSpec,
    SimulatedProfileSpec,
    SimulatedSourceSpec,
    SpecModel,
    StateSpec,
    SupportsSpec,
    WallSpec,
)
from micropush.units import SI_CONTEXT


def _errors(model: type[SpecModel], data: Any) -> list[tuple[tuple[Any, ...], str]]:
    with pytest.raises(ValidationError) as e:
        model.model_validate(data)
    return [(tuple(err["loc"]), err["msg"]) for err in e.value.errors()]


def test_all_is_complete() -> None:
    # an installed micropush is a pytest plugin's distribution, whose modules pytest
    # rewrites, adding its own helpers ("@py_builtins"): names no code can spell
    import pkgutil

    public = {n for n in dir(spec_pkg) if n.isidentifier() and not n.startswith("_")}
    modules = {m.name for m in pkgutil.iter_modules(spec_pkg.__path__)}
    assert set(spec_pkg.__all__) == public - modules


def test_every_model_forbids_extra() -> None:
    for name in spec_pkg.__all__:
        obj = getattr(spec_pkg, name)
        if isinstance(obj, type) and issubclass(obj, SpecModel):
            assert obj.model_config.get("extra") == "forbid", name


def test_defaults_are_si() -> None:
    scene = SceneSpec()
    assert scene.friction.adhesion == pytest.approx(4.9e-6)
    assert scene.field.correlation_length == pytest.approx(40e-6)
    assert scene.initial_dwell == 30.0
    assert scene.pusher_start == (0.0, pytest.approx(-600e-6))
    limits = LimitsSpec()
    assert limits.force == pytest.approx(20e-6)
    assert limits.travel.x == (-5e-3, 5e-3)


def test_profile_defaults() -> None:
    p = SimulatedProfileSpec(name="p", kind="simulated")
    assert p.sample_rate == 1e4
    assert p.sensor.sensitivity == pytest.approx(0.27e6)
    assert p.sensor.offset_drift == pytest.approx(1e-8)
    assert p.stages.x.resolution == pytest.approx(0.6e-6)
    assert p.stages.x.backlash == pytest.approx(7e-6)
    assert p.stages.y.resolution == pytest.approx(0.01e-6)
    assert (p.stages.x.readout, p.stages.y.readout) == ("steps", "sensor")
    assert p.stages.y.bandwidth == 100.0 and p.stages.y.acceleration == 1.0
    assert p.detectors["contact"].kind == "level"
    assert p.detectors["contact"].k_sigma == 6.0
    assert p.detectors["contact"].floor == pytest.approx(0.1e-6)
    assert p.detectors["contact"].hold_travel == pytest.approx(1.5e-6)
    assert p.detectors["obstacle"].kind == "envelope"
    assert p.detectors["loss_of_object"].direction == "falling"
    assert p.guard.site == "device" and p.guard.latency == pytest.approx(1e-4)
    assert p.runtime.fault_stall == pytest.approx(10e-3)
    assert p.capabilities() == {"stage", "force", "camera", "streaming", "device_guard"}
    assert SimulatedProfileSpec(name="p", kind="simulated", camera=None).capabilities() == {
        "stage",
        "force",
        "streaming",
        "device_guard",
    }


def test_each_kind_has_its_own_fields() -> None:
    pi = PiProfileSpec(name="p", kind="pi")
    assert (pi.controller.interface, pi.controller.port) == ("tcp", 50000)
    assert pi.guard.site == "host"
    assert pi.capabilities() == {"stage", "force", "camera", "streaming"}
    blind = PiProfileSpec(name="p", kind="pi", force={"camera": None})
    assert blind.capabilities() == {"stage", "force", "streaming"}
    assert isinstance(pi.force, SimulatedSourceSpec)
    assert pi.settable() == {"tip_friction": pi.force.pusher.tip_friction_range}
    assert pi.with_settings({"tip_friction": 0.8}).tip_friction() == 0.8
    view = pi.force.simulated_profile(pi.name, pi.sample_rate)
    assert (view.sample_rate, view.sensor, view.guard.site) == (1e4, pi.force.sensor, "host")
    assert pi.sensor_facts() == view.sensor_facts()
    with pytest.raises(ValidationError, match="unknown source kind 'daq'"):
        PiProfileSpec(name="p", kind="pi", force={"kind": "daq"})
    with pytest.raises(ValidationError, match="divided by a whole number"):
        PiProfileSpec(
            name="p", kind="pi", sample_rate="3 kHz", guard={"site": "host", "latency": "1 ms"}
        )
    rt = RtProfileSpec(name="r", kind="rt")
    assert (rt.can.interface, rt.can.bitrate) == ("virtual", 1_000_000)
    assert "device_guard" in rt.capabilities() and "camera" not in rt.capabilities()
    assert "camera" in RtProfileSpec(name="r", kind="rt", vision={}).capabilities()
    assert rt.settable() == {}
    with pytest.raises(ValidationError, match="needs host and port; missing: port"):
        RtProfileSpec(name="r", kind="rt", can={"interface": "socketcand", "host": "127.0.0.1"})
    with pytest.raises(ValidationError, match="port is for interface socketcand"):
        RtProfileSpec(name="r", kind="rt", can={"interface": "virtual", "port": 29536})
    with pytest.raises(ValidationError, match="under two periods"):
        RtProfileSpec(name="r", kind="rt", heartbeat={"period": "10 ms", "timeout": "15 ms"})
    assert "pusher" not in PiProfileSpec.model_fields and "can" not in PiProfileSpec.model_fields
    with pytest.raises(ValidationError, match=r"guard\.site"):
        PiProfileSpec(name="p", kind="pi", guard={"site": "device"})
    with pytest.raises(ValidationError, match=r"1\.5 samples"):
        SimulatedProfileSpec(name="p", kind="simulated", guard={"latency": "0.15 ms"})
    with pytest.raises(ValidationError):
        SimulatedProfileSpec(name="p", kind="simulated", guard={"latency": "-0.1 ms"})
    with pytest.raises(ValidationError):
        SimulatedProfileSpec(name="p", kind="simulated", stages={"y": {"bandwidth": "0 Hz"}})


def test_stage_axis_fields_left_out_take_that_axis_defaults() -> None:
    p = SimulatedProfileSpec.model_validate(
        {"name": "p", "kind": "simulated", "stages": {"y": {"max_speed": "1 mm/s"}}}
    )
    assert p.stages.y.max_speed == pytest.approx(1e-3)
    assert p.stages.y.resolution == pytest.approx(1e-8)


def test_rectangle_vertices_ccw_centred() -> None:
    s = ShapeSpec.model_validate({"rectangle": {"width": "500 um", "height": "200 um"}})
    v = s.vertices()
    assert v.shape == (4, 2)
    assert np.allclose(v.mean(axis=0), 0)
    assert np.allclose(np.ptp(v, axis=0), [500e-6, 200e-6])
    x, y = v[:, 0], v[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_regular_polygon_has_a_flat_near_edge() -> None:
    v = ShapeSpec.model_validate({"regular": {"sides": 6, "side": "100 um"}}).vertices()
    assert len(v) == 6
    assert np.allclose(np.hypot(*(np.roll(v, -1, axis=0) - v).T), 100e-6)
    assert v[0, 1] == pytest.approx(v[1, 1])
    assert v[0, 1] == pytest.approx(v[:, 1].min())


def test_clockwise_polygon_is_stored_ccw_and_centred_on_centroid() -> None:
    cw = [["0 um", "0 um"], ["0 um", "300 um"], ["300 um", "0 um"]]
    s = ShapeSpec.model_validate({"polygon": cw})
    assert s.polygon is not None
    assert s.polygon[0] == (pytest.approx(300e-6), 0.0)
    v = s.vertices()
    assert np.allclose(v.mean(axis=0), 0)  # a triangle's centroid is its vertex mean


@pytest.mark.parametrize(
    ("polygon", "text"),
    [
        ([["0 um", "0 um"], ["1 um", "0 um"]], "at least 3 vertices"),
        ([["0 um", "0 um"], ["0 um", "0 um"], ["9 um", "9 um"]], "vertex [1] repeats vertex [0]"),
        ([["0 um", "0 um"], ["5 um", "0 um"], ["9 um", "0 um"]], "zero area"),
        (
            [["0 um", "0 um"], ["100 um", "0 um"], ["50 um", "10 um"], ["100 um", "100 um"]],
            "not convex at vertex [2]",
        ),
        (
            [["0 um", "0 um"], ["50 um", "0 um"], ["100 um", "0 um"], ["50 um", "80 um"]],
            "vertex [1] is collinear",
        ),
    ],
)
def test_bad_polygons(polygon: list[list[str]], text: str) -> None:
    [(loc, msg)] = _errors(ShapeSpec, {"polygon": polygon})
    assert loc == ("polygon",)
    assert text in msg


def test_pentagram_is_rejected() -> None:
    pts = [
        [f"{100 * math.cos(a):.6f} um", f"{100 * math.sin(a):.6f} um"]
        for a in (math.pi / 2 + k * 4 * math.pi / 5 for k in range(5))
    ]
    [(_, msg)] = _errors(ShapeSpec, {"polygon": pts})
    assert "crosses itself" in msg


def test_shape_exactly_one() -> None:
    assert "exactly one" in _errors(ShapeSpec, {})[0][1]
    both = {
        "rectangle": {"width": "1 um", "height": "1 um"},
        "regular": {"sides": 3, "side": "1 um"},
    }
    assert "exactly one" in _errors(ShapeSpec, both)[0][1]


def test_supports_points_iff_model_points() -> None:
    assert _errors(SupportsSpec, {"model": "points"})
    assert _errors(SupportsSpec, {"points": [{"x": "0 um", "y": "0 um"}]})
    s = SupportsSpec.model_validate({"model": "points", "points": [{"x": "1 um", "y": "0 um"}]})
    assert s.points is not None and s.points[0].weight == 1.0


def test_wall_normal_is_normalised() -> None:
    w = WallSpec.model_validate({"kind": "wall", "point": ["0 um", "0 um"], "normal": [0, -3]})
    assert w.normal == (0.0, -1.0)


def test_move_direction_and_bounds() -> None:
    m = MoveAction.model_validate({"distance": "1 um", "alpha": "90 deg"})
    assert m.alpha == pytest.approx(math.pi / 2)
    assert _errors(MoveAction, {"distance": "0 um"})[0][0] == ("distance",)
    assert _errors(MoveAction, {"distance": "1 um", "speed": "0 mm/s"})[0][0] == ("speed",)


def test_state_exactly_one_of_action_or_use() -> None:
    assert "exactly one" in _errors(StateSpec, {})[0][1]
    s = StateSpec.model_validate({"use": "m", "with": {"d": "1 um"}, "on": {"failed": "x"}})
    assert s.with_ == {"d": "1 um"}
    bad = {"action": {"kind": "tare"}, "with": {"d": 1}}
    assert "only allowed" in _errors(StateSpec, bad)[0][1]


def test_state_on_keys_are_event_names() -> None:
    [(loc, msg)] = _errors(StateSpec, {"action": {"kind": "tare"}, "on": {"dne": "x"}})
    assert loc == ("on", "dne", "[key]")
    assert "unknown event 'dne'" in msg


def _machine(on: dict[str, str], initial: str = "a") -> dict[str, Any]:
    return {"initial": initial, "states": {"a": {"action": {"kind": "tare"}, "on": on}}}


def test_machine_targets_and_initial() -> None:
    assert MachineSpec.model_validate(_machine({"done": "succeeded"})).initial == "a"
    [(loc, msg)] = _errors(MachineSpec, _machine({"done": "b"}))
    assert loc == ("states", "a", "on", "done")
    assert "no state 'b'" in msg
    [(loc, _)] = _errors(MachineSpec, _machine({}, initial="z"))
    assert loc == ("initial",)
    assert _errors(MachineSpec, {"initial": "a", "states": {}})


_MACRO = {
    "name": "m",
    "parameters": {"d": {"default": "300 um"}},
    "initial": "a",
    "states": {"a": {"action": {"kind": "move", "distance": "$d"}, "on": {"done": "succeeded"}}},
}


def test_macro_validates_with_defaults_and_binds() -> None:
    macro = MacroSpec.model_validate(_MACRO)
    action = macro.states["a"].action
    assert isinstance(action, MoveAction) and action.distance == pytest.approx(300e-6)
    bound = macro.bind({"d": "1 mm"})
    action = bound.states["a"].action
    assert isinstance(action, MoveAction) and action.distance == pytest.approx(1e-3)


def test_macro_bind_errors_are_config_errors() -> None:
    macro = MacroSpec.model_validate(_MACRO)
    with pytest.raises(ConfigError, match=r"with\.e: unknown parameter"):
        macro.bind({"e": "1 mm"})
    with pytest.raises(ConfigError, match="expected a length"):
        macro.bind({"d": 3})


def test_macro_unknown_reference() -> None:
    data = {**_MACRO, "parameters": {}}
    [(loc, msg)] = _errors(MacroSpec, data)
    assert loc == ("states", "a", "action", "distance")
    assert msg == "unknown parameter 'd'; declared: none"


def test_experiment_run_forms() -> None:
    base = {"name": "e", "workpiece": {"shape": {"regular": {"sides": 4, "side": "1 mm"}}}}
    e = ExperimentSpec.model_validate({**base, "run": {"use": "x", "with": {"a": 1}}})
    assert isinstance(e.run, RunUseSpec) and e.run.with_ == {"a": 1.0}
    assert e.machine() is None
    e = ExperimentSpec.model_validate({**base, "run": _machine({"done": "succeeded"})})
    assert isinstance(e.run, MachineSpec)
    assert e.limits is None and e.goal is None and e.profile == "simulated"


def test_json_dump_round_trips() -> None:
    from micropush.loader import load_experiment, load_macro, load_profile

    root = REPO.root
    for spec in (
        load_experiment(root / "experiments" / "push_once.yaml"),
        load_macro(root / "macros" / "approach_push_retract.yaml"),
        load_profile(root / "hardware_profiles" / "simulated.yaml"),
    ):
        assert type(spec).model_validate(spec.model_dump(mode="json")) == spec
        again = type(spec).model_validate(spec.model_dump(), context=SI_CONTEXT)
        assert again == spec


def test_a_huge_plain_number_is_a_located_error_not_an_overflow() -> None:
    data = {**_MACRO, "variables": {"n": 10**400}}
    [(loc, msg)] = _errors(MacroSpec, data)
    assert loc == ("variables", "n")
    assert msg == "expected a number of at most 1e308"

"""Guards and computed values: one-line arithmetic over a state machine's names, checked
when a file is loaded and evaluated by the runtime with simpleeval (never ``eval``).

Names an expression may use:

* a macro's parameters (their bound values) and the machine's ``variables``, in SI
  units (a parameter ``"300 um"`` is 0.0003);
* ``pose.x``, ``pose.y``, ``pose.theta``: the pose the plan aims by (m, rad): the
  workpiece's nominal pose until an ``estimate`` action updates it from the camera or
  the last probe;
* ``event.type``, ``event.t``, ``event.value``: the outcome that leads out of the state
  (a guard) or the last one (a ``set``);
* ``visits``: how many times the current state has been entered;
* ``edge.x``, ``edge.y``, ``edge.theta``, ``edge.extent``, ``edge.touches``: the last
  edge a ``probe`` found (m, rad; NaN before one);
* ``tip.friction``: the friction coefficient of the pusher tip on the part, as the
  experiment's settings or the profile state it (inf where neither does): what keeps a
  computed alpha inside the friction cone;
* ``part.width``, ``part.height``, ``part.near_edge``: the workpiece's extent along x
  and y and the length of its near edge (the one facing the pusher), in its own frame
  (m): what a macro scales its offsets by to work on parts it was not written for;
* units as factors: ``100 * um``, ``6 * deg``, ``2 * uN`` (SI values);
* functions: abs, min, max, sqrt, sin, cos, tan, atan, atan2, hypot, degrees, radians.

An expression is at most :data:`MAX_CHARS` characters and :data:`MAX_NODES` syntax
nodes; simpleeval bounds the cost of what remains (no power beyond its limit, no long
strings). An unknown name, a disallowed construct or a type error is reported at load
with the field's line and column.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from simpleeval import SimpleEval

__all__ = [
    "FUNCTIONS",
    "MAX_CHARS",
    "MAX_NODES",
    "UNITS",
    "EdgeView",
    "EventView",
    "ExpressionError",
    "PartView",
    "PoseView",
    "TipView",
    "check_expression",
    "evaluate",
    "free_names",
]

MAX_CHARS = 300
MAX_NODES = 120

#: Unit names and their SI factors.
UNITS: dict[str, float] = {
    "nm": 1e-9,
    "um": 1e-6,
    "mm": 1e-3,
    "m": 1.0,
    "rad": 1.0,
    "deg": math.pi / 180.0,
    "nN": 1e-9,
    "uN": 1e-6,
    "mN": 1e-3,
    "N": 1.0,
    "ms": 1e-3,
    "s": 1.0,
}

FUNCTIONS: dict[str, Any] = {
    "abs": abs,
    "min": min,
    "max": max,
    "sqrt": math.sqrt,
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "atan": math.atan,
    "atan2": math.atan2,
    "hypot": math.hypot,
    "degrees": math.degrees,
    "radians": math.radians,
}


@dataclass(frozen=True)
class PoseView:
    """The plan's pose estimate as an expression sees it (m, m, rad)."""

    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class EdgeView:
    """The last probed edge as an expression sees it (m, m, rad, m, count); NaN and 0
    before any probe."""

    x: float
    y: float
    theta: float
    extent: float
    touches: int


@dataclass(frozen=True)
class PartView:
    """The workpiece's size as an expression sees it (m): its extent along x and y and
    the length of its near edge, in its own frame."""

    width: float
    height: float
    near_edge: float

    @classmethod
    def of(cls, vertices: Any) -> PartView:
        """The view of a CCW outline (object frame, m): the near edge is the one whose
        outward normal points most along -y."""
        v = np.asarray(vertices, dtype=float)
        edges = np.roll(v, -1, axis=0) - v
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        facing = np.argmax(edges[:, 0] / lengths)  # outward normal (ey, -ex) along -y
        width, height = np.ptp(v, axis=0)
        return cls(float(width), float(height), float(lengths[facing]))


@dataclass(frozen=True)
class TipView:
    """The pusher tip as an expression sees it: its friction coefficient on the part
    (inf where the rig states none)."""

    friction: float


@dataclass(frozen=True)
class EventView:
    """An outcome as an expression sees it: its type, time (s) and value."""

    type: str
    t: float
    value: float


#: Names every expression has, with what a load-time check evaluates them as.
BUILTIN_SAMPLES: dict[str, object] = {
    "pose": PoseView(1e-4, 2e-4, 0.01),
    "event": EventView("done", 1.0, 1e-6),
    "visits": 1,
    "edge": EdgeView(1e-4, -2.5e-4, 0.01, 3e-4, 3),
    "part": PartView(5e-4, 5e-4, 5e-4),
    "tip": TipView(0.25),
}
_OBJECT_FIELDS = {
    "tip": ("friction",),
    "part": ("width", "height", "near_edge"),
    "pose": ("x", "y", "theta"),
    "event": ("type", "t", "value"),
    "edge": ("x", "y", "theta", "extent", "touches"),
}

_ALLOWED = (
    ast.Expression,
    ast.BoolOp,
    ast.BinOp,
    ast.UnaryOp,
    ast.Compare,
    ast.IfExp,
    ast.Call,
    ast.Name,
    ast.Attribute,
    ast.Constant,
    ast.Load,
    ast.operator,
    ast.unaryop,
    ast.boolop,
    ast.cmpop,
)


class ExpressionError(ValueError):
    """An expression that cannot be used: what is wrong, and where in its text (0-based)."""

    def __init__(self, message: str, offset: int = 0) -> None:
        super().__init__(message)
        self.message = message
        self.offset = offset


def _parse(text: str) -> ast.Expression:
    if not isinstance(text, str) or not text.strip():
        raise ExpressionError("expected an expression")
    if len(text) > MAX_CHARS:
        raise ExpressionError(f"expected at most {MAX_CHARS} characters, got {len(text)}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ExpressionError(f"not an expression: {e.msg}", max(0, (e.offset or 1) - 1)) from None
    nodes = list(ast.walk(tree))
    if len(nodes) > MAX_NODES:
        raise ExpressionError(f"expected at most {MAX_NODES} terms, got {len(nodes)}")
    for node in nodes:
        if not isinstance(node, _ALLOWED):
            what = type(node).__name__.lower()
            raise ExpressionError(f"{what} is not allowed here", getattr(node, "col_offset", 0))
        if isinstance(node, ast.Constant) and not isinstance(node.value, int | float | str):
            raise ExpressionError("only numbers, true/false and strings", node.col_offset)
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                raise ExpressionError(
                    f"unknown function; expected one of: {', '.join(FUNCTIONS)}", node.col_offset
                )
            if node.keywords:
                raise ExpressionError("keyword arguments are not allowed", node.col_offset)
        if isinstance(node, ast.Attribute):
            base = node.value
            if not isinstance(base, ast.Name) or base.id not in _OBJECT_FIELDS:
                text = "only pose.*, event.*, edge.*, part.* and tip.* have fields"
                raise ExpressionError(text, node.col_offset)
            if node.attr not in _OBJECT_FIELDS[base.id]:
                fields = ", ".join(f"{base.id}.{f}" for f in _OBJECT_FIELDS[base.id])
                raise ExpressionError(
                    f"unknown field {base.id}.{node.attr}; expected one of: {fields}",
                    node.col_offset,
                )
    return tree


def free_names(text: str) -> list[tuple[str, int]]:
    """The names ``text`` uses (not functions), with their offsets, in order."""
    tree = _parse(text)
    calls = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    found = [
        (n.id, n.col_offset)
        for n in ast.walk(tree)
        if isinstance(n, ast.Name) and id(n) not in calls
    ]
    return sorted(found, key=lambda item: item[1])


def _evaluator(names: Mapping[str, object]) -> SimpleEval:
    return SimpleEval(functions=dict(FUNCTIONS), names={**UNITS, **names})


def check_expression(text: str, names: Mapping[str, object], want: str) -> None:
    """Raise :class:`ExpressionError` unless ``text`` is an expression over ``names``
    (each with a sample value; the built-in names are added) that gives ``want``:
    ``"condition"`` (true or false) or ``"number"`` (a number or true/false)."""
    known = {**BUILTIN_SAMPLES, **names}
    for name, offset in free_names(text):
        if name not in known and name not in UNITS:
            listed = ", ".join(sorted(known)) or "none"
            raise ExpressionError(f"unknown name {name!r}; known: {listed} and units", offset)
    try:
        value = _evaluator(known).eval(text.strip())
    except (ZeroDivisionError, OverflowError):
        return
    except ValueError as e:
        if "math domain" in str(e):
            return
        raise ExpressionError(f"cannot evaluate: {e}") from None
    except TypeError as e:
        raise ExpressionError(f"type error: {e}") from None
    except Exception as e:  # simpleeval's own limits (power, string length)
        raise ExpressionError(f"cannot evaluate: {e}") from None
    if want == "condition" and not isinstance(value, bool):
        raise ExpressionError(f"expected a condition (true or false), got {type(value).__name__}")
    if want == "number" and not isinstance(value, int | float):
        raise ExpressionError(f"expected a number, got {type(value).__name__}")


def evaluate(text: str, names: Mapping[str, object]) -> object:
    """The value of ``text`` over ``names`` (and the units); raises
    :class:`ExpressionError` if it cannot be evaluated."""
    try:
        return _evaluator(names).eval(text.strip())
    except Exception as e:
        raise ExpressionError(f"cannot evaluate {text!r}: {e}") from None

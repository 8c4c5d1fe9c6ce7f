"""Turn pydantic validation errors into short, human messages and dotted paths.

Used by the loader (which adds file, line and column) and by code that validates
specs built in Python. Paths are data paths: dict keys and list indices of the
input, without pydantic's union tags, e.g. ``("run", "states", "push", "on")``.
"""

from __future__ import annotations

import difflib
import types
import typing
from collections.abc import Iterable, Sequence
from typing import Any, Union

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from micropush.errors import Issue

__all__ = ["Path", "data_path", "dotted", "issues_without_marks", "known_fields", "message"]

#: A data path: mapping keys and list indices from the document root.
Path = tuple[str | int, ...]


def data_path(loc: Sequence[str | int], data: object) -> tuple[Path, bool]:
    """Map a pydantic ``loc`` onto the input ``data``; return (path, is_key_error).

    Elements that are not keys of the data (union tags) are dropped, except a last
    element, which names a missing or unknown field.
    """
    path: list[str | int] = []
    node: Any = data
    for i, elem in enumerate(loc):
        if elem == "[key]":
            return tuple(path), True
        if i < len(loc) - 1 and isinstance(node, dict) and node.get("kind") == elem:
            continue  # the discriminated union's tag, even where a field shares its name
        if _has(node, elem):
            node = node[elem]
            path.append(elem)
        elif i == len(loc) - 1 or (i == len(loc) - 2 and loc[-1] == "[key]"):
            path.append(elem)
            node = None
    return tuple(path), False


def _has(node: object, elem: str | int) -> bool:
    if isinstance(node, dict):
        return elem in node
    return isinstance(node, list) and isinstance(elem, int) and 0 <= elem < len(node)


def dotted(path: Path) -> str:
    """``("workpiece", "shape", "polygon", 2)`` → ``"workpiece.shape.polygon[2]"``."""
    out = ""
    for elem in path:
        if isinstance(elem, int):
            out += f"[{elem}]"
        else:
            out += f".{elem}" if out else str(elem)
    return out


def _number(value: object) -> str:
    return f"{value:g}" if isinstance(value, int | float) else str(value)


def _bound(kind: str, value: object) -> str:
    if value == 0:
        return {"gt": "must be positive", "ge": "must not be negative"}.get(
            kind, f"must be {'<' if kind == 'lt' else '<='} 0"
        )
    symbol = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}[kind]
    return f"must be {symbol} {_number(value)}"


_SIMPLE = {
    "missing": "missing required field",
    "float_type": "expected a number",
    "float_parsing": "expected a number",
    "finite_number": "expected a finite number",
    "int_type": "expected an integer",
    "int_parsing": "expected an integer",
    "int_from_float": "expected an integer",
    "string_type": "expected a string",
    "bool_type": "expected true or false",
    "bool_parsing": "expected true or false",
    "dict_type": "expected a mapping",
    "model_type": "expected a mapping",
    "model_attributes_type": "expected a mapping",
    "list_type": "expected a list",
    "tuple_type": "expected a list",
}


def message(error: ErrorDetails, known_fields: Iterable[str] = ()) -> str:
    """A short message for one pydantic error saying what was expected."""
    kind = error["type"]
    ctx: dict[str, Any] = dict(error.get("ctx") or {})
    if kind in _SIMPLE:
        return _SIMPLE[kind]
    if kind == "extra_forbidden":
        key = str(error["loc"][-1]) if error["loc"] else ""
        known = sorted(known_fields)
        close = difflib.get_close_matches(key, known, n=1)
        if close:
            return f"unknown field {key!r}; did you mean {close[0]!r}?"
        if known:
            return f"unknown field {key!r}; expected one of: {', '.join(known)}"
        return f"unknown field {key!r}"
    if kind == "union_tag_invalid":
        return f"unknown kind {ctx.get('tag')!r}; expected one of: {ctx.get('expected_tags')}"
    if kind == "union_tag_not_found":
        return f"missing field {ctx.get('discriminator')}"
    if kind == "literal_error":
        return f"expected one of: {ctx.get('expected')}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        short = {"greater_than": "gt", "greater_than_equal": "ge", "less_than": "lt"}.get(
            kind, "le"
        )
        return _bound(short, ctx.get(short))
    if kind in ("too_short", "too_long"):
        if ctx.get("field_type") == "Tuple":
            return f"expected a list of 2 values, got {ctx.get('actual_length')}"
        if kind == "too_short":
            return f"expected at least {ctx.get('min_length')} entries"
        return f"expected at most {ctx.get('max_length')} entries"
    text = error["msg"]
    return text.removeprefix("Value error, ")


def _unwrap(tp: Any) -> list[Any]:
    """The concrete candidate types behind Annotated / Optional / Union."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _unwrap(typing.get_args(tp)[0])
    if origin is Union or origin is types.UnionType:
        return [t for arg in typing.get_args(tp) for t in _unwrap(arg)]
    return [tp]


def _step(candidates: list[Any], elem: str | int) -> list[Any]:
    out: list[Any] = []
    for tp in candidates:
        origin = typing.get_origin(tp)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            for name, info in tp.model_fields.items():
                if elem in (name, info.alias):
                    out.extend(_unwrap(info.annotation))
        elif origin is dict and isinstance(elem, str):
            out.extend(_unwrap(typing.get_args(tp)[1]))
        elif origin in (list, tuple) and isinstance(elem, int):
            args = typing.get_args(tp)
            out.extend(_unwrap(args[min(elem, len(args) - 1)] if origin is tuple else args[0]))
    return out or candidates


def known_fields(model: type[BaseModel], loc: Sequence[str | int]) -> list[str]:
    """Field names (aliases where set) of the model(s) that own the last ``loc`` element."""
    candidates = _unwrap(model)
    for elem in loc[:-1]:
        candidates = _step(candidates, elem)
    names: list[str] = []
    for tp in candidates:
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            names.extend(info.alias or name for name, info in tp.model_fields.items())
    return sorted(set(names))


def issues_without_marks(
    error: ValidationError, data: object, file: str, model: type[BaseModel] | None = None
) -> list[Issue]:
    """One :class:`Issue` per error in ``file``, without a line (no marks known)."""
    issues = []
    for err in error.errors():
        path, _ = data_path(err["loc"], data)
        known = known_fields(model, err["loc"]) if model is not None else []
        issues.append(Issue(file, 0, 0, dotted(path), message(err, known)))
    return issues

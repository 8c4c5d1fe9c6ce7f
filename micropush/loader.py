"""Load YAML experiments, macros and hardware profiles into specs, with located errors.

YAML is read with ``yaml.SafeLoader`` at the node level, so every value keeps the
line and column it came from; validation errors are reported as
``file:line:column: field: message`` (:class:`~micropush.errors.Issue`), all of
them at once. Booleans are YAML 1.2's ``true``/``false`` only, so a key such as
``on:`` stays a string. Duplicate keys are errors.

Names are resolved here too: ``use:`` macro names (recursively) and the
experiment's ``profile``. A name is a path to an existing file (relative to the
file that names it, or to the working directory) or a built-in name from
:mod:`micropush.resources`; an unknown one raises
:class:`~micropush.errors.ResolutionError` at the field that named it.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any, Literal, TypeVar

import yaml
from pydantic import BaseModel, ValidationError
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from micropush.errors import ConfigError, Issue, ResolutionError
from micropush.hardware.registry import backend, backends, kinds
from micropush.resources import BuiltinKind, builtin_file, builtin_names
from micropush.spec.capabilities import run_problems
from micropush.spec.experiment import ExperimentSpec, RunUseSpec
from micropush.spec.machine import MachineSpec
from micropush.spec.macro import MacroSpec, parameter_refs
from micropush.spec.messages import Path, data_path, dotted, known_fields, message
from micropush.spec.profile import ProfileSpec

__all__ = [
    "Document",
    "Kind",
    "detect_kind",
    "load_any",
    "load_experiment",
    "load_macro",
    "load_profile",
    "load_run",
    "read_document",
    "resolve_macro",
    "resolve_macros",
    "resolve_profile",
    "resolve_profile_of",
]

Kind = Literal["experiment", "macro", "profile"]
Model = TypeVar("Model", bound=BaseModel)
Profile = TypeVar("Profile", bound=ProfileSpec)


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 booleans: only true/false, never yes/no/on/off."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:bool"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool",
    re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"),
)


@dataclass
class Document:
    """A YAML file as plain data, with the 1-based (line, column) of every node."""

    file: str
    path: FsPath
    data: dict[str, Any]
    marks: dict[Path, tuple[int, int]] = field(default_factory=dict)
    key_marks: dict[Path, tuple[int, int]] = field(default_factory=dict)

    def locate(self, path: Path, *, key: bool = False) -> tuple[int, int]:
        """Where the node at ``path`` (its key, if ``key``) starts; else its nearest parent."""
        if key and path in self.key_marks:
            return self.key_marks[path]
        while path:
            if path in self.marks:
                return self.marks[path]
            path = path[:-1]
        return self.marks.get((), (1, 1))

    def issue(self, path: Path, text: str, *, key: bool = False, at: Path | None = None) -> Issue:
        """An :class:`Issue` for ``path``, located at ``at`` (default: ``path``)."""
        line, column = self.locate(path if at is None else at, key=key)
        return Issue(self.file, line, column, dotted(path), text)


def _display(path: FsPath) -> str:
    """A path as shown in messages: relative to the working directory if inside it."""
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return str(path)
    return str(path) if rel.startswith("..") else rel


def _whole_file(file: str, text: str) -> ConfigError:
    return ConfigError(Issue(file, 1, 1, "", text))


#: Limits on what a YAML file may hold: its size in bytes, the depth of its nesting and
#: the number of values it expands to (with every alias expanded).
MAX_FILE_BYTES = 1_000_000
MAX_DEPTH = 32
MAX_VALUES = 100_000


def _read_text(path: FsPath, file: str) -> str:
    if not path.exists():
        raise _whole_file(file, "file not found")
    if path.is_dir():
        raise _whole_file(file, "is a directory, not a YAML file")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise _whole_file(
                file,
                f"file is {size / 1e6:.1f} MB; a micropush YAML file is at most "
                f"{MAX_FILE_BYTES / 1e6:g} MB",
            )
        raw = path.read_bytes()
    except OSError as e:
        raise _whole_file(file, f"cannot read file: {e.strerror}") from None
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise _whole_file(
            file, "the file is UTF-16 (it starts with a UTF-16 byte-order mark); save it as UTF-8"
        )
    if b"\x00" in raw:
        half = max(1, len(raw) // 2)
        utf16 = max(raw[0::2].count(0), raw[1::2].count(0)) > 0.4 * half
        text = (
            "a NUL byte: UTF-16 without a byte-order mark? save it as UTF-8"
            if utf16
            else "not a YAML file: binary content (a NUL byte)"
        )
        raise _at_offset(file, raw, raw.index(b"\x00"), text)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise _at_offset(
            file,
            raw,
            e.start,
            f"not UTF-8: byte 0x{raw[e.start]:02x} (a Latin-1 or Windows-1252 file? "
            "save it as UTF-8)",
        ) from None
    if not text.strip():
        raise _whole_file(file, "file is empty")
    return text


def _at_offset(file: str, raw: bytes | str, offset: int, text: str) -> ConfigError:
    """An error at 1-based line and column of ``offset`` in the file's ``raw`` content."""
    newline = b"\n" if isinstance(raw, bytes) else "\n"
    line = raw.count(newline, 0, offset) + 1  # type: ignore[arg-type]  # raw and newline are both bytes or both str
    start = raw.rfind(newline, 0, offset) + 1  # type: ignore[arg-type]  # raw and newline are both bytes or both str
    return ConfigError(Issue(file, line, offset - start + 1, "", text))


def _invalid(file: str, e: yaml.MarkedYAMLError) -> ConfigError:
    mark = e.problem_mark or e.context_mark
    line, column = (mark.line + 1, mark.column + 1) if mark else (1, 1)
    problem = e.problem or e.context or "cannot parse"
    return ConfigError(Issue(file, line, column, "", f"invalid YAML: {problem}"))


def _at_mark(file: str, mark: yaml.Mark, text: str) -> ConfigError:
    return ConfigError(Issue(file, mark.line + 1, mark.column + 1, "", text))


def _check_shape(text: str, file: str) -> None:
    """Refuse, before anything is built, a document nested deeper than :data:`MAX_DEPTH`
    or expanding to more than :data:`MAX_VALUES` values (an alias bomb), at the place it
    goes too far. Reads YAML's event stream, which needs no recursion."""
    sizes: list[int] = [0]
    anchors_at: list[str | None] = []
    anchored: dict[str, int] = {}
    total = 0
    for ev in yaml.parse(text, Loader=_Loader):
        grew = 0
        if isinstance(ev, yaml.ScalarEvent):
            grew = 1
            if ev.anchor:
                anchored[ev.anchor] = 1
        elif isinstance(ev, yaml.AliasEvent):
            grew = anchored.get(ev.anchor, 1)
        elif isinstance(ev, yaml.CollectionStartEvent):
            if len(sizes) > MAX_DEPTH:
                raise _at_mark(file, ev.start_mark, f"nested more than {MAX_DEPTH} levels deep")
            sizes.append(1)
            anchors_at.append(ev.anchor)
            total += 1
        elif isinstance(ev, yaml.CollectionEndEvent):
            size = sizes.pop()
            anchor = anchors_at.pop()
            if anchor:
                anchored[anchor] = size
            sizes[-1] += size
        if grew:
            sizes[-1] += grew
            total += grew
        if total > MAX_VALUES:
            raise _at_mark(
                file,
                ev.start_mark,
                f"expands to more than {MAX_VALUES} values (aliases of aliases?)",
            )


def _compose(text: str, file: str) -> Node | None:
    try:
        _check_shape(text, file)
        loader = _Loader(text)
    except yaml.reader.ReaderError as e:
        char = e.character if isinstance(e.character, str) else chr(e.character)
        raise _at_offset(
            file, text, e.position, f"a character YAML does not allow: {char!r} (U+{ord(char):04X})"
        ) from None
    except yaml.MarkedYAMLError as e:
        raise _invalid(file, e) from None
    try:
        return loader.get_single_node()
    except yaml.MarkedYAMLError as e:
        raise _invalid(file, e) from None
    except yaml.YAMLError:
        raise _whole_file(file, "not a YAML file: unreadable characters") from None
    finally:
        loader.dispose()


def _kind_of_node(node: Node) -> str:
    if isinstance(node, SequenceNode):
        return "a list"
    if isinstance(node, ScalarNode):
        return "a single value"
    return "something else"


class _Builder:
    """Turns composed YAML nodes into plain data, recording marks and duplicate keys."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc
        self.loader = _Loader("")
        self.issues: list[Issue] = []
        self.active: set[int] = set()

    def build(self, node: Node, path: Path) -> Any:
        self.doc.marks[path] = (node.start_mark.line + 1, node.start_mark.column + 1)
        if id(node) in self.active:
            self.issues.append(self.doc.issue(path, "recursive YAML alias"))
            return None
        self.active.add(id(node))
        try:
            if isinstance(node, MappingNode):
                return self._mapping(node, path)
            if isinstance(node, SequenceNode):
                return [self.build(item, (*path, i)) for i, item in enumerate(node.value)]
            return self.loader.construct_object(node, deep=True)
        finally:
            self.active.discard(id(node))

    def _mapping(self, node: MappingNode, path: Path) -> dict[str, Any]:
        seen: dict[str, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, ScalarNode):
                continue
            key = key_node.value
            line = key_node.start_mark.line + 1
            if key in seen:
                self.doc.key_marks[(*path, key)] = (line, key_node.start_mark.column + 1)
                self.issues.append(
                    self.doc.issue(
                        (*path, key), f"duplicate key (first at line {seen[key]})", key=True
                    )
                )
            else:
                seen[key] = line
        try:
            self.loader.flatten_mapping(node)
        except yaml.MarkedYAMLError as e:
            self.issues.append(self.doc.issue(path, f"invalid YAML merge: {e.problem}"))
        out: dict[str, Any] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, ScalarNode):
                mark = key_node.start_mark
                self.issues.append(
                    Issue(
                        self.doc.file,
                        mark.line + 1,
                        mark.column + 1,
                        dotted(path),
                        "a key must be a plain name",
                    )
                )
                continue
            key = str(key_node.value)
            child = (*path, key)
            self.doc.key_marks.setdefault(
                child, (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            )
            out[key] = self.build(value_node, child)
        return out


def read_document(path: str | os.PathLike[str]) -> Document:
    """Read a YAML file into a :class:`Document`; raise :class:`ConfigError` if unusable."""
    fs_path = FsPath(path)
    file = str(path)
    node = _compose(_read_text(fs_path, file), file)
    if node is None:
        raise _whole_file(file, "file is empty")
    if not isinstance(node, MappingNode):
        raise _whole_file(
            file, f"not a YAML mapping of 'key: value' lines (got {_kind_of_node(node)})"
        )
    doc = Document(file=file, path=fs_path.resolve(), data={})
    builder = _Builder(doc)
    doc.data = builder.build(node, ())
    if builder.issues:
        raise ConfigError(builder.issues)
    return doc


def _issues(doc: Document, error: ValidationError, model: type[BaseModel]) -> list[Issue]:
    """One located :class:`Issue` per pydantic error (see module docstring)."""
    out: list[Issue] = []
    for err in error.errors():
        path, is_key = data_path(err["loc"], doc.data)
        text = message(err, known_fields(model, err["loc"]))
        if err["type"] in ("union_tag_invalid", "union_tag_not_found"):
            tag = str((err.get("ctx") or {}).get("discriminator", "")).strip("'")
            if tag and _get(doc.data, (*path, tag)) is not None:
                path = (*path, tag)
        if err["type"] == "extra_forbidden" or is_key:
            out.append(doc.issue(path, text, key=True))
        elif err["type"] == "missing":
            out.append(doc.issue(path, text, at=path[:-1]))
        else:
            out.append(doc.issue(path, text))
    return out


def _get(data: object, path: Path) -> object:
    """The value at ``path`` in ``data``, or None if there is none."""
    for elem in path:
        if isinstance(data, dict):
            data = data.get(elem)
        elif isinstance(data, list) and isinstance(elem, int) and 0 <= elem < len(data):
            data = data[elem]
        else:
            return None
    return data


def _sorted(issues: list[Issue]) -> list[Issue]:
    unique = list(dict.fromkeys(issues))
    return sorted(unique, key=lambda i: (i.file, i.line, i.column))


def _validate(doc: Document, model: type[Model]) -> Model:
    try:
        return model.model_validate(doc.data)
    except ValidationError as e:
        issues = _issues(doc, e, model)
        if model is MacroSpec:
            issues = _relocate_defaults(doc, issues)
        raise ConfigError(_sorted(issues)) from None


def _relocate_defaults(doc: Document, issues: list[Issue]) -> list[Issue]:
    """Point errors caused by a parameter's default at that default, not at its use."""
    refs = {dotted(("states", *p)): name for p, name in parameter_refs(doc.data.get("states"))}
    params = doc.data.get("parameters")
    out = []
    for issue in issues:
        name = refs.get(issue.field)
        if name and isinstance(params, dict) and isinstance(params.get(name), dict):
            at = ("parameters", name, "default")
            if "default" in params[name] and not issue.message.startswith("unknown parameter"):
                moved = doc.issue(at, f"{issue.message} (used by {issue.field})")
                out.append(moved)
                continue
        out.append(issue)
    return out


# ---------------------------------------------------------------- name resolution


@dataclass
class _Origin:
    """The file and field that named something, for locating resolution errors."""

    doc: Document | None
    path: Path
    file: str = "<argument>"

    def error(self, text: str) -> ResolutionError:
        if self.doc is None and self.file.startswith("--"):
            return ResolutionError(Issue("command line", 0, 0, self.file, text))
        if self.doc is None:
            return ResolutionError(Issue(self.file, 0, 0, dotted(self.path), text))
        return ResolutionError(self.doc.issue(self.path, text))


def _find_file(
    kind: BuiltinKind, name: str, base_dir: FsPath | None, origin: _Origin, noun: str
) -> FsPath:
    candidate = FsPath(name).expanduser()
    places = [candidate] if candidate.is_absolute() else [FsPath.cwd() / candidate]
    if base_dir is not None and not candidate.is_absolute():
        places.insert(0, base_dir / candidate)
    for place in places:
        if place.is_file():
            return place
    builtin = builtin_file(kind, name)
    if builtin is not None:
        return builtin
    known = ", ".join(builtin_names(kind)) or "none"
    raise origin.error(
        f"unknown {noun} {name!r}; built-in {noun}s: {known} (or a path to a .yaml file)"
    )


@dataclass
class _Resolver:
    """Resolves ``use:`` names recursively, binding and checking each use."""

    cache: dict[FsPath, tuple[MacroSpec, Document]] = field(default_factory=dict)
    found: dict[str, MacroSpec] = field(default_factory=dict)

    def macro(self, name: str, origin: _Origin) -> tuple[MacroSpec, Document]:
        base = origin.doc.path.parent if origin.doc is not None else None
        path = _find_file("macros", name, base, origin, "macro").resolve()
        if path not in self.cache:
            doc = read_document(path)
            doc.file = _display(path)
            self.cache[path] = (_validate(doc, MacroSpec), doc)
        spec, doc = self.cache[path]
        self.found.setdefault(name, spec)
        return spec, doc

    def run(self, doc: Document, spec: ExperimentSpec) -> None:
        """Resolve and check every macro an experiment's ``run`` uses."""
        if isinstance(spec.run, RunUseSpec):
            self.use(doc, ("run",), spec.run.use, spec.run.with_, ())
        else:
            self.machine(doc, ("run",), spec.run, ())

    def machine(
        self, doc: Document, at: Path, machine: MachineSpec, stack: tuple[FsPath, ...]
    ) -> None:
        for state, use in machine.macro_names():
            values = machine.states[state].with_
            self.use(doc, (*at, "states", state), use, values, stack)

    def use(
        self,
        doc: Document,
        at: Path,
        name: str,
        values: Mapping[str, object],
        stack: tuple[FsPath, ...],
    ) -> None:
        spec, mdoc = self.macro(name, _Origin(doc, (*at, "use")))
        if mdoc.path in stack:
            chain = " -> ".join(p.stem for p in (*stack, mdoc.path))
            raise ResolutionError(doc.issue((*at, "use"), f"macro uses itself: {chain}"))
        unknown = [k for k in values if k not in spec.parameters]
        if unknown:
            takes = ", ".join(spec.parameters) or "no parameters"
            raise ConfigError(
                [
                    doc.issue(
                        (*at, "with", k),
                        f"unknown parameter of macro {name!r}; it takes: {takes}",
                        key=True,
                    )
                    for k in unknown
                ]
            )
        missing = spec.missing(values)
        if missing:
            where = (*at, "with") if (*at, "with") in doc.marks else (*at, "use")
            raise ConfigError(
                doc.issue(
                    where,
                    f"macro {name!r} needs with: {', '.join(missing)} (no default)",
                    key=where[-1] == "with",
                )
            )
        data, origins = spec.bind_data(values)
        try:
            bound = MachineSpec.model_validate(data)
        except ValidationError as e:
            raise ConfigError(
                _sorted(self._bound_issues(doc, at, mdoc, e, data, origins, values))
            ) from None
        self.machine(mdoc, (), bound, (*stack, mdoc.path))

    @staticmethod
    def _bound_issues(
        doc: Document,
        at: Path,
        mdoc: Document,
        error: ValidationError,
        data: dict[str, Any],
        origins: dict[Path, str],
        values: Mapping[str, object],
    ) -> list[Issue]:
        """Errors of a bound macro: at the ``with`` value that caused them, else in the macro."""
        out = []
        for err in error.errors():
            path, _ = data_path(err["loc"], data)
            text = message(err, known_fields(MachineSpec, err["loc"]))
            param = next(
                (origins[path[:n]] for n in range(len(path), 0, -1) if path[:n] in origins), None
            )
            if param is not None and param in values:
                out.append(doc.issue((*at, "with", param), f"{text} (for {dotted(path)})"))
            else:
                out.append(mdoc.issue(path, text))
        return out


# ---------------------------------------------------------------- public API


_NOUNS: dict[str, str] = {
    "experiment": "an experiment",
    "macro": "a macro",
    "profile": "a hardware profile",
}
_MARKS: tuple[tuple[str, str], ...] = (
    ("run", "experiment"),
    ("states", "macro"),
    ("kind", "profile"),
)


def _check_kind(doc: Document, wanted: Kind) -> None:
    """Refuse, in one line, a file of another kind than ``wanted`` (an experiment given
    as a profile), rather than list the fields it lacks."""
    has = [(key, kind) for key, kind in _MARKS if key in doc.data]
    if not has or any(kind == wanted for _, kind in has):
        return
    key, kind = has[0]
    raise ConfigError(
        doc.issue(
            (key,),
            f"this file is {_NOUNS[kind]} (it has '{key}:'), not {_NOUNS[wanted]}",
            key=True,
        )
    )


def _experiment(doc: Document, profile: ProfileSpec | None = None) -> ExperimentSpec:
    _check_kind(doc, "experiment")
    spec = _validate(doc, ExperimentSpec)
    own = _profile_at(spec.profile, _Origin(doc, ("profile",)))
    resolver = _Resolver()
    resolver.run(doc, spec)
    _check_capabilities(doc, spec, profile or own, resolver.found)
    return spec


def _check_capabilities(
    doc: Document, spec: ExperimentSpec, profile: ProfileSpec, macros: dict[str, MacroSpec]
) -> None:
    """Everything that keeps the experiment from running on the profile
    (:func:`~micropush.spec.capabilities.run_problems`), located in the experiment."""
    problems = run_problems(spec, profile, lambda name: macros[name])
    if problems:
        raise ConfigError(_sorted([doc.issue(path, text) for path, text in problems]))


def _macro(doc: Document) -> MacroSpec:
    _check_kind(doc, "macro")
    spec = _validate(doc, MacroSpec)
    _Resolver().machine(doc, (), spec.machine(), (doc.path,))
    return spec


def _profile(doc: Document) -> ProfileSpec:
    """Validate a profile against the spec model of its ``kind``; a kind whose backend
    is not installed is refused here, as ``run`` would refuse it."""
    _check_kind(doc, "profile")
    kind = doc.data.get("kind")
    known = ", ".join(kinds())
    if not isinstance(kind, str):
        at: Path = ("kind",) if "kind" in doc.data else ()
        text = "missing" if "kind" not in doc.data else f"expected a kind name, got {kind!r}"
        raise ConfigError(doc.issue(("kind",), f"{text}; expected one of: {known}", at=at))
    entry = backend(kind)
    if entry is None:
        raise ConfigError(doc.issue(("kind",), f"unknown kind {kind!r}; expected one of: {known}"))
    model = entry.profile_spec()
    issues: list[Issue] = []
    spec = None
    try:
        spec = model.model_validate(doc.data)
    except ValidationError as e:
        issues = [_other_kinds_field(doc, kind, i) for i in _issues(doc, e, model)]
    if not entry.installed():
        issues.append(
            doc.issue(
                ("kind",),
                f"no backend for kind {kind!r} is installed (its driver "
                f"{entry.driver_module} is missing)",
            )
        )
    if issues:
        raise ConfigError(_sorted(issues))
    assert isinstance(spec, ProfileSpec)
    return spec


def _other_kinds_field(doc: Document, kind: str, issue: Issue) -> Issue:
    """An unknown top-level field that another kind of profile has says so."""
    field = issue.field
    if "." in field or "[" in field or not issue.message.startswith("unknown field"):
        return issue
    owners = [
        k
        for k, b in sorted(backends().items())
        if k != kind and field in getattr(b.profile_spec(), "model_fields", {})
    ]
    if not owners:
        return issue
    own = ", ".join(sorted(backend(kind).profile_spec().model_fields))  # type: ignore[union-attr]  # the kind was checked to have a backend just above
    return Issue(
        issue.file,
        issue.line,
        issue.column,
        field,
        f"belongs to {' and '.join(owners)} profiles, not to a {kind} profile; a {kind} "
        f"profile has: {own}",
    )


def _profile_at(name: str, origin: _Origin) -> ProfileSpec:
    base = origin.doc.path.parent if origin.doc is not None else None
    path = _find_file("hardware_profiles", name, base, origin, "profile")
    doc = read_document(path)
    doc.file = _display(path.resolve()) if origin.doc is not None else str(path)
    return _profile(doc)


def load_experiment(path: str | os.PathLike[str]) -> ExperimentSpec:
    """Load and validate an experiment, resolving its profile and every ``use:`` macro."""
    return _experiment(read_document(path))


def load_run(
    path: str | os.PathLike[str], profile: str | None = None
) -> tuple[ExperimentSpec, ProfileSpec]:
    """The experiment and the profile it runs on (``profile``, a name or path, else the
    experiment's own), checked together: the profile's rig must have every capability
    the experiment needs."""
    doc = read_document(path)
    chosen = None if profile is None else resolve_profile(profile, file="--profile")
    spec = _experiment(doc, chosen)
    return spec, chosen or resolve_profile(spec.profile, base_dir=doc.path.parent)


def load_macro(path: str | os.PathLike[str]) -> MacroSpec:
    """Load and validate a macro (parameters at their defaults), resolving its ``use:``."""
    return _macro(read_document(path))


def load_profile(path: str | os.PathLike[str]) -> ProfileSpec:
    """Load and validate a hardware profile."""
    return _profile(read_document(path))


def detect_kind(doc: Document) -> Kind:
    """Tell an experiment (``run:``), a macro (``states:``) and a profile (``kind:``) apart."""
    data = doc.data
    if "run" in data:
        return "experiment"
    if "states" in data:
        return "macro"
    if "kind" in data and ("sensor" in data or "stages" in data or data["kind"] in backends()):
        return "profile"
    raise _whole_file(
        doc.file,
        "cannot tell what this file is: an experiment has 'run:', a macro has 'states:', "
        f"a hardware profile has 'kind:' ({', '.join(kinds())})",
    )


def load_any(path: str | os.PathLike[str]) -> tuple[Kind, ExperimentSpec | MacroSpec | ProfileSpec]:
    """Load an experiment, macro or profile, whichever the file's content says it is."""
    doc = read_document(path)
    kind = detect_kind(doc)
    loaders: dict[str, Callable[[Document], ExperimentSpec | MacroSpec | ProfileSpec]] = {
        "experiment": _experiment,
        "macro": _macro,
        "profile": _profile,
    }
    return kind, loaders[kind](doc)


def resolve_profile(
    name_or_path: str | os.PathLike[str],
    *,
    base_dir: str | os.PathLike[str] | None = None,
    file: str = "<argument>",
) -> ProfileSpec:
    """A profile by file path or built-in name (e.g. ``"simulated"``).

    An unknown name raises :class:`ResolutionError` listing the built-in names,
    reported against ``file`` (where the name came from, e.g. a command line).
    """
    origin = _Origin(None, ("profile",), file)
    if base_dir is None:
        return _profile_at(str(name_or_path), origin)
    candidate = FsPath(base_dir) / name_or_path
    return _profile_at(str(candidate if candidate.is_file() else name_or_path), origin)


def resolve_profile_of(kind: type[Profile], name_or_path: str | os.PathLike[str]) -> Profile:
    """A profile as :func:`resolve_profile` finds it, which must be of the spec model
    ``kind`` (say :class:`~micropush.spec.profile.RtProfileSpec`).

    Raises:
        ConfigError: the profile is of another kind (one line naming both).
    """
    profile = resolve_profile(name_or_path)
    if not isinstance(profile, kind):
        raise ConfigError(
            Issue(
                str(name_or_path),
                1,
                1,
                "kind",
                f"profile {profile.name!r} is of kind {profile.kind!r}; expected a {kind.__name__}",
            )
        )
    return profile


def resolve_macro(
    name: str,
    *,
    base_dir: str | os.PathLike[str] | None = None,
    file: str = "<argument>",
) -> MacroSpec:
    """A macro by file path or built-in name, validated with its ``use:`` resolved."""
    origin = _Origin(None, ("use",), file)
    if base_dir is not None and (FsPath(base_dir) / name).is_file():
        name = str(FsPath(base_dir) / name)
    path = _find_file("macros", name, None, origin, "macro")
    return _macro(read_document(path))


def resolve_macros(
    spec: ExperimentSpec | MacroSpec, base_dir: str | os.PathLike[str] | None = None
) -> dict[str, MacroSpec]:
    """Every macro ``spec`` uses, directly or through other macros, by the name used."""
    resolver = _Resolver()
    doc = Document(file="<spec>", path=FsPath(base_dir or FsPath.cwd()) / "<spec>", data={})
    if isinstance(spec, ExperimentSpec):
        resolver.run(doc, spec)
    else:
        resolver.machine(doc, (), spec.machine(), ())
    return resolver.found

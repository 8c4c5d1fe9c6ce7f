"""``micropush bench fuzz``: mutated YAML files must be refused or accepted, never crash.

Every shipped experiment, macro and hardware profile is mutated at random
(:func:`mutate`): keys dropped, misspelt or doubled; values replaced by other types,
non-finite or huge numbers, wrong or exploding units, long strings, deep nesting or huge
counts; the structure changed; the text cut short, re-encoded (Latin-1, UTF-16), filled
with control bytes or given an alias bomb. Each input goes through ``micropush
validate`` in this process (:func:`decide`, given the command line's entry point, which
sits above the benches), and an experiment that validates has its
simulated rig built as well (where a count's size would show). The verdict holds if the
exit status is 0 or 2, no traceback or ``internal error`` is printed, and the input is
decided within :data:`TIME_LIMIT_S`; the process's peak resident memory is reported.

The test suite drives :func:`mutate` from hypothesis; the bench from ``random``, in
worker processes of :data:`CHUNK` inputs each.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import json
import math
import random
import resource
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import yaml

from micropush.loader import MAX_FILE_BYTES
from micropush.resources import KINDS, builtin_dir

__all__ = [
    "TIME_LIMIT_S",
    "Command",
    "Verdict",
    "bench_fuzz",
    "decide",
    "entry",
    "format_failure",
    "mutate",
    "shipped_files",
    "warm_up",
]

#: Seconds within which every input must be decided.
TIME_LIMIT_S = 2.0

#: A command line's entry: its arguments in, its exit status out (``micropush.cli.main``).
Command = Callable[[Sequence[str]], int]

_WRONG_VALUES: tuple[Any, ...] = (
    None,
    True,
    0,
    -1,
    10**9,
    10**400,
    1e308,
    float("inf"),
    float("-inf"),
    float("nan"),
    "",
    "x" * 10_000,
    "5 kg",
    "9**9**9 uN",
    "1e999 um",
    "-3 mm/s",
    "nan deg",
    "10 um * 1e9",
    "()",
    [],
    {},
    [1, 2, 3],
    {"a": 1},
    "\x00\x01",
    "🙂 µm",
)


def shipped_files() -> list[Path]:
    """Every YAML file shipped in ``experiments/``, ``macros/`` and ``hardware_profiles/``."""
    return sorted(p for kind in KINDS for p in builtin_dir(kind).glob("*.yaml"))


#: Most paths into a document a mutation chooses from (repeated lists multiply them).
_MAX_PATHS = 20_000


def _paths(data: Any) -> Iterator[tuple[Any, ...]]:
    """Paths into ``data``, the root first, at most :data:`_MAX_PATHS` (no recursion:
    data may nest deeply)."""
    stack: list[tuple[tuple[Any, ...], Any]] = [((), data)]
    count = 0
    while stack and count < _MAX_PATHS:
        count += 1
        at, value = stack.pop()
        yield at
        if len(stack) > _MAX_PATHS:
            continue
        if isinstance(value, dict):
            stack.extend(((*at, k), v) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend(((*at, i), v) for i, v in enumerate(value))


def _too_big(data: Any, cap: int = 200_000) -> bool:
    """Whether ``data`` holds more than ``cap`` values (counting repeats)."""
    stack, count = [data], 0
    while stack:
        value = stack.pop()
        count += 1
        if count > cap:
            return True
        if isinstance(value, dict):
            stack.extend(value.values())
        elif isinstance(value, list):
            stack.extend(value)
    return False


def _get(data: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        data = data[p]
    return data


def _set(data: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    _get(data, path[:-1])[path[-1]] = value
    return data


def _nested(depth: int) -> Any:
    value: Any = 1
    for _ in range(depth):
        value = {"a": value}
    return value


def _tree_mutation(data: Any, rng: random.Random) -> Any:
    paths = list(_paths(data))
    path = rng.choice(paths)
    parent = _get(data, path[:-1]) if path else None
    choice = rng.randrange(9)
    if choice == 0 and path and isinstance(parent, dict):
        del parent[path[-1]]
    elif choice == 1 and path and isinstance(parent, dict):
        key = str(path[-1])
        parent[key[:-1] + rng.choice("aeiouxz_") if key else "x"] = parent.pop(path[-1])
    elif choice == 2:
        data = _set(data, path, rng.choice(_WRONG_VALUES))
    elif choice == 3:
        data = _set(data, path, _nested(rng.choice((50, 200, 500, 2000))))
    elif choice == 4:
        data = _set(data, path, [_get(data, path)] * rng.choice((1, 2, 1000)))
    elif choice == 5:
        old = _get(data, path)
        if isinstance(old, int | float) and not isinstance(old, bool):
            data = _set(data, path, old * rng.choice((-1, 0, 1e6, 1e12, 1e300)))
        elif isinstance(old, str) and " " in old:
            _number, unit = old.split(" ", 1)
            data = _set(data, path, f"{rng.choice(('1e300', '-0', 'inf', '2**99'))} {unit}")
        else:
            data = _set(data, path, 100_000_000)
    elif choice == 6 and isinstance(_get(data, path), dict):
        _get(data, path)[rng.choice(("count", "modes", "states", "max_visits", "extra"))] = (
            rng.choice((10**8, 10**12, -5, "many"))
        )
    elif choice == 7:
        data = _set(data, path, str(_get(data, path)))
    else:
        data = _set(data, path, rng.choice((["a"] * 5, {"k": None}, 3.5)))
    return data


def _alias_bomb(levels: int) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, levels):
        refs = ", ".join([f"*a{i - 1}"] * 10)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "\n".join(lines) + "\n"


def _text_mutation(text: str, rng: random.Random) -> bytes:
    choice = rng.randrange(8)
    if choice == 0:
        return text[: rng.randrange(len(text) + 1)].encode()
    if choice == 1:
        lines = text.splitlines(keepends=True)
        i = rng.randrange(len(lines) + 1)
        return "".join([*lines[:i], "comment: café ÷ µ\n", *lines[i:]]).encode("latin-1", "replace")
    if choice == 2:
        return ("description: µm über\n" + text).encode("utf-16")
    if choice == 3:
        i = rng.randrange(len(text) + 1)
        return (
            text[:i]
            + rng.choice(("\x00", "\x07", "\t", "\r", "\ufeff", "{", "&x", "*y"))
            + text[i:]
        ).encode("utf-8", "replace")
    if choice == 4:
        return (_alias_bomb(rng.choice((4, 6, 9))) + text).encode()
    if choice == 5:
        lines = text.splitlines(keepends=True)
        if lines:
            line = rng.choice(lines)
            return (text + line).encode()  # a key given twice, or a stray line
        return text.encode()
    if choice == 6:
        return ("[" * rng.choice((100, 1000, 10_000)) + "\n" + text).encode()
    return (text + "\n" + "x: " + "y" * rng.choice((10**3, 10**5, 2 * 10**6)) + "\n").encode()


def mutate(source: Path, rng: random.Random) -> bytes:
    """One mutated version of the YAML file ``source``, as the bytes of a file."""
    text = source.read_text(encoding="utf-8")
    if rng.random() < 0.3:
        return _text_mutation(text, rng)
    data = yaml.safe_load(text)
    try:
        for _ in range(rng.choice((1, 1, 2, 3))):
            data = _tree_mutation(data, rng)
            if _too_big(data):  # repeated lists of repeated lists: a file far too big
                return (text + "x: " + "y" * 2 * MAX_FILE_BYTES + "\n").encode()
        return yaml.safe_dump(data, sort_keys=False, allow_unicode=True).encode()
    except (yaml.YAMLError, RecursionError, ValueError):  # nested too deep to write
        return ("description: " + "[" * 2000 + "\n" + text).encode()


@dataclass(frozen=True)
class Verdict:
    """How one input was decided."""

    status: int
    seconds: float
    traceback: bool
    output: str

    @property
    def ok(self) -> bool:
        """Exit 0 or 2, no traceback or internal error, and decided in time."""
        return self.status in (0, 2) and not self.traceback and self.seconds <= TIME_LIMIT_S


class _TooLong(BaseException):
    """An input undecided past its time (not an Exception: nothing may catch it)."""


@contextlib.contextmanager
def _deadline(seconds: float) -> Iterator[None]:
    """Interrupt the block after ``seconds`` (main thread, POSIX), so a hang is a verdict."""
    if not hasattr(signal, "setitimer"):
        yield
        return

    def ring(_signum: int, _frame: FrameType | None) -> None:
        raise _TooLong

    previous = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def decide(path: Path, command: Command, hang_after_s: float = 5 * TIME_LIMIT_S) -> Verdict:
    """Validate ``path`` with ``command(["validate", path])``, as ``micropush validate``
    does (and build the simulated rig of an experiment that validates); time it and
    capture what it prints."""
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    try:
        with (
            _deadline(hang_after_s),
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
        ):
            status = command(["validate", str(path)])
            if status == 0:
                _build_rig(path)
    except _TooLong:
        status = -1
        err.write(f"undecided after {hang_after_s:g} s\n")
    seconds = time.perf_counter() - t0
    text = out.getvalue() + err.getvalue()
    return Verdict(status, seconds, "Traceback" in text or "internal error" in text, text[-2000:])


def warm_up(command: Command) -> None:
    """Decide each shipped file once, untimed: the first rig built in a process loads
    (or, on a fresh install, compiles) the simulator's kernels, which is no input's cost."""
    for source in shipped_files():
        decide(source, command, hang_after_s=600.0)


def entry(name: str) -> Command:
    """The command line named ``"module:function"``."""
    module, _, attr = name.partition(":")
    command: Command = getattr(importlib.import_module(module), attr)
    return command


def _build_rig(path: Path) -> None:
    """Build and open the simulated rig of an experiment (nothing for other files, or for
    an experiment on a profile of another kind)."""
    from micropush.hardware.registry import make_rig
    from micropush.loader import load_any, resolve_profile

    kind, spec = load_any(path)
    if kind != "experiment":
        return
    profile = resolve_profile(spec.profile, base_dir=path.parent)  # type: ignore[union-attr]  # an experiment was loaded here, which has a profile
    if profile.kind != "simulated":
        return  # a rig reached over a link: building it would connect, not measure
    rig = make_rig(profile, spec, spec.seed)  # type: ignore[union-attr]  # an experiment was loaded here, which has a seed
    with rig:
        rig.read(1)


def _peak_rss_mb() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


#: Inputs decided by one worker process: the process's peak memory is then the imports'
#: and the worst input's, not what thousands of inputs leave on the heap.
CHUNK = 500


def _chunk(seed: int, index: int, n: int, work: Path, command: Command) -> dict[str, Any]:
    """Decide ``n`` inputs drawn from the stream ``(seed, index)``; each input is written
    to ``work`` before it is decided, so the one that kills a worker is known."""
    rng = random.Random(f"{seed}:{index}")
    files = shipped_files()
    warm_up(command)
    counts = {"tracebacks": 0, "exit3": 0, "other_exit": 0, "slow": 0}
    max_s = 0.0
    failures: list[dict[str, Any]] = []
    for _ in range(n):
        source = rng.choice(files)
        data = mutate(source, rng)
        path = work / f"input-{source.name}"
        for old in work.glob("input-*"):
            old.unlink()
        path.write_bytes(data)
        verdict = decide(path, command)
        max_s = max(max_s, verdict.seconds)
        counts["tracebacks"] += verdict.traceback
        counts["exit3"] += verdict.status == 3
        counts["slow"] += verdict.seconds > TIME_LIMIT_S
        counts["other_exit"] += verdict.status not in (0, 2, 3)
        if not verdict.ok:
            failures.append(
                {"source": str(source), "data": data.hex(), "verdict": verdict.__dict__}
            )
    for old in work.glob("input-*"):
        old.unlink()
    return {
        **counts,
        "inputs": n,
        "max_s": max_s,
        "max_rss_mb": _peak_rss_mb(),
        "failures": failures,
    }


def _worker(argv: list[str]) -> None:
    """Entry of a worker process: ``SEED INDEX N WORKDIR ENTRY``; writes ``result.json``."""
    seed, index, n, work = int(argv[0]), int(argv[1]), int(argv[2]), Path(argv[3])
    result = _chunk(seed, index, n, work, entry(argv[4]))
    (work / "result.json").write_text(json.dumps(result), encoding="utf-8")


def _run_chunk(seed: int, index: int, n: int, work: Path, command: str) -> dict[str, Any]:
    """One chunk in a fresh process; a worker that dies is a crash, its input kept."""
    work.mkdir(parents=True)
    code = "import sys; from micropush.bench.fuzz import _worker; _worker(sys.argv[1:])"
    proc = subprocess.run(
        [sys.executable, "-c", code, str(seed), str(index), str(n), str(work), command],
        capture_output=True,
        text=True,
        check=False,
    )
    result_file = work / "result.json"
    if proc.returncode == 0 and result_file.is_file():
        result: dict[str, Any] = json.loads(result_file.read_text(encoding="utf-8"))
        return result
    crashed = sorted(work.glob("input-*"))
    failure = {
        "source": crashed[0].name.removeprefix("input-") if crashed else "?",
        "data": crashed[0].read_bytes().hex() if crashed else "",
        "verdict": {
            "status": proc.returncode,
            "seconds": math.nan,
            "traceback": True,
            "output": proc.stderr[-2000:],
        },
    }
    return {
        "tracebacks": 1,
        "exit3": 0,
        "other_exit": 1,
        "slow": 0,
        "inputs": 0,
        "max_s": 0.0,
        "max_rss_mb": 0.0,
        "failures": [failure],
        "crashed": 1,
    }


def bench_fuzz(
    command: str,
    n: int = 1000,
    seed: int = 0,
    on_failure: Callable[[Path, bytes, Verdict], None] | None = None,
    jobs: int = 1,
) -> dict[str, Any]:
    """Decide ``n`` mutated inputs with the command line ``command`` (``"module:function"``,
    see :func:`entry`), :data:`CHUNK` per fresh worker process, ``jobs`` at a time; count
    tracebacks, exit-3s, slow inputs and crashed workers, and the workers' peak memory."""
    from concurrent.futures import ThreadPoolExecutor

    sizes = [min(CHUNK, n - start) for start in range(0, n, CHUNK)]
    totals: dict[str, Any] = {"tracebacks": 0, "exit3": 0, "other_exit": 0, "slow": 0}
    decided = crashes = 0
    max_s = max_rss = 0.0
    with (
        tempfile.TemporaryDirectory(prefix="micropush-fuzz-") as tmp,
        ThreadPoolExecutor(max_workers=jobs) as pool,
    ):
        futures = [
            pool.submit(_run_chunk, seed, k, size, Path(tmp) / f"chunk{k}", command)
            for k, size in enumerate(sizes)
        ]
        for future in futures:
            part = future.result()
            for key in totals:
                totals[key] += part[key]
            decided += part["inputs"]
            crashes += part.get("crashed", 0)
            max_s = max(max_s, part["max_s"])
            max_rss = max(max_rss, part["max_rss_mb"])
            for failure in part["failures"]:
                if on_failure is not None:
                    v = failure["verdict"]
                    verdict = Verdict(v["status"], v["seconds"], v["traceback"], v["output"])
                    on_failure(Path(failure["source"]), bytes.fromhex(failure["data"]), verdict)
    return {
        "inputs": n,
        "decided": decided,
        **totals,
        "crashed_workers": crashes,
        "max_s": max_s,
        "max_rss_mb": max_rss,
    }


def format_failure(name: str, verdict: Verdict) -> str:
    """An input ``bench fuzz`` found mishandled, as a line: the shipped file it was made
    from, its exit status and time, and the line of its output that says what went
    wrong."""
    lines = verdict.output.strip().splitlines()
    last = [ln for ln in lines if "internal error" in ln or "Traceback" in ln] or lines[-1:]
    last = last or [""]
    return f"FAIL {name}: exit {verdict.status}, {verdict.seconds:.2f} s: {last[0]}"

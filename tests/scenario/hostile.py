"""Hostile scenarios for the fuzz suite: hypothesis strategies built from the seed scenario.

A case is TOML text plus the scenario keys it touched (``case.keys``). The strategies mutate
the leaves, tables and lists of the seed (wrong types, NaN/inf, extremes, huge counts,
deleted or unknown keys, semantic nonsense) or write hostile text (deep nesting, huge files).
:func:`run_check` runs ``gpmform scenario check`` in-process and returns what it printed.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import re
import time
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

from gpmform.scenario import seed_toml_text

SEED: dict[str, Any] = tomllib.loads(seed_toml_text())


@dataclass
class Case:
    """One hostile scenario: its TOML text and the dotted keys it changed."""

    text: str
    keys: list[str] = field(default_factory=list)
    kind: str = "mutation"


# ---------------------------------------------------------------------- TOML writing
_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else '"' + k.replace("\\", "\\\\").replace('"', '\\"') + '"'


def toml_value(v: Any) -> str:
    """``v`` as a TOML value (inline tables and arrays; nan and inf literals)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_text(d: dict[str, Any]) -> str:
    """A whole scenario: top-level scalars first, then one ``[section]`` per table."""
    head = [f"{_key(k)} = {toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    body = []
    for k, v in d.items():
        if isinstance(v, dict):
            body.append(f"[{_key(k)}]")
            body.extend(f"{_key(kk)} = {toml_value(vv)}" for kk, vv in v.items())
    return "\n".join(head + body) + "\n"


# ---------------------------------------------------------------------- paths of the seed
def _leaf_paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    if isinstance(node, dict):
        out = [prefix] if prefix else []
        for k, v in node.items():
            out.extend(_leaf_paths(v, (*prefix, k)))
        return out
    if isinstance(node, list):
        out = [prefix]
        for i, v in enumerate(node):
            out.extend(_leaf_paths(v, (*prefix, i)))
        return out
    return [prefix]


#: every table, list and value of the seed, plus the optional keys the seed leaves out
PATHS: list[tuple] = _leaf_paths(SEED) + [
    ("wind", "shear"),
    ("wind", "random", "peak_factor"),
    ("wind", "random", "f_min_hz"),
    ("wind", "random", "length_scale_m"),
    ("wind", "random", "mean_speed_mps"),
    ("wind", "random", "spectrum"),
    ("wind", "steady", "elevation_deg"),
    ("terrain", "base", "a"),
    ("terrain", "base", "g"),
    ("solver", "options"),
    ("solver", "options", "max_iter"),
    ("solver", "options", "tol"),
    ("solver", "options", "mu_strategy"),
    ("vehicle", "arm_m"),
    ("vehicle", "k_thrust"),
    ("vehicle", "gravity"),
    ("vehicle", "Ixx"),
]


def dotted(path: tuple) -> str:
    """``("wind", "random", "n_modes")`` -> ``wind.random.n_modes``; list items ``[i]``."""
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else str(p))
    return s


def _set(d: dict, path: tuple, value: Any) -> None:
    node: Any = d
    for p in path[:-1]:
        if isinstance(node, dict) and not isinstance(p, int):
            node = node.setdefault(p, {})
        elif isinstance(node, list) and isinstance(p, int) and p < len(node):
            node = node[p]
        else:
            return
    last = path[-1]
    if isinstance(node, dict) and not isinstance(last, int):
        node[last] = value
    elif isinstance(node, list) and isinstance(last, int) and last < len(node):
        node[last] = value


def _delete(d: dict, path: tuple) -> None:
    node = d
    for p in path[:-1]:
        try:
            node = node[p]
        except (KeyError, IndexError, TypeError):
            return
    with contextlib.suppress(KeyError, IndexError, TypeError):
        del node[path[-1]]


def _get(d: Any, path: tuple) -> Any:
    node = d
    for p in path:
        try:
            node = node[p]
        except (KeyError, IndexError, TypeError):
            return None
    return node


# ---------------------------------------------------------------------- value strategies
FLOATS = st.sampled_from(
    [
        math.nan,
        math.inf,
        -math.inf,
        1e308,
        -1e308,
        1.7976931348623157e308,
        1e-300,
        -1e-300,
        5e-324,
        0.0,
        -0.0,
        -1.0,
        1e15,
        1e6,
        -1e6,
        1e-9,
    ]
)
INTS = st.sampled_from(
    [
        0,
        -1,
        -5,
        2,
        3,
        10**4,
        10**6,
        10**9,
        2**31,
        2**53 + 1,
        9223372036854775807,
        -9223372036854775808,
    ]  # fmt: skip
)
WRONG = st.sampled_from(
    ["oops", "", "nan", "1e308", True, False, [], [1.0], [[1.0]], {}, {"a": 1}, [0]]
)


def _scaled(v: Any) -> st.SearchStrategy:
    """Semantic nonsense near the seed's value: sign flips and orders of magnitude."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return st.nothing()
    factors = st.sampled_from([-1.0, 0.0, 1e-6, 1e-3, 0.1, 0.5, 2.0, 10.0, 1e3, 1e6, 1e12])
    return factors.map(lambda f, v=v: type(v)(v * f) if isinstance(v, int) else v * f)


def hostile_value(original: Any) -> st.SearchStrategy:
    """A value to put where ``original`` was."""
    parts = [FLOATS, INTS, WRONG, st.floats(allow_nan=True, allow_infinity=True)]
    if isinstance(original, int | float) and not isinstance(original, bool):
        parts.append(_scaled(original))
        parts.append(st.integers(min_value=-(2**70), max_value=2**70))
    if isinstance(original, list):
        parts.append(st.lists(FLOATS | INTS, min_size=0, max_size=5))
        parts.append(st.just(original * 300))
        parts.append(st.just([original] * 3))
    return st.one_of(*parts)


@st.composite
def mutations(draw) -> Case:
    """1-3 changes of the seed: a value replaced, a key deleted, an unknown key added."""
    d = copy.deepcopy(SEED)
    keys = []
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        op = draw(st.sampled_from(["replace", "replace", "replace", "delete", "unknown"]))
        if op == "delete":
            _delete(d, path)
        elif op == "unknown":
            base = path if isinstance(_get(d, path), dict) else path[:-1]
            if not base or isinstance(base[-1], int) and not isinstance(_get(d, base), dict):
                base = (path[0],)
            if isinstance(_get(d, base), dict):
                name = draw(st.sampled_from(["speed", "duration", "Mass_kg", "x", "n-modes"]))
                path = (*base, name)
                _set(d, path, draw(FLOATS | INTS))
        else:
            _set(d, path, draw(hostile_value(_get(d, path))))
        keys.append(dotted(path))
    return Case(toml_text(d), keys)


def _nested(depth: int, kind: str) -> str:
    if kind == "array":
        return "[" * depth + "1" + "]" * depth
    return "{a = " * depth + "1" + "}" * depth


@st.composite
def hostile_texts(draw) -> Case:
    """Text-level attacks: deep nesting, long dotted headers, huge files, many peaks."""
    kind = draw(st.sampled_from(["deep", "dotted", "peaks", "padding", "binary", "rows"]))
    seed = seed_toml_text()
    if kind == "deep":
        depth = draw(st.sampled_from([40, 500, 3000, 100_000]))
        where = draw(st.sampled_from(["wind.steady.speed_mps", "solver.options", "name"]))
        section, _, key = where.rpartition(".")
        form = draw(st.sampled_from(["array", "table"]))
        text = (
            f"{key} = {_nested(depth, form)}\n"
            if not section
            else (
                toml_text({k: v for k, v in SEED.items() if k != section.split(".")[0]})
                + f"[{section}]\n{key} = {_nested(depth, form)}\n"
            )
        )
        return Case(text, [where, "scenario file"], kind)
    if kind == "dotted":
        depth = draw(st.sampled_from([40, 1000, 100_000]))
        return Case("[" + ".".join(["a"] * depth) + "]\nx = 1\n", ["a", "scenario file"], kind)
    if kind == "peaks":
        n = draw(st.sampled_from([1001, 5000, 100_000]))
        peak = "{x_m = 5000.0, y_m = 5000.0, height_m = 5.0, sigma_x_m = 1.0, sigma_y_m = 1.0}"
        d = {k: v for k, v in SEED.items() if k != "terrain"}
        text = toml_text(d) + "[terrain]\npeaks = [" + ", ".join([peak] * n) + "]\n"
        return Case(text, ["terrain.peaks", "scenario file"], kind)
    if kind == "padding":
        n = draw(st.sampled_from([2 * 2**20, 12 * 2**20]))
        return Case(seed + "#" * n + "\n", ["scenario file"], kind)
    if kind == "rows":
        rows = draw(st.sampled_from([[1, 2, 3, 1000], [1] + [2] * 600, [1, 10**6]]))
        d = copy.deepcopy(SEED)
        d["formation"]["rows"] = rows
        return Case(toml_text(d), ["formation.rows"], kind)
    return Case(seed[:200] + "\x00\x01\xff garbage", ["scenario file"], kind)


CASES = st.one_of(mutations(), mutations(), mutations(), hostile_texts())


# ---------------------------------------------------------------------- running a case
@dataclass
class Outcome:
    code: int
    out: str
    err: str
    seconds: float
    warnings: list[str]


def run_check(path: Path) -> Outcome:
    """``gpmform scenario check PATH`` in-process: exit code, stdout, stderr, time, warnings."""
    from gpmform.cli import main

    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with (
        warnings.catch_warnings(record=True) as caught,
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        warnings.simplefilter("always")
        code = main(["scenario", "check", str(path)])
    return Outcome(
        code, out.getvalue(), err.getvalue(), time.perf_counter() - t0,
        [f"{w.category.__name__}: {w.message}" for w in caught],
    )  # fmt: skip


def names_a_key(message: str, case: Case) -> bool:
    """Whether an error message names one of the case's keys (or a parent of one)."""
    if message.startswith("gpmform: error: scenario file "):
        return True  # size, nesting and syntax are refused for the file, before any key
    for key in case.keys:
        parts = re.split(r"[.\[]", key)
        # the key itself, or its section (a missing or wrong table is blamed on its parent)
        if key in message or parts[0] in message:
            return True
    return False


def problems(outcome: Outcome, case: Case, max_seconds: float = 10.0) -> list[str]:
    """What is wrong with a case's outcome (empty: a clean refusal or a valid scenario)."""
    bad = []
    if outcome.code not in (0, 2):
        bad.append(f"exit {outcome.code}")
    if "Traceback" in outcome.err or "Traceback" in outcome.out:
        bad.append("traceback")
    if outcome.seconds > max_seconds:
        bad.append(f"took {outcome.seconds:.1f} s")
    if outcome.warnings:
        bad.append(f"warnings {outcome.warnings[:2]}")
    if outcome.code == 2:
        lines = outcome.err.strip().splitlines()
        if len(lines) != 1 or not lines[0].startswith("gpmform: error: "):
            bad.append(f"not one error line: {outcome.err[:300]!r}")
        elif len(lines[0]) > 400:
            bad.append(f"message too long ({len(lines[0])} characters)")
        elif not names_a_key(lines[0], case):
            bad.append(f"names none of {case.keys}: {lines[0]!r}")
    return bad

"""Input limits of a scenario: size, nesting, counts and magnitudes, checked before parsing
the sections and before any model is built (docs/scenario.md, "Limits").

Each limit is far above any sensible scenario (the seed: 3 KB, depth 3, 5 peaks, 6
vehicles, 48 wind modes, 45 segments of order 6, 7 001 samples per vehicle) and low enough
that the largest accepted scenario is checked in seconds and fits in memory.
"""

from __future__ import annotations

import math
from typing import Any

from gpmform.wind.random_wind import MAX_MODES

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_DEPTH",
    "MAX_LIST_LENGTH",
    "MAX_MAGNITUDE",
    "MIN_MAGNITUDE",
    "MAX_PEAKS",
    "MAX_PEAK_OVERLAPS",
    "MAX_KEEPOUTS",
    "MAX_VEHICLES",
    "MAX_WIND_MODES",
    "MAX_SEGMENTS",
    "MAX_ORDER",
    "MAX_NODES",
    "MAX_MESH_ITERATIONS",
    "MAX_DURATION_S",
    "MAX_SAMPLES_PER_SECOND",
    "MAX_VEHICLE_SAMPLES",
    "check_text",
    "check_tree",
]

#: A scenario file larger than this is refused unread (the seed is about 3 KB)
MAX_FILE_BYTES = 1_000_000
#: Tables and arrays nested deeper than this (the seed: 3; Python's TOML parser recurses)
MAX_DEPTH = 32
#: Any array longer than this
MAX_LIST_LENGTH = 1000
#: |number| above this anywhere in the scenario (outside ``solver.options`` and seeds):
#: 1000 km, 11 days, or a rotor constant 1e6 times Table 1's
MAX_MAGNITUDE = 1e6
#: A non-zero |number| below this (0 itself is fine where the key allows it)
MIN_MAGNITUDE = 1e-12
#: terrain.peaks entries (the keep-out search samples 43 200 points around each peak)
MAX_PEAKS = 100
#: pairs of peaks within reach of each other's keep-out search (50 coinciding peaks: 2 500,
#: about 6 s of search)
MAX_PEAK_OVERLAPS = 2500
#: keep-out cylinders (peaks that rise above the ceiling): the initial guess's visibility
#: graph around them grows with the cube of their number (20: about 1.5 s, 40: 9 s)
MAX_KEEPOUTS = 20
#: vehicles of the formation (the sum of formation.rows)
MAX_VEHICLES = 100
#: wind.random.n_modes (each mode is a cosine at every collocation node): the wind model's
MAX_WIND_MODES = MAX_MODES
#: solver.segments, solver.order and their product (collocation nodes of the first mesh)
MAX_SEGMENTS = 2000
MAX_ORDER = 20
MAX_NODES = 20_000
#: solver.max_mesh_iterations
MAX_MESH_ITERATIONS = 50
#: mission.duration_s (one day)
MAX_DURATION_S = 86_400.0
#: verification.samples_per_second
MAX_SAMPLES_PER_SECOND = 1000.0
#: closed-loop runs of one [robust] calibration round
MAX_RUNS = 10_000
#: vehicles x dense-grid samples of the verification (the seed: 42 006)
MAX_VEHICLE_SAMPLES = 2_000_000

#: keys whose numbers are not magnitudes (random seeds) and tables passed to the solver
_NOT_MAGNITUDES = ("seed",)
_SOLVER_OPTIONS = ("solver", "options")


class LimitError(ValueError):
    """An input beyond a documented limit; the message names the key and the limit."""


def check_text(text: str, source: str) -> None:
    """Refuse text that is too large or nested too deeply before the TOML parser sees it.

    The nesting estimate counts open brackets and braces plus the dots of dotted keys on
    a line, outside strings and comments; it is an upper bound of the table depth.

    Raises
    ------
    LimitError
    """
    size = len(text.encode("utf-8", errors="surrogateescape"))
    if size > MAX_FILE_BYTES:
        raise LimitError(
            f"scenario file {source!r} is {size} bytes, above the limit of {MAX_FILE_BYTES} "
            "(docs/scenario.md, Limits); a scenario is a few kilobytes: remove what is not "
            "a scenario key"
        )
    depth, line = _max_nesting(text)
    if depth > MAX_DEPTH:
        raise LimitError(
            f"scenario file {source!r}: tables or arrays nested {depth} deep at line {line}, "
            f"above the limit of {MAX_DEPTH}; a scenario nests 3 deep (see `gpmform "
            "scenario show seed`)"
        )


def _max_nesting(text: str) -> tuple[int, int]:
    """(an upper bound of the nesting depth, the line where it is reached)."""
    depth = best = 0
    best_line = line = 1
    dots = 0
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch == "\n":
            line += 1
            dots = 0
        elif ch == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif ch in "\"'":
            quote = text[i : i + 3] if text[i : i + 3] in ('"""', "'''") else ch
            j = i + len(quote)
            while j < n:
                if text.startswith(quote, j):
                    break
                if ch == '"' and text[j] == "\\":
                    j += 1
                elif text[j] == "\n":
                    line += 1
                    if len(quote) == 1:
                        break
                j += 1
            i = j + len(quote)
            continue
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth = max(0, depth - 1)
        elif ch == "." and not (
            i > 0 and text[i - 1].isdigit() and i + 1 < n and text[i + 1].isdigit()
        ):
            dots += 1
        if depth + dots > best:
            best, best_line = depth + dots, line
        i += 1
    return best, best_line


def check_tree(d: Any) -> None:
    """Refuse parsed data deeper than :data:`MAX_DEPTH`, arrays longer than
    :data:`MAX_LIST_LENGTH`, and numbers that are not finite or beyond
    :data:`MAX_MAGNITUDE` / below :data:`MIN_MAGNITUDE` (each named by its key).

    Raises
    ------
    LimitError
    """
    stack: list[tuple[tuple[Any, ...], Any]] = [((), d)]
    while stack:
        path, node = stack.pop()
        if len(path) > MAX_DEPTH:
            raise LimitError(
                f"{_dotted(path[:3])}...: nested {len(path)} deep, above the limit of "
                f"{MAX_DEPTH}; a scenario nests 3 deep"
            )
        if isinstance(node, dict):
            stack.extend(((*path, k), v) for k, v in node.items())
        elif isinstance(node, list):
            if len(node) > MAX_LIST_LENGTH:
                raise LimitError(
                    f"{_dotted(path)} has {len(node)} entries, above the limit of "
                    f"{MAX_LIST_LENGTH} (docs/scenario.md, Limits)"
                )
            stack.extend(((*path, i), v) for i, v in enumerate(node))
        elif isinstance(node, int | float) and not isinstance(node, bool):
            if path[:2] != _SOLVER_OPTIONS and path[-1] not in _NOT_MAGNITUDES:
                _check_magnitude(path, node)


def _check_magnitude(path: tuple[Any, ...], v: float) -> None:
    key = _dotted(path)
    if isinstance(v, float) and not math.isfinite(v):
        raise LimitError(f"{key} must be a finite number (got {v!r})")
    a = abs(v)
    shown = str(v) if isinstance(v, int) and a < 10**20 else f"{v:.4g}"
    if a > MAX_MAGNITUDE:
        raise LimitError(
            f"{key} = {shown} is beyond the limit |value| <= {MAX_MAGNITUDE:g} of every "
            "scenario number; give it in the key's unit (docs/scenario.md, Limits)"
        )
    if 0 < a < MIN_MAGNITUDE:
        raise LimitError(
            f"{key} = {v:.4g} is below the smallest non-zero magnitude {MIN_MAGNITUDE:g} "
            "accepted; use 0 where the key allows it, or a larger value"
        )


def _dotted(path: tuple[Any, ...]) -> str:
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else str(p))
    return s or "scenario"

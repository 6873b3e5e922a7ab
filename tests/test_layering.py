"""The package's layering, read from its source with ``ast`` (nothing is imported).

Every import of gpmform counts: at module level, inside functions, under ``TYPE_CHECKING``,
absolute or relative. ``from package import name`` is followed through the package's
re-exports to the module that defines ``name``, and ``module.name`` on a bound gpmform
module counts as a use of that name. Each rule is one test; the last tests plant every kind
of violation in a small synthetic package and show that the checker reports it.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

SRC = Path(__file__).parents[1] / "src" / "gpmform"

# The floors, lowest first. A module may import its own floor and the floors below it, never
# a higher one. A module belongs to the longest prefix that names it; the root package
# ``gpmform`` (its __init__: the public names and the version) is matched exactly, so a new
# module without a floor fails test_every_module_has_a_floor instead of landing anywhere.
#
#   floor  name            modules                              why here
#   0      helpers         _backend, _choices, _files, _json,   leaves: atomic files, strict
#                          _limits                              JSON, the CasADi/NumPy switch,
#                                                               the names chosen among, the
#                                                               options' work bounds
#   1      engine          ocp                                  optimal control, no quadrotors
#   2      models          vehicle, wind, world, examples       physics (examples: the
#                                                               engine's worked problems)
#   3      scenario        scenario                             builds wind/world objects from
#                                                               TOML; formation is built from it
#   4      formation       formation                            the shared expressions, the
#                                                               two formulations
#   5      checking        verify, options                      the dense-grid checks; the
#                                                               solver presets per stage
#   6      plan record     planfolder                           the plan record and its
#                                                               folder, below its makers and
#                                                               its readers
#   7      planning        planning, replan                     solve, verify, make the record
#   8      faces           report, sim, export, robust,         read plans (robust plans again
#                          gpmform (root)                       from their flights); the names
#   9      command line    cli                                  everything
FLOORS: tuple[tuple[int, str, tuple[str, ...]], ...] = (
    (
        0,
        "helpers",
        (
            "gpmform._backend",
            "gpmform._choices",
            "gpmform._files",
            "gpmform._json",
            "gpmform._limits",
        ),
    ),
    (1, "engine", ("gpmform.ocp",)),
    (2, "models", ("gpmform.vehicle", "gpmform.wind", "gpmform.world", "gpmform.examples")),
    (3, "scenario", ("gpmform.scenario",)),
    (4, "formation", ("gpmform.formation",)),
    (5, "checking", ("gpmform.verify", "gpmform.options", "gpmform.energy")),
    (6, "plan record", ("gpmform.planfolder",)),
    (7, "planning", ("gpmform.planning", "gpmform.replan")),
    (8, "faces", ("gpmform.report", "gpmform.sim", "gpmform.export", "gpmform.robust", "gpmform")),
    (9, "command line", ("gpmform.cli",)),
)
ROOT = "gpmform"
MODELS = ("gpmform.vehicle", "gpmform.wind", "gpmform.world")
# outside gpmform, the models use only the numerics, the standard library and the site and
# wind readers of the optional extras (rasterio, pyproj, shapely; xarray, h5netcdf)
MODEL_THIRD_PARTY = {
    "casadi",
    "numpy",
    "scipy",
    "rasterio",
    "pyproj",
    "shapely",
    "xarray",
    "h5netcdf",
}
# what builds or runs an NLP: the report reads a plan, it never solves one
SOLVER_MODULES = (
    "gpmform.planning",
    "gpmform.replan",
    "gpmform.ocp.solvers",
    "gpmform.ocp.transcription",
    "gpmform.ocp.refine",
    "gpmform.ocp.structure",
    "gpmform.ocp.compiled",
)
SOLVER_CALLS = {"nlpsol", "qpsol", "conic", "rootfinder", "Opti"}  # CasADi's solver makers


# ----------------------------------------------------------------------------- the graph
@dataclass(frozen=True)
class Ref:
    """One reference from ``source``: an import, a ``module.name`` use, or a call.

    ``target`` is the module the reference reaches (for a name, the module defining it);
    ``name`` the name taken from it (None for a whole module); ``via`` the module the
    source named, when re-exports led elsewhere.
    """

    source: str
    target: str
    name: str | None
    path: Path
    line: int
    via: str | None = None

    def where(self) -> str:
        return f"{self.source} ({self.path.as_posix()}:{self.line})"

    def what(self) -> str:
        shown = self.via or self.target
        text = f"{shown}.{self.name}" if self.name else shown
        return text if self.via in (None, self.target) else f"{text} (defined in {self.target})"


@dataclass
class Graph:
    """The references of every module of one package directory."""

    files: dict[str, Path]
    shown_from: Path  # paths in messages are relative to it
    refs: list[Ref] = field(default_factory=list)  # to modules of the package
    external: list[Ref] = field(default_factory=list)  # to top-level names outside it
    calls: list[Ref] = field(default_factory=list)  # of SOLVER_CALLS names

    def edges(self) -> dict[str, set[str]]:
        out: dict[str, set[str]] = {m: set() for m in self.files}
        for r in self.refs:
            if r.target != r.source and r.target in self.files:
                out[r.source].add(r.target)
        return out


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _module_files(pkg_dir: Path) -> dict[str, Path]:
    files = {}
    for p in sorted(pkg_dir.rglob("*.py")):
        parts = (pkg_dir.name, *p.relative_to(pkg_dir).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        files[".".join(parts)] = p
    return files


class _Reader:
    def __init__(self, pkg_dir: Path, shown_from: Path):
        self.pkg = pkg_dir.name
        self.shown_from = shown_from
        self.files = _module_files(pkg_dir)
        self._trees: dict[str, ast.Module] = {}

    def tree(self, module: str) -> ast.Module:
        if module not in self._trees:
            self._trees[module] = ast.parse(self.files[module].read_text(encoding="utf-8"))
        return self._trees[module]

    def ours(self, module: str) -> bool:
        return module == self.pkg or module.startswith(self.pkg + ".")

    def absolute(self, module: str, node: ast.ImportFrom) -> str:
        """The absolute module of ``from ... import``, relative levels resolved."""
        if not node.level:
            return node.module or ""
        is_pkg = self.files[module].name == "__init__.py"
        parts = module.split(".") if is_pkg else module.split(".")[:-1]
        parts = parts[: len(parts) - (node.level - 1)]
        return ".".join([*parts, *([node.module] if node.module else [])])

    def defining(self, module: str, name: str, seen: frozenset[str] = frozenset()) -> str:
        """The module that defines ``name`` as seen from ``module``, through re-exports."""
        if module not in self.files or module in seen:
            return module
        for node in self.tree(module).body:
            if isinstance(node, ast.ImportFrom):
                for a in node.names:
                    if (a.asname or a.name) == name:
                        src = self.absolute(module, node)
                        if not self.ours(src):
                            return module
                        sub = f"{src}.{a.name}"
                        if sub in self.files:
                            return sub
                        return self.defining(src, a.name, seen | {module})
        return module

    def read(self, module: str, graph: Graph) -> None:
        path = self.files[module].relative_to(self.shown_from)
        bound: dict[str, str] = {}  # local name -> gpmform module
        tree = self.tree(module)

        def ref(target: str, name: str | None, line: int, via: str | None = None) -> None:
            graph.refs.append(Ref(module, target, name, path, line, via))

        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if self.ours(a.name):
                        ref(a.name, None, node.lineno)
                        bound[a.asname or self.pkg] = a.name if a.asname else self.pkg
                    else:
                        graph.external.append(
                            Ref(module, a.name.split(".")[0], None, path, node.lineno)
                        )
            elif isinstance(node, ast.ImportFrom):
                src = self.absolute(module, node)
                if not self.ours(src):
                    if node.level == 0 and src != "__future__":
                        graph.external.append(
                            Ref(module, src.split(".")[0], None, path, node.lineno)
                        )
                    continue
                for a in node.names:
                    sub = f"{src}.{a.name}"
                    if a.name == "*":
                        ref(src, None, node.lineno)
                    elif sub in self.files:
                        ref(sub, None, node.lineno)
                        bound[a.asname or a.name] = sub
                    else:
                        ref(self.defining(src, a.name), a.name, node.lineno, via=src)
            elif isinstance(node, ast.Call):
                f = node.func
                called = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
                if called in SOLVER_CALLS:
                    graph.calls.append(Ref(module, "casadi", called, path, node.lineno))
        # module.name uses on bound gpmform modules (after all bindings are known)
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute):
                chain: list[str] = []
                base: ast.expr = node
                while isinstance(base, ast.Attribute):
                    chain.insert(0, base.attr)
                    base = base.value
                if not isinstance(base, ast.Name) or base.id not in bound:
                    continue
                cur = bound[base.id]
                for attr in chain:
                    if f"{cur}.{attr}" in self.files:
                        cur = f"{cur}.{attr}"
                        continue
                    ref(self.defining(cur, attr), attr, node.lineno, via=cur)
                    break


def read_graph(pkg_dir: Path, shown_from: Path | None = None) -> Graph:
    """Every reference to the package at ``pkg_dir`` from its own modules, their imports of
    other packages and their solver calls; paths shown relative to ``shown_from``
    (default: the package's parent directory)."""
    reader = _Reader(pkg_dir, shown_from or pkg_dir.parent)
    graph = Graph(reader.files, reader.shown_from)
    for module in reader.files:
        reader.read(module, graph)
    graph.refs = sorted(set(graph.refs), key=lambda r: (r.source, r.line, r.target, r.name or ""))
    return graph


# ----------------------------------------------------------------------------- the rules
def floor_of(module: str) -> tuple[int, str] | None:
    """(floor, name) of ``module``; None when the table has no place for it."""
    if module == ROOT:
        return next((f, n) for f, n, members in FLOORS if ROOT in members)
    best: tuple[int, int, str] | None = None
    for f, n, members in FLOORS:
        for p in members:
            if p != ROOT and (module == p or module.startswith(p + ".")):
                if best is None or len(p) > best[0]:
                    best = (len(p), f, n)
    return None if best is None else (best[1], best[2])


def _in(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def check_floors_known(g: Graph) -> list[str]:
    return [
        f"{m} ({p.relative_to(g.shown_from).as_posix()}): rule 'every module has a floor': "
        "add it to FLOORS"
        for m, p in g.files.items()
        if floor_of(m) is None
    ]


def check_ocp_self_contained(g: Graph) -> list[str]:
    return [
        f"{r.where()} imports {r.what()}: rule 'gpmform.ocp imports nothing else of gpmform'"
        for r in g.refs
        if _in(r.source, ("gpmform.ocp",)) and not _in(r.target, ("gpmform.ocp",))
    ]


def check_models_floor(g: Graph) -> list[str]:
    out = []
    for r in g.refs:
        if _in(r.source, MODELS) and (floor_of(r.target) or (99, ""))[0] > floor_of(r.source)[0]:
            out.append(
                f"{r.where()} imports {r.what()}: rule 'vehicle, wind and world import "
                "nothing above the models floor'"
            )
    return out


def check_models_external(g: Graph) -> list[str]:
    allowed = MODEL_THIRD_PARTY | set(sys.stdlib_module_names)
    return [
        f"{r.where()} imports {r.target}: rule 'the models use only casadi, numpy, scipy, "
        "the site and wind readers and the standard library'"
        for r in g.external
        if _in(r.source, MODELS) and r.target not in allowed
    ]


def check_report_solver_free(g: Graph) -> list[str]:
    out = [
        f"{r.where()} imports {r.what()}: rule 'report never reaches a solver' (no planning, "
        "replan, gpmform.ocp package or NLP machinery)"
        for r in g.refs
        if _in(r.source, ("gpmform.report",))
        and (_in(r.target, SOLVER_MODULES) or r.target == "gpmform.ocp")
    ]
    out += [
        f"{c.where()} calls {c.name}: rule 'report never reaches a solver'"
        for c in g.calls
        if _in(c.source, ("gpmform.report",))
    ]
    return out


def check_sim_not_above(g: Graph) -> list[str]:
    return [
        f"{r.where()} imports {r.what()}: rule 'sim imports neither report nor cli'"
        for r in g.refs
        if _in(r.source, ("gpmform.sim",)) and _in(r.target, ("gpmform.report", "gpmform.cli"))
    ]


def check_private_names(g: Graph) -> list[str]:
    return [
        f"{r.where()} uses {r.what()}: rule 'no module uses another module's private name'"
        for r in g.refs
        if r.name and _is_private(r.name) and r.source not in (r.target, r.via)
    ]


def check_no_upward_import(g: Graph) -> list[str]:
    out = []
    for r in g.refs:
        lo, hi = floor_of(r.source), floor_of(r.target)
        if lo and hi and hi[0] > lo[0]:
            out.append(
                f"{r.where()} imports {r.what()}: rule 'no import reaches a higher floor' "
                f"(floor {lo[0]} {lo[1]!r} reaches up to floor {hi[0]} {hi[1]!r})"
            )
    return out


def find_cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per back edge of a depth-first search, each as [m0, m1, ..., m0]."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []
    cycles: list[list[str]] = []
    seen: set[frozenset[str]] = set()

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(edges.get(m, ())):
            if state.get(n) == 1:
                cyc = [*stack[stack.index(n) :], n]
                if frozenset(cyc) not in seen:
                    seen.add(frozenset(cyc))
                    cycles.append(cyc)
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m)
    return cycles


def check_no_cycle(g: Graph) -> list[str]:
    out = []
    for cyc in find_cycles(g.edges()):
        steps = []
        for a, b in zip(cyc, cyc[1:], strict=False):
            r = next(r for r in g.refs if r.source == a and r.target == b)
            steps.append(f"{a} -> {b} ({r.path.as_posix()}:{r.line})")
        out.append("import cycle: " + ", ".join(steps) + ": rule 'no import cycle'")
    return out


def _assert_none(violations: list[str]) -> None:
    assert not violations, f"{len(violations)} violation(s):\n" + "\n".join(violations)


# ----------------------------------------------------------------------------- the tests
@pytest.fixture(scope="module")
def graph() -> Graph:
    return read_graph(SRC, SRC.parents[1])


def test_every_module_has_a_floor(graph):
    _assert_none(check_floors_known(graph))


def test_ocp_imports_nothing_else_of_gpmform(graph):
    _assert_none(check_ocp_self_contained(graph))


def test_models_import_nothing_above_them(graph):
    _assert_none(check_models_floor(graph))


def test_models_use_only_numerics_and_the_standard_library(graph):
    _assert_none(check_models_external(graph))


def test_report_never_reaches_a_solver(graph):
    _assert_none(check_report_solver_free(graph))


def test_sim_imports_neither_report_nor_cli(graph):
    _assert_none(check_sim_not_above(graph))


def test_no_module_uses_another_modules_private_names(graph):
    _assert_none(check_private_names(graph))


def test_no_import_reaches_a_higher_floor(graph):
    _assert_none(check_no_upward_import(graph))


def test_no_import_cycle(graph):
    _assert_none(check_no_cycle(graph))


def test_the_reader_sees_the_package(graph):
    """The reader finds the modules and the imports it must (guards against a checker that
    passes because it reads nothing)."""
    assert {"gpmform", "gpmform.ocp.transcription", "gpmform.cli", "gpmform.sim"} <= set(
        graph.files
    )
    edges = graph.edges()
    assert "gpmform.ocp.mesh" in edges["gpmform.ocp.problem"]  # relative, module level
    assert "gpmform.planfolder" in edges["gpmform.planning"]  # absolute, module level
    assert "gpmform.scenario.schema" in edges["gpmform.formation.model"]  # via scenario/__init__


# ----------------------------------------------------------- the checker, on planted faults
PLANTED = {
    "gpmform/__init__.py": (
        '__version__ = "0"\nfrom .planning import plan\nfrom .replan import Replanner\n'
    ),
    "gpmform/_files.py": "",
    "gpmform/replan.py": "class Replanner: ...\n",
    "gpmform/ocp/__init__.py": "from .solution import Solution\n",
    "gpmform/ocp/solution.py": (
        "class Solution:\n"
        "    def tr(self):\n"
        "        from .transcription import Transcription\n"  # line 3: function level
        "        return Transcription\n"
    ),
    "gpmform/ocp/transcription.py": (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n"
        "    from .solution import Solution\n"  # line 3: closes the cycle
        "from gpmform import _files\n"  # line 4: ocp reaches outside
        "class Transcription: ...\n"
    ),
    "gpmform/wind/__init__.py": "import os\nimport matplotlib\nfrom ..formation import F\n",
    "gpmform/formation/__init__.py": "F = 1\n",
    "gpmform/planning.py": (
        "from gpmform.report.figures import draw\n"  # line 1: up to the faces
        "def _helper(): ...\n"
        "def plan(): ...\n"
    ),
    "gpmform/report/__init__.py": "",
    "gpmform/report/figures.py": (
        "import casadi as ca\n"
        "from gpmform import Replanner\n"  # line 2: re-exported from replan
        "def draw():\n"
        "    return ca.nlpsol('s', 'ipopt', {})\n"  # line 4
    ),
    "gpmform/sim/__init__.py": (
        "from ..report.figures import draw\n"  # line 1
        "def fly():\n"
        "    import gpmform.planning\n"
        "    return gpmform.planning._helper\n"  # line 4: a private attribute
    ),
    "gpmform/sim/sweep.py": "from gpmform.planning import _helper\n",  # line 1
    "gpmform/mystery.py": "",
    "gpmform/cli.py": "from gpmform import __version__, plan\nfrom gpmform.sim import fly\n",
}

# each rule and the violations it must name (module, file:line), and no others
EXPECTED: dict[str, tuple[Callable[[Graph], list[str]], list[str]]] = {
    "floors": (check_floors_known, ["gpmform.mystery (gpmform/mystery.py)"]),
    "ocp": (
        check_ocp_self_contained,
        ["gpmform.ocp.transcription (gpmform/ocp/transcription.py:4)"],
    ),
    "models": (check_models_floor, ["gpmform.wind (gpmform/wind/__init__.py:3)"]),
    "models-external": (check_models_external, ["gpmform.wind (gpmform/wind/__init__.py:2)"]),
    "report": (
        check_report_solver_free,
        [
            "gpmform.report.figures (gpmform/report/figures.py:2)",
            "gpmform.report.figures (gpmform/report/figures.py:4) calls nlpsol",
        ],
    ),
    "sim": (check_sim_not_above, ["gpmform.sim (gpmform/sim/__init__.py:1)"]),
    "private": (
        check_private_names,
        ["gpmform.sim (gpmform/sim/__init__.py:4)", "gpmform.sim.sweep (gpmform/sim/sweep.py:1)"],
    ),
    "upward": (
        check_no_upward_import,
        [
            "gpmform.planning (gpmform/planning.py:1)",
            "gpmform.wind (gpmform/wind/__init__.py:3)",
        ],
    ),
    "cycle": (
        check_no_cycle,
        [
            "gpmform.ocp.solution -> gpmform.ocp.transcription (gpmform/ocp/solution.py:3), "
            "gpmform.ocp.transcription -> gpmform.ocp.solution (gpmform/ocp/transcription.py:3)"
        ],
    ),
}


@pytest.fixture(scope="module")
def planted(tmp_path_factory) -> Graph:
    root = tmp_path_factory.mktemp("planted")
    for rel, text in PLANTED.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return read_graph(root / "gpmform")


@pytest.mark.parametrize("rule", EXPECTED)
def test_the_checker_catches_planted_violations(planted, rule):
    check, expected = EXPECTED[rule]
    got = check(planted)
    assert len(got) == len(expected), "\n".join(got)
    for want in expected:
        assert any(want in msg for msg in got), f"{want!r} not in:\n" + "\n".join(got)
    assert all("rule '" in msg for msg in got)


def test_the_checker_passes_a_clean_package(tmp_path):
    """Without the planted faults every rule is quiet (so the faults above are what it saw)."""
    clean = {
        "gpmform/__init__.py": '__version__ = "0"\nfrom .planning import plan\n',
        "gpmform/ocp/__init__.py": "from .solution import Solution\n",
        "gpmform/ocp/solution.py": "class Solution: ...\n",
        "gpmform/wind/__init__.py": "import math\nimport numpy\nfrom gpmform import ocp\n",
        "gpmform/planning.py": "from gpmform.ocp import Solution\ndef plan(): ...\n",
        "gpmform/report/__init__.py": "from gpmform import __version__\n",
        "gpmform/sim/__init__.py": "from gpmform.planning import plan\n",
        "gpmform/cli.py": "from gpmform import report, sim\n",
    }
    for rel, text in clean.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    g = read_graph(tmp_path / "gpmform")
    assert len(g.refs) >= 7
    for rule, (check, _) in EXPECTED.items():
        assert check(g) == [], rule


def test_find_cycles_on_a_synthetic_graph():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e2"}, "e2": {"e"}}
    cycles = find_cycles(edges)
    assert sorted(sorted(set(c)) for c in cycles) == [["a", "b", "c"], ["e", "e2"]]
    assert all(c[0] == c[-1] for c in cycles)
    assert find_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []

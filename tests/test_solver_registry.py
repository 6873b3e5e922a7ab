"""The solver registry and the option layers: each value defined once, each preset key known.

Walks every registered solver (``gpmform.ocp.REGISTRY``) and every planning-stage preset
attached to it (``gpmform.options``), so a new solver or preset is checked without a new test.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from gpmform import ocp
from gpmform.examples import bryson_denham
from gpmform.ocp.registry import flat, merge, pruned
from gpmform.ocp.solvers import Ipopt, OptionError, check_options
from gpmform.options import PLANNERS, PRESETS, STAGES, stage_options

SRC = Path(__file__).parents[1] / "src" / "gpmform"
MISSING = object()


def _presets():
    """Each distinct preset once (a solver's stages without their own share its first)."""
    seen: dict[int, object] = {}
    for p in PRESETS.values():
        seen.setdefault(id(p), p)
    return list(seen.values())


def _id(p) -> str:
    return f"{p.solver}-{p.stage}"


def test_merge_is_deep_later_layers_win_and_none_removes():
    low = {"a": 1, "t": {"x": 1, "y": {"u": 1, "v": 2}}, "gone": 3}
    mid = {"t": {"y": {"v": 20}}, "gone": None}
    high = {"a": 10, "t": {"z": 3}}
    got = merge(low, mid, high)
    assert got == {"a": 10, "t": {"x": 1, "y": {"u": 1, "v": 20}, "z": 3}, "gone": None}
    assert pruned(got) == {"a": 10, "t": {"x": 1, "y": {"u": 1, "v": 20}, "z": 3}}
    got["t"]["y"]["u"] = 99  # a copy: no layer changed
    assert low["t"]["y"]["u"] == 1 and mid == {"t": {"y": {"v": 20}}, "gone": None}


def test_every_solver_a_plan_chooses_has_a_preset_for_every_stage():
    assert set(PLANNERS) == set(ocp.REGISTRY.choices()) and "ipopt" in PLANNERS
    for name, spec in ocp.REGISTRY.items():
        reached = [spec, *(ocp.REGISTRY[t] for t in spec.engines.values())]
        for s in reached if name in PLANNERS else []:
            assert set(s.presets) == set(STAGES), s.name


@pytest.mark.parametrize("p", _presets(), ids=_id)
def test_every_preset_key_is_one_the_solver_knows(p):
    """The solver's own check (names, types, ranges) accepts every option of every preset."""
    options = dict(p.options)
    check_options(p.solver, options, options)  # each key over the others, as the planner
    known = ocp.REGISTRY[p.solver].known_options()
    if known is not None:
        assert set(options) <= set(known), set(options) - set(known)


def test_the_check_refuses_a_key_the_solver_does_not_know():
    """What the previous test relies on: a misspelt key fails the check of each solver."""
    for name, bad in (("ipopt", "mu_inti"), ("sqp", "tol_prr"), ("sqpmethod", "tol_prr")):
        with pytest.raises(OptionError, match=bad):
            check_options(name, {bad: 1e-3})


def _without(options: dict, path: tuple[str, ...]) -> dict:
    """``options`` (nested) without the leaf at ``path``."""
    out = dict(options)
    if len(path) == 1:
        del out[path[0]]
    else:
        out[path[0]] = _without(out[path[0]], path[1:])
    return out


@pytest.mark.parametrize("p", _presets(), ids=_id)
def test_a_preset_states_each_value_once(p):
    """No option a preset states itself is one the solver would run with anyway from the
    layers under it (its base preset, the engine's restart/warm sets it stacks, the
    solver's defaults): such a value would be defined twice, and could drift apart."""
    spec = ocp.REGISTRY[p.solver]
    runs = flat(spec.plugin_options(p.options))
    for path, value in flat(p.own).items():
        without = flat(spec.plugin_options(merge(p.below, _without(dict(p.own), path))))
        same = without.get(path, MISSING) == runs.get(path, MISSING)
        assert not same, f"{_id(p)}: {'.'.join(path)} = {value!r} restates a lower layer"


@pytest.mark.parametrize("p", _presets(), ids=_id)
def test_a_preset_declares_the_engine_values_it_changes(p):
    """Two layers give a key different values only where the upper one says so: every key
    of ``own`` whose value differs from what the engine gives (the solver's defaults and
    the restart/warm sets under the preset) is a declared override, and every declared
    override is one."""
    engine = flat(p.engine)
    changed = {
        path[0] for path, value in flat(p.own).items() if path in engine and engine[path] != value
    }
    assert changed == set(p.overrides), (
        f"{_id(p)}: undeclared {sorted(changed - set(p.overrides))}, "
        f"declared but unchanged {sorted(set(p.overrides) - changed)}"
    )


def test_the_engines_option_sets_state_no_default_again():
    """A solver's restart and warm sets change its defaults (else they restate them)."""
    for spec in ocp.REGISTRY.values():
        defaults = flat(spec.plugin_options({}))
        for layer in (spec.restart, spec.warm):
            for path, value in flat(layer or {}).items():
                assert defaults.get(path, MISSING) != value, (spec.name, path)


def test_both_sqps_share_one_table_of_qp_solver_defaults():
    sqp, sqpmethod = ocp.REGISTRY["sqp"], ocp.REGISTRY["sqpmethod"]
    runs = sqp.plugin_options({"qpsol": "piqp"})["qpsol_options"]
    assert runs == sqpmethod.plugin_options({"qpsol": "piqp"})["qpsol_options"]
    assert sqpmethod.defaults["max_wall_time_s"] == sqp.defaults["max_wall_time_s"]


def test_the_engine_option_picks_the_spec_that_runs():
    assert ocp.REGISTRY.resolve("sqp", {}) is ocp.REGISTRY["sqp"]
    assert ocp.REGISTRY.resolve("sqp", {"engine": "sqpmethod"}) is ocp.REGISTRY["sqpmethod"]
    with pytest.raises(OptionError, match="engine"):
        ocp.REGISTRY.resolve("sqp", {"engine": "snopt"})
    with pytest.raises(KeyError, match="unknown solver 'snopt'"):
        ocp.REGISTRY.resolve("snopt")
    tr = ocp.Transcription(bryson_denham(nodes=4, segments=2), "sqp", {"engine": "sqpmethod"})
    assert tr.solver_spec.name == "sqpmethod" and tr.lift  # sqpmethod's own default


def test_a_new_solver_is_one_spec_and_its_registration():
    """A solver added to the registry solves through ``ocp.solve`` with nothing else
    changed: its defaults (a looser tolerance) apply and its name is in the statistics.
    Reference: Bryson-Denham's published optimum J = 4 / (9 l) = 4 for l = 1/9."""

    class LooseIpopt(Ipopt):
        name = "ipopt-loose"
        title = "IPOPT at tolerance 1e-4"
        defaults = {**Ipopt.defaults, "tol": 1e-4}

    spec = ocp.REGISTRY.register(LooseIpopt())
    try:
        sol = ocp.solve(bryson_denham(), "ipopt-loose")
        assert sol.success and sol.stats["solver"] == "ipopt-loose"
        assert sol.objective == pytest.approx(4.0, rel=1e-2)
        assert "ipopt-loose" in ocp.REGISTRY.choices()
    finally:
        ocp.REGISTRY.unregister(spec.name)
    assert "ipopt-loose" not in ocp.REGISTRY


def test_a_users_options_reach_the_solver_over_preset_and_defaults():
    """defaults < preset < scenario: the three layers as the engine runs them."""
    user = {"max_iter": 77}
    runs = ocp.REGISTRY["ipopt"].plugin_options(stage_options("refined", "ipopt", user))
    assert runs["max_iter"] == 77  # the scenario's
    assert runs["mu_init"] == ocp.RESTART_OPTIONS["mu_init"]  # the preset's (the restart's)
    assert runs["print_level"] == ocp.default_options("ipopt")["print_level"]  # the default


#: modules allowed to compare solver names: the registry, the solvers' specs, and gpmform's
#: SQP choosing how to run its QP solver (IPOPT per QP: a QP plugin, not the NLP solver)
_REGISTRY_MODULES = {"ocp/registry.py", "ocp/solvers.py", "ocp/sqp.py"}
_NAMES = set(ocp.REGISTRY)


def test_solver_names_are_compared_only_inside_the_registry():
    """No ``name == "ipopt"``, ``name in ("sqp", ...)`` outside the registry: what differs
    between solvers is an attribute of their spec."""
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if rel in _REGISTRY_MODULES:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Compare):
                continue
            for side in (node.left, *node.comparators):
                items = side.elts if isinstance(side, ast.Tuple | ast.List | ast.Set) else [side]
                if any(isinstance(i, ast.Constant) and i.value in _NAMES for i in items):
                    found.append(f"{rel}:{node.lineno}: {ast.unparse(node)}")
    assert not found, "\n".join(found)

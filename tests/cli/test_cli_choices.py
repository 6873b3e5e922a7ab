"""The command line offers exactly the names the registries implement, and its help loads
neither NumPy nor CasADi.

The offered names are read from the command line's own refusal of a value that is none of
them (what a user sees); the implemented ones from each registry.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib

import pytest

from gpmform.cli import EXIT_BAD_INPUT, main


def _offered(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[str, ...]:
    """The choices the command line lists when refusing "?" for the last option of ``args``."""
    assert main([*args, "?"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    found = re.search(r"invalid choice: '\?' \(choose from ([^)]*)\)", err)
    assert found, err
    return tuple(n.strip().strip("'\"") for n in found.group(1).split(","))


def _solvers() -> tuple[str, ...]:
    from gpmform.ocp import REGISTRY

    return REGISTRY.choices()


def _formulations() -> tuple[str, ...]:
    from gpmform.scenario import ScenarioError, SolverSettings
    from gpmform.scenario.schema import FORMULATIONS

    # the schema takes each and refuses a name that is none of them
    for f in FORMULATIONS:
        assert SolverSettings.parse({"formulation": f}).formulation == f
    with pytest.raises(ScenarioError, match="solver.formulation"):
        SolverSettings.parse({"formulation": "?"})
    return FORMULATIONS


def _builtin_scenarios() -> tuple[str, ...]:
    from gpmform.scenario import BUILTIN_SCENARIOS, seed_toml_text

    for name in BUILTIN_SCENARIOS:  # each one's TOML is shipped
        assert tomllib.loads(seed_toml_text(name))["name"] == name
    with pytest.raises(ValueError, match="built-in scenario"):
        seed_toml_text("?")
    return BUILTIN_SCENARIOS


def _export_formats() -> tuple[str, ...]:
    from gpmform.export import FORMATS, default_out

    for fmt in FORMATS:  # each has its default place
        assert default_out("plan", fmt).parent.name == "export"
    return FORMATS


def _frames() -> tuple[str, ...]:
    from gpmform.export.setpoints import FRAMES

    return FRAMES


def _origins() -> tuple[str, ...]:
    from gpmform.export.setpoints import ORIGINS

    return ORIGINS


def _firmwares() -> tuple[str, ...]:
    from gpmform.export.qgc import FIRMWARES

    return tuple(FIRMWARES)


def _simulators() -> tuple[str, ...]:
    from gpmform.sim import MonteCarloSettings
    from gpmform.sim.montecarlo import SIMULATORS

    for s in SIMULATORS:
        assert MonteCarloSettings(simulator=s).simulator == s
    with pytest.raises(ValueError, match="simulator"):
        MonteCarloSettings(simulator="?")
    return SIMULATORS


@pytest.mark.parametrize(
    ("args", "implemented"),
    [
        (["plan", "--solver"], _solvers),
        (["plan", "--formulation"], _formulations),
        (["scenario", "show"], _builtin_scenarios),
        (["export", "DIR", "--format"], _export_formats),
        (["export", "DIR", "--format", "csv", "--frame"], _frames),
        (["export", "DIR", "--format", "csv", "--local-origin"], _origins),
        (["export", "DIR", "--format", "qgc", "--firmware"], _firmwares),
        (["simulate", "DIR", "--simulator"], _simulators),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else "",
)
def test_the_command_line_offers_what_the_registry_implements(args, implemented, capsys):
    assert _offered(args, capsys) == tuple(implemented())


def test_help_loads_neither_numpy_nor_casadi():
    """``gpmform --help`` and the help of the commands whose choices are names (all but
    ``plan``, whose solvers are the engine's registry) import no numerical library."""
    code = (
        "import sys\n"
        "from gpmform.cli import main\n"
        "for cmd in ([], ['export'], ['scenario', 'show'], ['simulate'], ['sweep']):\n"
        "    assert main([*cmd, '--help']) == 0\n"
        "print(sorted(m for m in ('numpy', 'casadi', 'scipy') if m in sys.modules))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout

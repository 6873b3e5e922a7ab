"""The names a user chooses among (formulations, built-in scenarios, export formats and
their options, simulators), in one import-free place: the registry behind each name reads
it here, and so does the command line, whose --help then loads neither NumPy nor CasADi.

A new one is named here and implemented where its comment says; tests/cli/test_cli_choices.py
checks that the command line offers exactly what the registries implement. (The solvers'
names are the engine's: :data:`gpmform.ocp.REGISTRY`, which imports nothing of the rest.)
"""

from __future__ import annotations

__all__ = [
    "BUILTIN_SCENARIOS",
    "EXPORT_FORMATS",
    "EXPORT_FRAMES",
    "EXPORT_ORIGINS",
    "FORMULATIONS",
    "QGC_FIRMWARES",
    "SIMULATORS",
]

#: ``solver.formulation``: each an ``ocp.Problem`` of :mod:`gpmform.formation`
FORMULATIONS = ("transformed", "joint")
#: the scenarios shipped with gpmform, loaded by :func:`gpmform.scenario.load_scenario`:
#: the seed, the seed with its formation translating (``formation.frame = "world"``), the
#: seed from the ground to the ground (take-off and landing phases), a real site over SRTM
#: elevation data (``front-range.toml``, its data in ``data/``) and a gridded flow over a
#: ridge (``ridge.toml``)
BUILTIN_SCENARIOS = ("seed", "seed-world", "seed-ground", "front-range", "ridge")
#: ``gpmform export --format``: each written by :func:`gpmform.export.export`
EXPORT_FORMATS = ("csv", "parquet", "crazyswarm", "rosbag2", "qgc", "px4")
#: axes of the csv and parquet setpoints (:mod:`gpmform.export.setpoints`)
EXPORT_FRAMES = ("enu", "ned")
#: origin of the csv and parquet positions: the plan's, or each vehicle's home
EXPORT_ORIGINS = ("plan", "start")
#: autopilots of the qgc missions (:data:`gpmform.export.qgc.FIRMWARES`)
QGC_FIRMWARES = ("px4", "ardupilot")
#: closed-loop simulators of ``gpmform simulate`` (:mod:`gpmform.sim.montecarlo`)
SIMULATORS = ("builtin", "rotorpy")

"""The ``gpmform`` command line.

Exit codes: 0 the plan is verified (or the command succeeded); 1 solved but not verified,
or the solver failed, or an unexpected error (one line; ``-v`` shows the traceback); 2 bad
input (scenario, arguments, files); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NoReturn, TypeAlias

from gpmform._choices import (
    BUILTIN_SCENARIOS,
    EXPORT_FORMATS,
    EXPORT_FRAMES,
    EXPORT_ORIGINS,
    FORMULATIONS,
    QGC_FIRMWARES,
    SIMULATORS,
)
from gpmform._limits import (
    DPI_RANGE,
    FPS_RANGE,
    MAX_FRAMES,
    MAX_PIXELS,
    MAX_TURBULENCE_W20_MPS,
    MAX_WAYPOINTS,
    SPACING_RANGE_M,
)

EXIT_OK, EXIT_UNVERIFIED, EXIT_BAD_INPUT = 0, 1, 2

_EXIT_CODES = """\
exit codes: 0 verified plan / success, 1 solved but unverified or solver failure,
            2 bad input (the message names the key and the fix), 130 interrupted
"""
_EPILOG = (
    """\
examples:
  gpmform plan                          solve the built-in seed scenario into ./gpmform-out
  gpmform plan my.toml --out runs/a --formulation joint --solver sqp
  gpmform scenario show seed > my.toml  start your own scenario from the seed's
  gpmform scenario check my.toml        validate a scenario without solving
  gpmform simulate gpmform-out --runs 100 --seed 1   fly the plan in 100 perturbed winds
  gpmform sweep seed --vary wind.gust.v_max_mps=2:8:7 --out sweep/gust
  gpmform report runs/a                 (re)write runs/a/report.html from a plan folder
  gpmform export runs/a --format crazyswarm   piecewise polynomials per vehicle
  gpmform animate runs/a --out flight.gif

"""
    + _EXIT_CODES
)


def _epilog(*examples: str) -> str:
    lines = "\n".join(f"  {e}" for e in examples)
    return f"example{'s' if len(examples) > 1 else ''}:\n{lines}\n\n{_EXIT_CODES}"


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line and exit 2, like every other
    bad input (its subparsers are of this class too)."""

    def error(self, message: str) -> NoReturn:
        text = " ".join(str(message).split())
        print(f"{self.prog}: error: {text}; see {self.prog} --help", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


class _Choices:
    """The names of a registry, read when argparse first needs them (to check a value or
    to list them in a command's help), so that ``gpmform --help`` loads no solver code.
    For the solvers only: the engine's registry (:data:`gpmform.ocp.REGISTRY`) loads
    CasADi, and the engine imports nothing of gpmform, so its names cannot sit in
    :mod:`gpmform._choices` with the others."""

    def __init__(self, module: str, name: str):
        self._where = (module, name)
        self._names: tuple[str, ...] | None = None

    def _get(self) -> tuple[str, ...]:
        if self._names is None:
            import importlib

            module, name = self._where
            self._names = tuple(getattr(importlib.import_module(module), name))
        return self._names

    def __iter__(self) -> Iterator[str]:
        return iter(self._get())

    def __contains__(self, value: object) -> bool:
        return value in self._get()

    def __len__(self) -> int:
        return len(self._get())


#: the planner's solvers: the registry's names (:data:`gpmform.options.PLANNERS`)
_SOLVERS = _Choices("gpmform.options", "PLANNERS")
_BUILT_IN = ", ".join(BUILTIN_SCENARIOS)

_Subparsers: TypeAlias = "argparse._SubParsersAction[_Parser]"


def _parser() -> argparse.ArgumentParser:
    """The command line: one parser per command, each added by its own function."""
    ap = _Parser(
        prog="gpmform",
        description="Energy-optimal leader-follower quadrotor formation planning with the "
        "Gauss pseudospectral method.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from gpmform import __version__

    ap.add_argument("--version", action="version", version=f"gpmform {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    for add in (
        _plan_parser,
        _report_parser,
        _animate_parser,
        _scenario_parser,
        _simulate_parser,
        _export_parser,
        _sweep_parser,
    ):
        add(sub)
    return ap


def _plan_parser(sub: _Subparsers) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a formation flight and verify it",
        description="Solve a scenario, verify the plan on a dense time grid and write "
        "summary.json, plan.npz (every array, what report, simulate and export read), "
        "trajectory.csv, scenario.toml, the PNG figures and report.html into --out.",
        epilog=_epilog(
            "gpmform plan seed --out out/seed --formulation transformed --solver ipopt",
            "gpmform plan my.toml --out runs/mine --no-figures --quiet",
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "scenario",
        nargs="?",
        default="seed",
        help=f"a scenario TOML file, or a built-in one: {_BUILT_IN} (default: %(default)s)",
    )
    p.add_argument("--out", default="gpmform-out", help="output directory (default: %(default)s)")
    p.add_argument(
        "--formulation", choices=FORMULATIONS, help="override solver.formulation of the scenario"
    )
    p.add_argument(
        "--solver", choices=_SOLVERS, metavar="NAME", help="override solver.name: %(choices)s"
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--no-report", action="store_true", help="skip report.html (see `gpmform report`)"
    )
    p.add_argument(
        "--robust",
        action="store_true",
        help="back the bounds and clearances the closed loop breaks off until the scenario's "
        "[robust] target share of Monte Carlo runs keeps every constraint (defaults: 95 %% of "
        "100 runs; docs/scenario.md); a scenario with a [robust] table plans so anyway",
    )
    _verbosity(p)
    p.set_defaults(run=_cmd_plan)


def _report_parser(sub: _Subparsers) -> None:
    r = sub.add_parser(
        "report",
        help="write the interactive report.html of a plan folder",
        description="Read a folder written by `gpmform plan` (its plan.npz, summary.json "
        "and scenario.toml) and write one self-contained HTML page (opens offline): a 3D view "
        "with a time slider, the wind, the leader's controls and attitude, the formation "
        "errors, the verification table, and Monte Carlo envelopes if montecarlo.json is "
        "there. See docs/report.md.",
        epilog=_epilog("gpmform report gpmform-out", "gpmform report runs/a --out /tmp/a.html"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("dir", help="a plan folder (the --out of `gpmform plan`)")
    r.add_argument("--out", help="the HTML file (default: DIR/report.html)")
    _verbosity(r)
    r.set_defaults(run=_cmd_report)


def _animate_parser(sub: _Subparsers) -> None:
    a = sub.add_parser(
        "animate",
        help="render the flight as a GIF or MP4",
        description="Render a plan folder as an animation: the top view with the formation, "
        "its tail and the wind arrow, next to altitude and wind speed over time. GIF needs "
        "nothing else; MP4 needs the ffmpeg program.",
        epilog=_epilog(
            "gpmform animate gpmform-out --out flight.gif",
            "gpmform animate runs/a --out flight.mp4 --fps 24 --duration 20",
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    a.add_argument("dir", help="a plan folder (the --out of `gpmform plan`)")
    a.add_argument("--out", default="flight.gif", help="a .gif or .mp4 file (default: %(default)s)")
    a.add_argument(
        "--fps",
        type=float,
        default=12.0,
        help=f"frames per second, in [{FPS_RANGE[0]:g}, {FPS_RANGE[1]:g}] (default: %(default)s)",
    )
    a.add_argument(
        "--duration",
        type=float,
        default=10.0,
        help="length of the video in seconds, whatever the flight time; --fps x --duration "
        f"is at most {MAX_FRAMES} frames (default: %(default)s)",
    )
    a.add_argument(
        "--dpi",
        type=int,
        default=80,
        help=f"resolution, in [{DPI_RANGE[0]}, {DPI_RANGE[1]}] dots per inch of the 11 x 5.5 "
        f"inch frame; all frames together at most {MAX_PIXELS:.3g} pixels (default: "
        "%(default)s)",
    )
    _verbosity(a)
    a.set_defaults(run=_cmd_animate)


def _scenario_parser(sub: _Subparsers) -> None:
    s = sub.add_parser(
        "scenario",
        help="show or check scenarios",
        description="Print the built-in scenario or validate a file.",
        epilog=_epilog("gpmform scenario show seed > my.toml", "gpmform scenario check my.toml"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    s.set_defaults(usage=s)  # without an action: its help
    ssub = s.add_subparsers(dest="scenario_command", metavar="ACTION")
    show = ssub.add_parser(
        "show",
        help="print a built-in scenario as TOML",
        epilog=_epilog("gpmform scenario show seed > my.toml"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    show.add_argument(
        "name",
        nargs="?",
        default="seed",
        choices=BUILTIN_SCENARIOS,
        metavar="NAME",
        help="a built-in scenario: %(choices)s (default: %(default)s)",
    )
    _verbosity(show)
    show.set_defaults(run=_cmd_scenario_show)
    chk = ssub.add_parser(
        "check",
        help="validate a scenario file without solving",
        epilog=_epilog("gpmform scenario check my.toml"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    chk.add_argument("file")
    _verbosity(chk)
    chk.set_defaults(run=_cmd_scenario_check)


def _simulate_parser(sub: _Subparsers) -> None:
    sim = sub.add_parser(
        "simulate",
        help="fly a plan closed loop in perturbed winds (Monte Carlo on Dask)",
        description="Fly the plan in DIR (written by `gpmform plan`) through N wind "
        "realisations with a tracking controller; write DIR/montecarlo.json and figures. "
        "Run i uses seed S + i; the same seeds give the same results.",
        epilog="example: gpmform simulate out/seed --runs 100 --seed 1 --turbulence 7.7",
    )
    sim.add_argument("dir", help="a plan directory written by `gpmform plan --out DIR`")
    _flight_options(sim, default_runs=20)
    sim.add_argument(
        "--simulator",
        choices=SIMULATORS,
        default="builtin",
        help="builtin: gpmform's own model and controller; rotorpy: RotorPy's Multirotor "
        "with its SE3Control, beside the builtin (needs gpmform[rotorpy]) (default: "
        "%(default)s)",
    )
    sim.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    _verbosity(sim)
    sim.set_defaults(run=_cmd_simulate)


def _export_parser(sub: _Subparsers) -> None:
    ex = sub.add_parser(
        "export",
        help="export a plan for flight stacks and simulators",
        description="Write the plan in DIR in a format that other tools read: csv or parquet "
        "setpoints, Crazyswarm polynomials, a rosbag2 (MCAP) bag, QGroundControl missions or "
        "PX4 offboard setpoints with a MAVSDK script that streams them. "
        "Frames: ENU as the plan; NED for --frame ned and the qgc headings. See docs/export.md.",
        epilog=_epilog(
            "gpmform export gpmform-out --format csv --rate 50 --frame ned",
            "gpmform export gpmform-out --format crazyswarm --out cf/",
            "gpmform export gpmform-out --format qgc --origin 47.397742,8.545594,488",
            "gpmform export gpmform-out --format px4 --out px4/ && python3 px4/stream.py",
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ex.add_argument("dir", help="a plan folder (the --out of `gpmform plan`)")
    ex.add_argument(
        "--format", required=True, choices=EXPORT_FORMATS, metavar="NAME", help="%(choices)s"
    )
    ex.add_argument("--out", help="file or folder to write (default: DIR/export/...)")
    ex.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="sample rate of csv, parquet and rosbag2 (default: the plan's) and px4 (default: 50)",
    )
    ex.add_argument(
        "--origin",
        metavar="LAT,LON,ALT",
        help="geodetic position of the plan's origin (qgc; degrees, metres AMSL; default: "
        "the scenario's [site] origin)",
    )
    ex.add_argument(
        "--frame",
        choices=EXPORT_FRAMES,
        default="enu",
        help="axes of csv and parquet (default: %(default)s)",
    )
    ex.add_argument(
        "--firmware",
        choices=QGC_FIRMWARES,
        default="px4",
        help="autopilot of the qgc missions (default: %(default)s)",
    )
    ex.add_argument(
        "--local-origin",
        choices=EXPORT_ORIGINS,
        default="plan",
        help="origin of csv and parquet positions: the plan's, or each vehicle's home, the "
        "ground under its start, as PX4's local frame has it when armed there (default: "
        "%(default)s)",
    )
    ex.add_argument(
        "--spacing",
        type=float,
        default=20.0,
        metavar="M",
        help=f"qgc waypoint spacing along the path, in [{SPACING_RANGE_M[0]:g}, "
        f"{SPACING_RANGE_M[1]:g}] m and at most {MAX_WAYPOINTS} waypoints per path "
        "(default: %(default)s m)",
    )
    ex.add_argument(
        "--tolerance",
        type=float,
        default=0.005,
        metavar="M",
        help="crazyswarm fit tolerance, in the exported frame (default: %(default)s m)",
    )
    ex.add_argument(
        "--arena",
        metavar="X,Y,Z",
        help="crazyswarm: scale the plan into a room of this size [m] (positions by s, time "
        "by sqrt(s)); refused when the scaled flight breaks a Crazyflie's limits",
    )
    _verbosity(ex)
    ex.set_defaults(run=_cmd_export)


def _sweep_parser(sub: _Subparsers) -> None:
    sw = sub.add_parser(
        "sweep",
        help="plan (and fly) a scenario for each value of a field, on Dask",
        description="Plan one variant of SCENARIO per value of each --vary (the product of "
        "several); with --runs, fly each plan in that many winds. Writes OUT/sweep.json "
        "and OUT/variant-NNN/.",
        epilog="example: gpmform sweep seed --vary wind.gust.v_max_mps=2:8:7 --out sweep/gust",
    )
    sw.add_argument("scenario", help=f"a scenario TOML file, or a built-in one: {_BUILT_IN}")
    sw.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="KEY=START:STOP:COUNT",
        help="a dotted scenario key and its values (START:STOP:COUNT or V1,V2,...); repeatable",
    )
    sw.add_argument(
        "--out", default="gpmform-sweep", help="output directory (default: %(default)s)"
    )
    _flight_options(sw, default_runs=0)
    _verbosity(sw)
    sw.set_defaults(run=_cmd_sweep)


def _flight_options(p: argparse.ArgumentParser, default_runs: int) -> None:
    p.add_argument(
        "--runs", type=int, default=default_runs, help="wind realisations (default: %(default)s)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of run 0 (default: %(default)s)")
    p.add_argument(
        "--turbulence",
        type=float,
        default=0.0,
        metavar="W20",
        help="add Dryden turbulence with this W20 [m/s], in [0, "
        f"{MAX_TURBULENCE_W20_MPS:g}] (light 7.7, severe 23.1; default 0: none)",
    )
    p.add_argument(
        "--field-error",
        type=float,
        default=0.5,
        metavar="SIGMA",
        help="standard deviation [m/s] of the spatially correlated error added to a gridded "
        "wind field (wind.field) in each run (default: %(default)s; 0: none)",
    )
    p.add_argument(
        "--field-length",
        type=float,
        default=100.0,
        metavar="L",
        help="correlation length [m] of that error (default: %(default)s)",
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="a running Dask scheduler (default: local cluster)"
    )
    p.add_argument("--workers", type=int, help="local cluster workers (default: min(2, CPU count))")


def _verbosity(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    g.add_argument("-v", "--verbose", action="store_true", help="print solver details")


def _error(msg: str) -> None:
    print(f"gpmform: error: {msg}", file=sys.stderr)


EXIT_INTERRUPTED = 130


def main(argv: list[str] | None = None) -> int:
    """Run one command. Ctrl-C at any moment ends with one line and exit 130; an
    unexpected error with one line and exit 1 (``-v`` prints its traceback)."""
    verbose = "-v" in (sys.argv[1:] if argv is None else argv) or "--verbose" in (
        sys.argv[1:] if argv is None else argv
    )
    try:
        return _run_noting_warnings(argv)
    except KeyboardInterrupt:
        _error("interrupted")
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - the last resort: one line, not a traceback
        if _interrupted(exc):  # e.g. an ImportError raised while Ctrl-C stopped an import
            _error("interrupted")
            return EXIT_INTERRUPTED
        if verbose:
            import traceback

            traceback.print_exc()
        first = str(exc).splitlines()[0][:300] if str(exc) else ""
        _error(
            f"unexpected {type(exc).__name__}{': ' + first if first else ''}; this is a bug "
            "in gpmform: run again with -v for the traceback and report it"
        )
        return EXIT_UNVERIFIED


def _interrupted(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt is among the causes of ``exc``."""
    seen = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def _run_noting_warnings(argv: list[str] | None) -> int:
    """:func:`_run` with gpmform's warnings (e.g. the reading of inconsistent rotor data)
    printed once each as one ``gpmform: note:`` line after the command, unless it refused
    its input (then the error line is the whole answer)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = _run(argv)
    if code != EXIT_BAD_INPUT:
        given = sys.argv[1:] if argv is None else argv
        quiet = "-q" in given or "--quiet" in given
        seen: set[str] = set()
        for w in caught:
            text = " ".join(str(w.message).split())
            if text not in seen and not quiet:
                seen.add(text)
                print(f"gpmform: note: {text}", file=sys.stderr)
    return code


def _run(argv: list[str] | None) -> int:
    ap = _parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad arguments, 0 on --help
        return int(exc.code or 0)
    run: Callable[[argparse.Namespace], int] | None = getattr(args, "run", None)
    if run is None:  # no command, or a command without its action: that parser's help
        getattr(args, "usage", ap).print_help()
        return EXIT_BAD_INPUT
    return run(args)


def _cmd_scenario_show(args: argparse.Namespace) -> int:
    from gpmform.scenario import seed_toml_text

    sys.stdout.write(seed_toml_text(args.name))
    return EXIT_OK


def _cmd_scenario_check(args: argparse.Namespace) -> int:
    from gpmform.formation import build_model
    from gpmform.planning import PlanningError, precheck
    from gpmform.scenario import ScenarioError, load_scenario

    try:
        scn = load_scenario(args.file)
        precheck(build_model(scn))  # what `plan` rejects before solving, rejected here too
    except (ScenarioError, PlanningError) as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    if not args.quiet:
        print(
            f"{args.file}: valid scenario {scn.name!r}: {len(scn.keepouts)} keep-out "
            f"cylinders, {scn.mission.duration_s:g} s, formulation "
            f"{scn.solver.formulation}, solver {scn.solver.name}"
        )
    return EXIT_OK


def _cmd_plan(args: argparse.Namespace) -> int:
    from gpmform.ocp import ProblemError, SolverError
    from gpmform.planfolder import PlanFolderError, writing
    from gpmform.planning import PlanningError, plan
    from gpmform.report import plan_outputs
    from gpmform.scenario import ScenarioError, load_scenario

    progress = _Progress(quiet=args.quiet, verbose=args.verbose)
    out = Path(args.out)
    try:
        with writing(out):  # held from before the solve: a second writer stops at once
            scn = load_scenario(args.scenario)
            progress(
                f"scenario {scn.name!r} ({args.scenario}): {len(scn.keepouts)} keep-out "
                f"cylinders, {scn.mission.duration_s:g} s"
            )
            with progress.listening():
                if args.robust or scn.robust is not None:
                    from gpmform.robust import robust_plan

                    given = {"formulation": args.formulation, "name": args.solver}
                    if any(given.values()):
                        scn = scn.with_solver(**{k: v for k, v in given.items() if v})
                    result, _ = robust_plan(scn, progress=progress)
                else:
                    result = plan(
                        scn, formulation=args.formulation, solver=args.solver, progress=progress
                    )
            progress(f"writing {out}/")
            if (out / "montecarlo.json").is_file() and not args.quiet:
                # the folder is replaced whole: the earlier plan's closed-loop study goes too
                print(
                    f"gpmform: note: {out}/montecarlo.json belonged to the plan this one "
                    f"replaces and goes with it; run `gpmform simulate {out}` again",
                    file=sys.stderr,
                )
            result.write(
                out,
                outputs=plan_outputs(
                    figures=not args.no_figures, report=not args.no_report, progress=progress
                ),
            )
    except (ScenarioError, PlanningError, ProblemError, PlanFolderError) as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    except SolverError as exc:
        _error(f"{exc}; try --solver ipopt or a finer mesh (solver.segments)")
        return EXIT_UNVERIFIED
    except OSError as exc:
        _error(f"cannot write to {str(out)!r}: {exc.strerror or exc}; choose another --out")
        return EXIT_BAD_INPUT
    s = result.summary
    if not args.quiet:
        print(
            f"{s['status']}: {s['formulation']}/{s['solver']}, J = {s['objective']:.6g}, "
            f"electrical {s['energy']['electrical_Wh']:.2f} Wh (shaft "
            f"{s['energy']['shaft_Wh']:.2f} Wh), {s['duration_s']:.1f} s, {s['nodes']} nodes, "
            f"{s['iterations']} iterations, solve {s['solve_time_s']:.2f} s -> {out}/"
        )
        if s.get("failure"):
            print(f"  solver {s['solver_status']}: {s['failure']}")
        if s.get("stop_note"):
            print(f"  {s['stop_note']}")
        if s.get("guess_note"):
            print(f"  {s['guess_note']}")
        if s.get("robust"):
            rb = s["robust"]
            lo, hi = rb["share_interval_95"]
            backoffs = ", ".join(f"{k} {v:.3g}" for k, v in rb["backoff"].items()) or "none"
            print(
                f"  robust: {rb['status']} after {rb['iterations']} re-plan(s): "
                f"{rb['share_kept']:.0%} of {rb['runs']} runs keep every constraint (95 % "
                f"interval {lo:.0%}-{hi:.0%}); back-offs {backoffs}; margin cost "
                f"{rb['energy_cost_Wh']:+.2f} Wh electrical"
            )
        for c in result.checks:
            mark = "ok  " if c.passed else "FAIL"
            print(f"  [{mark}] {c.name}: {c.value:.4g} {c.sense} {c.limit:g} {c.unit}")
        if not args.no_report:
            print(f"open {out / 'report.html'} in a browser to look at the plan")
    return EXIT_OK if s["status"] == "verified" else EXIT_UNVERIFIED


#: seconds without a progress line after which `plan` says it is still solving
HEARTBEAT_S = 10.0
#: progress lines shown only with -v: the verification's checks, the SQP's iterations
_DETAIL = ("check ", "sqp")


class _Progress(logging.Handler):
    """The progress lines of `gpmform plan` on stderr, timed from the start: the
    planner's (as its ``progress`` callback) and, while :meth:`listening`, the engine's
    log records (``gpmform.ocp``: the SQP's iterations). Detail lines (:data:`_DETAIL`)
    are printed only with -v; and while listening, a line every ``interval`` seconds
    without another one says the solve goes on (with the latest detail). Why: a long
    solve printed nothing for minutes and looked like a hang."""

    def __init__(self, quiet: bool, verbose: bool, interval: float = HEARTBEAT_S):
        super().__init__(logging.INFO)
        self.quiet, self.verbose, self.interval = quiet, verbose, interval
        self.t0 = time.perf_counter()
        self._printed = self.t0  # when the last line was printed
        self._hidden = ""  # the latest detail line not printed
        self._guard = threading.Lock()

    def __call__(self, msg: str) -> None:
        if self.quiet:
            return
        with self._guard:
            if self.verbose or not msg.startswith(_DETAIL):
                self._print(msg)
            else:
                self._hidden = msg

    def emit(self, record: logging.LogRecord) -> None:
        self(record.getMessage())

    def _print(self, msg: str) -> None:
        print(f"[{time.perf_counter() - self.t0:7.1f} s] {msg}", file=sys.stderr, flush=True)
        self._printed, self._hidden = time.perf_counter(), ""

    def _beat(self, stop: threading.Event) -> None:
        while not stop.wait(min(1.0, self.interval / 4)):
            with self._guard:
                silent = time.perf_counter() - self._printed
                if silent >= self.interval:
                    latest = f"; latest: {self._hidden}" if self._hidden else ""
                    self._print(f"still solving, {silent:.0f} s since the last line{latest}")

    @contextlib.contextmanager
    def listening(self) -> Iterator[None]:
        """The engine's log records shown and the heartbeat running, for the block."""
        logger = logging.getLogger("gpmform.ocp")
        saved = logger.level, logger.propagate
        logger.setLevel(logging.INFO)
        logger.propagate = False  # the command's own lines, not a root handler's
        logger.addHandler(self)
        stop = threading.Event()
        beat = threading.Thread(target=self._beat, args=(stop,), daemon=True)
        if not self.quiet:
            beat.start()
        try:
            yield
        finally:
            stop.set()
            if beat.is_alive():
                beat.join()
            logger.removeHandler(self)
            logger.setLevel(saved[0])
            logger.propagate = saved[1]


def _cmd_report(args: argparse.Namespace) -> int:
    from gpmform.planfolder import PlanFolderError
    from gpmform.report.html import write_report

    try:
        path = write_report(args.dir, args.out)
    except PlanFolderError as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    except OSError as exc:
        _error(f"cannot write the report: {exc.strerror or exc}; choose another --out")
        return EXIT_BAD_INPUT
    if not args.quiet:
        print(f"wrote {path} (open it in a browser; it works offline)")
    return EXIT_OK


def _cmd_animate(args: argparse.Namespace) -> int:
    from gpmform.planfolder import PlanFolderError
    from gpmform.report.animate import AnimationError, write_animation

    def progress(j: int, n: int) -> None:
        if args.verbose or (not args.quiet and (j == n or j % max(1, n // 4) == 0)):
            print(f"frame {j}/{n}", file=sys.stderr, flush=True)

    try:
        path = write_animation(
            args.dir,
            args.out,
            fps=args.fps,
            duration_s=args.duration,
            dpi=args.dpi,
            progress=progress,
        )
    except (AnimationError, PlanFolderError) as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    except OSError as exc:
        _error(f"cannot write {args.out!r}: {exc.strerror or exc}; choose another --out")
        return EXIT_BAD_INPUT
    if not args.quiet:
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_export(args: argparse.Namespace) -> int:
    from gpmform.export import ExportError, default_out, export
    from gpmform.planfolder import PlanFolderError, read_plan

    out = Path(args.out) if args.out else default_out(args.dir, args.format)
    try:
        fp = read_plan(args.dir)
        result = export(
            fp,
            args.format,
            out,
            rate_hz=args.rate,
            origin=args.origin,
            frame=args.frame,
            local_origin=args.local_origin,
            firmware=args.firmware,
            spacing_m=args.spacing,
            tolerance_m=args.tolerance,
            arena=args.arena,
        )
    except (PlanFolderError, ExportError) as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    except OSError as exc:
        _error(f"cannot write {str(out)!r}: {exc.strerror or exc}; choose another --out")
        return EXIT_BAD_INPUT
    if not args.quiet:
        print(f"{args.format}: {len(result.files)} file(s) -> {out}")
        for note in result.notes:
            print(f"  {note}")
    return EXIT_OK


def _progress_bar(args: argparse.Namespace, what: str):
    t0 = time.perf_counter()

    def show(done: int, total: int) -> None:
        if args.quiet:
            return
        width = 30
        fill = int(width * done / total)
        el = time.perf_counter() - t0
        eta = el / done * (total - done) if done else 0.0
        end = "\n" if done == total else ""
        print(
            f"\r{what} [{'#' * fill}{'.' * (width - fill)}] {done}/{total} "
            f"{el:6.1f} s, eta {eta:5.0f} s",
            end=end,
            file=sys.stderr,
            flush=True,
        )

    return show


def _flight_settings(args: argparse.Namespace):
    from gpmform.sim import MonteCarloSettings, WindPerturbation

    if args.runs < 0 or (args.command == "simulate" and args.runs < 1):
        raise ValueError(f"--runs must be >= {1 if args.command == 'simulate' else 0}")
    if args.seed < 0:
        raise ValueError("--seed must be >= 0")
    if args.workers is not None and args.workers < 1:
        raise ValueError("--workers must be >= 1")
    if args.scheduler and args.workers:
        raise ValueError("--workers sizes the local cluster; leave it out with --scheduler")
    if not 0 <= args.turbulence <= MAX_TURBULENCE_W20_MPS:  # NaN fails too
        raise ValueError(
            f"--turbulence must be in [0, {MAX_TURBULENCE_W20_MPS:g}] m/s (got "
            f"{args.turbulence!r}); the W20 of light turbulence is 7.7, of severe 23.1"
        )
    if not 0 <= args.field_error < math.inf:
        raise ValueError(
            f"--field-error must be a finite number >= 0 m/s (got {args.field_error!r})"
        )
    if not 0 < args.field_length < math.inf:
        raise ValueError(
            f"--field-length must be a finite number > 0 m (got {args.field_length!r})"
        )
    simulator = getattr(args, "simulator", "builtin")
    if simulator == "rotorpy":
        from gpmform.sim.rotorpy_sim import RotorPyError, require_rotorpy

        try:
            require_rotorpy()
        except RotorPyError as exc:
            raise ValueError(str(exc)) from None
    return MonteCarloSettings(
        perturbation=WindPerturbation(
            turbulence_w20_mps=args.turbulence,
            field_sigma_mps=args.field_error,
            field_length_m=args.field_length,
        ),
        simulator=simulator,
    )


def _cmd_simulate(args: argparse.Namespace) -> int:
    from gpmform.planfolder import PlanFolderError, read_plan
    from gpmform.sim import monte_carlo, write_monte_carlo

    try:
        settings = _flight_settings(args)
        fp = read_plan(args.dir)
    except (PlanFolderError, ValueError) as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    if not args.quiet:
        where = args.scheduler or f"a local Dask cluster ({args.workers or 'default'} workers)"
        print(
            f"flying {fp.scenario.name!r} ({fp.n_vehicles} vehicles, {fp.t[-1]:g} s) "
            f"{args.runs} times, seeds {args.seed}..{args.seed + args.runs - 1}, on {where}",
            file=sys.stderr,
        )
    try:
        result = monte_carlo(
            fp,
            args.runs,
            args.seed,
            settings=settings,
            scheduler=args.scheduler,
            workers=args.workers,
            progress=_progress_bar(args, "runs"),
        )
    except OSError as exc:
        _error(f"cannot reach the Dask scheduler {args.scheduler!r}: {exc}")
        return EXIT_BAD_INPUT
    try:
        write_monte_carlo(result, args.dir, figures=not args.no_figures)
    except OSError as exc:
        _error(f"cannot write to {args.dir!r}: {exc.strerror or exc}")
        return EXIT_BAD_INPUT
    if not args.quiet:
        d = result["distribution"]
        print(
            f"{result['completed']}/{result['runs']} runs flown ({result['failed']} failed), "
            f"{result['timing']['runs_per_s']:.2f} runs/s -> {args.dir}/montecarlo.json"
        )
        print(
            f"  formation error within {result['formation_tolerance_m']:g} m: "
            f"{result['share_formation_error_within_tolerance']:.0%} of runs; every "
            f"constraint kept: {result['share_keeping_all_constraints']:.0%}"
        )
        _print_broken(result)
        for k in ("max_formation_error_m", "max_tracking_error_m", "min_obstacle_clearance_m",
                  "min_terrain_clearance_m", "shaft_Wh", "electrical_Wh"):  # fmt: skip
            v = d[k]
            print(f"  {k}: mean {v['mean']:.4g}, p95 {v['p95']:.4g}, max {v['max']:.4g}")
        for f in result["failures"]:
            print(f"  run {f['run']} (seed {f['seed']}) failed: {f['error']}")
        _print_per_vehicle(result.get("per_vehicle", {}))
    return EXIT_OK if result["failed"] == 0 else EXIT_UNVERIFIED


def _print_broken(result: dict) -> None:
    """Each constraint family and bound that some runs break: the share that keeps it and
    its worst excess past the limit over the runs (p95, max)."""
    shares = {**result["share_keeping"], **result.get("share_keeping_bound", {})}
    excess = result.get("worst_excess", {})
    for name, kept in shares.items():
        if name == "state_bounds" or not kept < 1.0:  # the bounds are listed one by one
            continue
        e = excess.get(name, {})
        p95, top = e.get("p95", float("nan")), e.get("max", float("nan"))
        print(f"    {name}: kept in {kept:.0%} of runs; worst excess p95 {p95:.3g}, max {top:.3g}")


def _print_per_vehicle(per: dict) -> None:
    """The per-vehicle tracking table of `simulate --simulator rotorpy` (means over runs)."""
    if not per:
        return
    sims = list(per)
    print("  tracking error per vehicle, mean over runs (max m / RMS m / saturated %):")
    print("    " + f"{'vehicle':<11}" + "".join(f"{s:>26}" for s in sims))
    for name in per[sims[0]]:
        cells = []
        for sim in sims:
            v = {k: d["mean"] for k, d in per[sim][name].items()}
            cells.append(
                f"{v['max_tracking_error_m']:8.3f} /{v['rms_tracking_error_m']:7.3f}"
                f" /{100 * v['saturated_fraction']:5.1f}"
            )
        print("    " + f"{name:<11}" + "".join(f"{c:>26}" for c in cells))


def _cmd_sweep(args: argparse.Namespace) -> int:
    from gpmform.scenario import ScenarioError, load_scenario
    from gpmform.sim import SweepError, parse_vary, sweep

    try:
        settings = _flight_settings(args)
        vary = [parse_vary(v) for v in args.vary]
        scn = load_scenario(args.scenario)
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise ValueError(f"--out {str(out)!r} exists and is not a directory")
        result = sweep(
            scn.source,
            vary,
            out,
            runs=args.runs,
            seed=args.seed,
            settings=settings,
            scheduler=args.scheduler,
            workers=args.workers,
            progress=_progress_bar(args, "variants"),
        )
    except (ScenarioError, SweepError, ValueError) as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    except OSError as exc:
        _error(f"{exc.strerror or exc}; check --out and --scheduler")
        return EXIT_BAD_INPUT
    bad = 0
    for row in result["variants"]:
        if row["status"] == "error":
            bad += 1
        if not args.quiet:
            extra = (
                f", {row['montecarlo']['share_formation_error_within_tolerance']:.0%} runs "
                "within tolerance"
                if "montecarlo" in row
                else ""
            )
            desc = row.get("error") or (
                f"{row['duration_s']:.1f} s, J = {row['objective']:.6g}, electrical "
                f"{row['electrical_Wh']:.3f} Wh{extra}"
            )
            print(f"  {row['dir']} {row['overrides']}: {row['status']}: {desc}")
    if not args.quiet:
        print(f"{len(result['variants'])} variants -> {args.out}/sweep.json")
    return EXIT_OK if bad == 0 else EXIT_UNVERIFIED


if __name__ == "__main__":
    sys.exit(main())

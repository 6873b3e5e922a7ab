"""Per-node functions compiled to C, once per machine (CasADi code generation + a C compiler).

A transcription evaluates a few small SX functions (dynamics, path constraints, running
cost and their per-node derivatives, see :mod:`.structure`) at every node, at every
iteration. CasADi's virtual machine interprets them; compiled C runs the same operations
in the same order (``-ffp-contract=off``: no fused multiply-adds; identical results on the
seed problem, checked) faster: on the seed about 2.5 times for the function evaluations
and 4 times for the Lagrangian Hessian.
:func:`compile_functions` writes each of one transcription's functions into its own C file,
compiles the files in parallel (one compiler process per available core, largest first)
with the system C compiler (``$CC``, else ``cc``), links them into one library and loads
it with :func:`casadi.external`. The compiler's time grows faster than linearly with a
function's size (register allocation in one long basic block), so the few largest
functions (the per-node Hessians) set the build time: on the heading-frame seed, two
Hessians of about 37 000 operations each take about 16 s apiece
(``benchmarks/compile_time.py``).

The library is cached under a name that hashes the C source, the compiler (its path and
``--version``), its flags, the platform and the CasADi version, so a problem of the same
structure (the same scenario, another start or wind forecast in the parameters) compiles
once per machine: in ``$GPMFORM_CACHE_DIR``, else ``$XDG_CACHE_HOME/gpmform``, else
``~/.cache/gpmform``. The directory is created private (0700), a library is written
whole or not at all, and a cached library is loaded only if it belongs to the current
user and nobody else can write it.

With ``calls`` (the planner's ``compile="auto"``), a library that is not cached yet is
built only when it pays back: when :func:`estimate`'s build time is at most
:data:`PAYBACK_SOLVES` solves' worth of the evaluation time it saves. The tiny CI
scenario's electrical objective took 15 s to compile for a 0.4 s solve (0.9 s
interpreted); the heading-frame seed's 18 s build saves about 8 s per solve (estimated).

Without a compiler, or when compiling fails (it may take at most
:data:`COMPILE_TIMEOUT_S`), nothing changes but speed: the caller keeps the interpreted
functions and gets the reason; a failure is remembered for the rest of the process, so it
is not retried at every mesh.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import platform
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import casadi as ca

__all__ = [
    "COMPILE_TIMEOUT_S",
    "FLAGS",
    "LINK_FLAGS",
    "cache_dir",
    "compile_functions",
    "compiler",
    "estimate",
]

_log = logging.getLogger(__name__)

#: Compiler flags of each C file. -Og evaluates as fast as -O1 and compiles about a third
#: faster; -O0 evaluates 2-4 times slower (benchmarks/compile_time.py).
FLAGS: tuple[str, ...] = ("-Og", "-ffp-contract=off", "-fPIC")
#: Flags of the link step that joins the objects into the library.
LINK_FLAGS: tuple[str, ...] = ("-shared",)
#: Longest a build may take, seconds, all files together (heading-frame seed: about 20 s
#: on 2 cores)
COMPILE_TIMEOUT_S = 120.0

#: The build-or-not estimate of :func:`estimate` (fitted on benchmarks/compile_time.py,
#: heading-frame seed, 2 cores): interpreted minus compiled time per operation, function
#: evaluations per solve, compiler seconds ``a * n**b`` for a function of n operations
#: (16 s for 38239, 2.9 s for 14048), and the solves a library must pay back within.
SAVED_S_PER_OP = 7.5e-9
EVALUATIONS_PER_SOLVE = 30
BUILD_S_COEFF, BUILD_S_POWER = 2.6e-7, 1.7
PAYBACK_SOLVES = 3

_failed: dict[str, str] = {}  # library path -> why it failed, in this process


def compiler() -> list[str] | None:
    """The C compiler command (``$CC``, split like a shell would, or ``cc``), or None."""
    cmd = shlex.split(os.environ.get("CC") or "cc")
    if not cmd or shutil.which(cmd[0]) is None:
        return None
    return [shutil.which(cmd[0]) or cmd[0], *cmd[1:]]


def cache_dir() -> Path:
    """Where compiled libraries are kept (see the module docstring)."""
    if os.environ.get("GPMFORM_CACHE_DIR"):
        return Path(os.environ["GPMFORM_CACHE_DIR"])
    if os.environ.get("XDG_CACHE_HOME"):
        return Path(os.environ["XDG_CACHE_HOME"]) / "gpmform"
    home = os.path.expanduser("~")
    if home == "~":  # no HOME and no passwd entry (some containers)
        return Path(tempfile.gettempdir()) / f"gpmform-cache-{os.getuid()}"
    return Path(home) / ".cache" / "gpmform"


def estimate(funs: list[ca.Function], calls: list[int]) -> tuple[float, float]:
    """(build s, evaluation s saved per solve) of compiling ``funs``, each evaluated
    ``calls[i]`` times per NLP evaluation: the build is the largest-first schedule of
    the files on :func:`jobs` compiler processes."""
    ops = [f.n_instructions() for f in funs]
    work = sum(n * c for n, c in zip(ops, calls, strict=True))
    saved = EVALUATIONS_PER_SOLVE * SAVED_S_PER_OP * work
    load = [0.0] * jobs()
    for n in sorted(ops, reverse=True):
        load[load.index(min(load))] += BUILD_S_COEFF * n**BUILD_S_POWER
    return max(load), saved


def compile_functions(
    funs: list[ca.Function], calls: list[int] | None = None
) -> tuple[list[ca.Function] | None, str]:
    """Compiled equivalents of the SX functions ``funs`` (same inputs and outputs).

    With ``calls`` (evaluations of each function per NLP evaluation), a library not in the
    cache is built only if it pays back (:data:`PAYBACK_SOLVES`, :func:`estimate`).
    Returns ``(compiled, "")``, or ``(None, reason)`` if they are not compiled here.
    """
    if not funs:
        return [], ""
    if not all(f.is_a("SXFunction") for f in funs):
        return None, "only SX functions are compiled"
    cc = compiler()
    if cc is None:
        return None, f"no C compiler ({os.environ.get('CC') or 'cc'}) on PATH"
    # unique names inside the library (and none that a C header defines, like jn)
    renamed = [
        ca.Function(f"gpm_node{i}", f.sx_in(), f.call(f.sx_in()), f.name_in(), f.name_out())
        for i, f in enumerate(funs)
    ]
    sources = [_source(f) for f in renamed]
    weights = [f.n_instructions() for f in renamed]
    parts = [*sources, *cc, _version(tuple(cc)), *FLAGS, *LINK_FLAGS, ca.CasadiMeta.version()]
    parts += [sys.platform, platform.machine()]
    key = hashlib.sha256("\0".join(parts).encode()).hexdigest()[:32]
    where = cache_dir()
    lib = where / f"nodes-{key}.so"
    if str(lib) in _failed:
        return None, _failed[str(lib)]
    if not lib.exists() and calls is not None:
        build_s, saved_s = estimate(renamed, calls)
        if build_s > PAYBACK_SOLVES * saved_s:
            return None, (
                f"compiling would take about {build_s:.0f} s and save about {saved_s:.1f} s "
                f"per solve (built when {PAYBACK_SOLVES} solves pay it back)"
            )
    build_s = estimate(renamed, calls or [1] * len(renamed))[0] if not lib.exists() else 0.0
    if build_s >= 1.0:  # the one long silent step of a new problem's first plan: say so
        _log.info(
            "compiling the node functions to C, about %.0f s, once per machine and problem "
            "(cache %s)",
            build_s,
            where,
        )
    reason = _usable(lib) if lib.exists() else _build(cc, sources, weights, where, lib)
    if not reason:
        try:
            return _load(renamed, lib), ""
        except RuntimeError:  # a damaged cache entry: rebuild it once
            reason = _build(cc, sources, weights, where, lib, replace=True)
            if not reason:
                try:
                    return _load(renamed, lib), ""
                except RuntimeError as exc:
                    reason = f"cannot load {lib}: {str(exc).strip().splitlines()[-1]}"
    _failed[str(lib)] = reason
    return None, reason


def _load(funs: list[ca.Function], lib: Path) -> list[ca.Function]:
    # enable_fd: nlpsol builds a gradient of the whole NLP ("nlp_grad", for multipliers
    # that gpmform does not ask for) when it is created, and refuses functions without a
    # derivative rule. It never evaluates it: every derivative the solvers use comes from
    # the compiled per-node derivatives (tests/ocp/test_ocp_compiled.py checks that no
    # finite difference is taken during a solve). The transcription's public g and
    # objective stay interpreted, so CasADi AD through them is exact.
    return [ca.external(f.name(), str(lib), {"enable_fd": True}) for f in funs]


def _usable(lib: Path) -> str:
    """Why the cached ``lib`` must not be loaded (not ours, or writable by others), or ""."""
    st = lib.stat()
    if st.st_uid != os.getuid() or st.st_mode & 0o022:
        return f"cached library {lib} is not owned by this user or is writable by others"
    return ""


@functools.cache
def _version(cc: tuple[str, ...]) -> str:
    try:
        run = subprocess.run([*cc, "--version"], capture_output=True, text=True, timeout=30)
        return run.stdout.strip().splitlines()[0] if run.stdout.strip() else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def _source(f: ca.Function) -> str:
    """The C source of one function (its own file: the files compile in parallel)."""
    gen = ca.CodeGenerator(f.name(), {"with_header": False})
    gen.add(f)
    return gen.dump()


def jobs() -> int:
    """How many compiler processes run at once: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _build(
    cc: list[str],
    sources: list[str],
    weights: list[int],
    where: Path,
    lib: Path,
    replace: bool = False,
) -> str:
    """Compile ``sources`` (one object each, in parallel) and link them into ``lib``
    (atomically); the reason it failed, or ""."""
    try:
        where.mkdir(mode=0o700, parents=True, exist_ok=True)
        if replace:
            lib.unlink(missing_ok=True)
        with tempfile.TemporaryDirectory(dir=where, prefix="build-") as tmp:
            objs, cmds = [], []
            for i, text in enumerate(sources):
                src, obj = Path(tmp) / f"node{i}.c", Path(tmp) / f"node{i}.o"
                src.write_text(text)
                objs.append(str(obj))
                cmds.append([*FLAGS, "-c", str(src), "-o", str(obj)])
            order = sorted(range(len(cmds)), key=lambda i: -weights[i])  # largest first
            deadline = time.monotonic() + COMPILE_TIMEOUT_S
            reason = _run_all(cc, [cmds[i] for i in order], deadline)
            if reason:
                return reason
            out = Path(tmp) / "nodes.so"
            reason = _run_all(cc, [[*LINK_FLAGS, *objs, "-o", str(out), "-lm"]], deadline)
            if reason:
                return reason
            os.chmod(out, 0o755)
            os.replace(out, lib)  # other processes see the whole library or none
    except OSError as exc:
        return f"cache directory {where} is not usable ({exc.strerror or exc})"
    return ""


def _run_all(cc: list[str], commands: list[list[str]], deadline: float) -> str:
    """Run the compiler once per command, :func:`jobs` at a time (in the given order);
    the first failure's reason, or "". Each run is :func:`_run`, killed at ``deadline``
    (monotonic); after a failure the commands not started yet are not run."""
    with ThreadPoolExecutor(max_workers=jobs()) as pool:
        futures = [pool.submit(_run, cc, args, deadline) for args in commands]
        for fut in as_completed(futures):
            if reason := fut.result():
                for other in futures:
                    other.cancel()
                return reason
    return ""


def _run(cc: list[str], args: list[str], deadline: float) -> str:
    """Run the compiler in its own process group, killed whole at ``deadline``."""
    try:
        proc = subprocess.Popen(
            [*cc, *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
    except OSError as exc:
        return f"{cc[0]} failed to start ({exc.strerror or exc})"
    try:
        _, err = proc.communicate(timeout=max(deadline - time.monotonic(), 0.0))
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its cc1/as/ld children
        proc.communicate()
        return f"{cc[0]} took longer than {COMPILE_TIMEOUT_S:g} s; killed"
    if proc.returncode != 0:
        lines = err.strip().splitlines() or ["no message"]
        first = next((ln for ln in lines if "error" in ln.lower()), lines[0])
        return f"{cc[0]} failed (exit {proc.returncode}): {first.strip()}"
    return ""

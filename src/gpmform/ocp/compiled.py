"""Per-node functions compiled to C, once per machine (CasADi code generation + a C compiler).

A transcription evaluates a few small SX functions (dynamics, path constraints, running
cost and their per-node derivatives, see :mod:`.structure`) at every node, at every
iteration. CasADi's virtual machine interprets them; compiled C runs the same operations
in the same order (``-ffp-contract=off``: no fused multiply-adds; identical results on the
seed problem, checked) faster: on the seed about 2.5 times for the function evaluations
and 4 times for the Lagrangian Hessian.
:func:`compile_functions` writes all of one transcription's functions into one C file,
compiles it with the system C compiler (``$CC``, else ``cc``) and loads the library with
:func:`casadi.external`.

The library is cached under a name that hashes the C source, the compiler (its path and
``--version``), its flags, the platform and the CasADi version, so a problem of the same
structure (the same scenario, another start or wind forecast in the parameters) compiles
once per machine: in ``$GPMFORM_CACHE_DIR``, else ``$XDG_CACHE_HOME/gpmform``, else
``~/.cache/gpmform``. The directory is created private (0700), a library is written
whole or not at all, and a cached library is loaded only if it belongs to the current
user and nobody else can write it.

Without a compiler, or when compiling fails (it may take at most
:data:`COMPILE_TIMEOUT_S`), nothing changes but speed: the caller keeps the interpreted
functions and gets the reason; a failure is remembered for the rest of the process, so it
is not retried at every mesh.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

__all__ = ["COMPILE_TIMEOUT_S", "FLAGS", "cache_dir", "compile_functions", "compiler"]

#: Compiler flags. -O1: the seed's library builds in about 1 s; -O2 evaluates no faster
#: within the noise, -O0 measurably slower.
FLAGS: tuple[str, ...] = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")
#: Longest a compilation may take, seconds (the seed's: about 1 s; 47 followers: 11 s)
COMPILE_TIMEOUT_S = 120.0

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


def compile_functions(funs: list[ca.Function]) -> tuple[list[ca.Function] | None, str]:
    """Compiled equivalents of the SX functions ``funs`` (same inputs and outputs).

    Returns ``(compiled, "")``, or ``(None, reason)`` if they cannot be compiled here.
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
    gen = ca.CodeGenerator("gpm_nodes", {"with_header": False})
    for f in renamed:
        gen.add(f)
    source = gen.dump()
    parts = [source, *cc, _version(tuple(cc)), *FLAGS, ca.__version__]
    parts += [sys.platform, platform.machine()]
    key = hashlib.sha256("\0".join(parts).encode()).hexdigest()[:32]
    where = cache_dir()
    lib = where / f"nodes-{key}.so"
    if str(lib) in _failed:
        return None, _failed[str(lib)]
    reason = _usable(lib) if lib.exists() else _build(cc, source, where, lib)
    if not reason:
        try:
            return _load(renamed, lib), ""
        except RuntimeError:  # a damaged cache entry: rebuild it once
            reason = _build(cc, source, where, lib, replace=True)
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


def _build(cc: list[str], source: str, where: Path, lib: Path, replace: bool = False) -> str:
    """Compile ``source`` into ``lib`` (atomically); the reason it failed, or ""."""
    try:
        where.mkdir(mode=0o700, parents=True, exist_ok=True)
        if replace:
            lib.unlink(missing_ok=True)
        with tempfile.TemporaryDirectory(dir=where, prefix="build-") as tmp:
            src, out = Path(tmp) / "nodes.c", Path(tmp) / "nodes.so"
            src.write_text(source)
            reason = _run(cc, [*FLAGS, str(src), "-o", str(out), "-lm"])
            if reason:
                return reason
            os.chmod(out, 0o755)
            os.replace(out, lib)  # other processes see the whole library or none
    except OSError as exc:
        return f"cache directory {where} is not usable ({exc.strerror or exc})"
    return ""


def _run(cc: list[str], args: list[str]) -> str:
    """Run the compiler in its own process group, killed whole on timeout."""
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
        _, err = proc.communicate(timeout=COMPILE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its cc1/as/ld children
        proc.communicate()
        return f"{cc[0]} took longer than {COMPILE_TIMEOUT_S:g} s; killed"
    if proc.returncode != 0:
        lines = err.strip().splitlines() or ["no message"]
        first = next((ln for ln in lines if "error" in ln.lower()), lines[0])
        return f"{cc[0]} failed (exit {proc.returncode}): {first.strip()}"
    return ""

"""Per-node functions compiled to C, once per machine (CasADi code generation + a C compiler).

A transcription evaluates a few small SX functions (dynamics, path constraints, running
cost and their per-node derivatives, see :mod:`.structure`) at every node, at every
iteration. CasADi's virtual machine interprets them; compiled C runs the same operations
in the same order (identical results on the seed problem, checked bit for bit) about 4x
faster. :func:`compile_functions` writes all of one transcription's functions into one C
file, compiles it with the system C compiler (``$CC``, else ``cc``) and loads the library
with :func:`casadi.external`. The library is cached under a name that hashes the C source,
the compiler and its flags, so a problem of the same structure (the same scenario, another
start or wind forecast in the parameters) compiles once per machine: in
``$GPMFORM_CACHE_DIR``, else ``$XDG_CACHE_HOME/gpmform``, else ``~/.cache/gpmform``.

Without a compiler, or when compiling fails, nothing changes but speed: the caller keeps
the interpreted functions and gets the reason.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

__all__ = ["FLAGS", "cache_dir", "compile_functions", "compiler"]

#: Compiler flags. -O1: the seed's derivative library builds in about 1 s, and -O2 or -O3
#: evaluate no faster measurably (2026-12-13).
FLAGS: tuple[str, ...] = ("-O1", "-fPIC", "-shared")


def compiler() -> str | None:
    """Path of the C compiler used (``$CC`` or ``cc``), or None if there is none."""
    return shutil.which(os.environ.get("CC") or "cc")


def cache_dir() -> Path:
    """Where compiled libraries are kept (see the module docstring)."""
    if os.environ.get("GPMFORM_CACHE_DIR"):
        return Path(os.environ["GPMFORM_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gpmform"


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
    key = hashlib.sha256("\0".join([source, cc, *FLAGS, ca.__version__]).encode()).hexdigest()[:32]
    where = cache_dir()
    lib = where / f"nodes-{key}.so"
    if not lib.exists():
        reason = _build(cc, source, where, lib)
        if reason:
            return None, reason
    try:
        return _load(renamed, lib), ""
    except RuntimeError:  # a damaged cache entry: rebuild it once
        lib.unlink(missing_ok=True)
        reason = _build(cc, source, where, lib)
        if reason:
            return None, reason
        try:
            return _load(renamed, lib), ""
        except RuntimeError as exc:
            return None, f"cannot load the compiled library {lib}: {str(exc).splitlines()[-1]}"


def _load(funs: list[ca.Function], lib: Path) -> list[ca.Function]:
    # enable_fd: nlpsol builds a gradient of the whole NLP ("nlp_grad", for multipliers
    # that gpmform does not ask for) when it is created, and refuses functions without a
    # derivative rule. It never evaluates it: every derivative the solvers use comes from
    # the compiled per-node derivatives (tests/ocp/test_ocp_compiled.py checks that no
    # finite difference is taken during a solve).
    return [ca.external(f.name(), str(lib), {"enable_fd": True}) for f in funs]


def _build(cc: str, source: str, where: Path, lib: Path) -> str:
    """Compile ``source`` into ``lib`` (atomically); the reason it failed, or ""."""
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"cache directory {where} is not writable ({exc.strerror})"
    with tempfile.TemporaryDirectory(dir=where, prefix="build-") as tmp:
        src, out = Path(tmp) / "nodes.c", Path(tmp) / "nodes.so"
        src.write_text(source)
        try:
            run = subprocess.run(
                [cc, *FLAGS, str(src), "-o", str(out), "-lm"],
                capture_output=True,
                text=True,
                timeout=600,
            )
        except (OSError, subprocess.SubprocessError) as exc:
            return f"{cc} failed to run ({exc})"
        if run.returncode != 0:
            first = (run.stderr.strip().splitlines() or ["no message"])[0]
            return f"{cc} failed (exit {run.returncode}): {first}"
        os.replace(out, lib)  # other processes see the whole library or none
    return ""

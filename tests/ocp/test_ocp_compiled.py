"""Per-node functions compiled to C (gpmform.ocp.compiled) against CasADi's interpreter."""

from __future__ import annotations

import ctypes
import os

import casadi as ca
import numpy as np
import pytest

from gpmform import examples, ocp
from gpmform.ocp import compiled
from gpmform.ocp.solvers import heap_padding

needs_cc = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler on PATH")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GPMFORM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled, "_failed", {})  # each test starts without remembered failures
    return tmp_path / "cache"


def _node_functions():
    x, u, t = ca.SX.sym("x", 3), ca.SX.sym("u", 2), ca.SX.sym("t")
    f = ca.Function("f", [t, x, u], [ca.vertcat(ca.sin(x[0]) * u[0], x[1] * ca.exp(-t), x[2])])
    c = ca.Function("c", [t, x, u], [ca.sqrt(x[0] ** 2 + x[1] ** 2 + 1e-4) - u[1] * t])
    return [f, c]


@needs_cc
def test_compiled_functions_equal_interpreted(cache):
    funs = _node_functions()
    out, reason = compiled.compile_functions(funs)
    assert reason == "" and out is not None and len(out) == 2
    rng = np.random.default_rng(3)
    for _ in range(5):
        args = [rng.standard_normal(1), rng.standard_normal(3), rng.standard_normal(2)]
        for ref, got in zip(funs, out, strict=True):
            a, b = np.asarray(ref(*args)), np.asarray(got(*args))
            # the same operations in the same order: equal to rounding
            np.testing.assert_allclose(b, a, rtol=1e-14, atol=1e-15)
    assert len(list(cache.glob("nodes-*.so"))) == 1


@needs_cc
def test_library_is_cached_and_not_compiled_again(cache, monkeypatch, caplog):
    # a build estimated at 5 s says so (a first plan's one long silent step), with the
    # cache's place; builds under a second say nothing
    monkeypatch.setattr(compiled, "estimate", lambda funs, calls: (5.0, 100.0))
    with caplog.at_level("INFO", logger="gpmform.ocp.compiled"):
        compiled.compile_functions(_node_functions())
    said = [r.getMessage() for r in caplog.records if "compiling the node functions" in r.msg]
    assert len(said) == 1 and str(cache) in said[0]
    caplog.clear()

    def no_compiler(*a, **k):
        raise AssertionError("the cached library should have been used")

    monkeypatch.setattr(compiled, "_run_all", no_compiler)  # the compiler calls themselves
    with caplog.at_level("INFO", logger="gpmform.ocp.compiled"):
        out, reason = compiled.compile_functions(_node_functions())
    assert reason == "" and out is not None
    assert not [r for r in caplog.records if "compiling the node functions" in r.msg]


@needs_cc
def test_a_damaged_cache_entry_is_rebuilt(cache):
    compiled.compile_functions(_node_functions())
    (lib,) = cache.glob("nodes-*.so")
    lib.write_bytes(b"not a shared library")
    out, reason = compiled.compile_functions(_node_functions())
    assert reason == "" and out is not None
    assert float(out[1](0.0, [3.0, 4.0, 0.0], [0.0, 0.0])) == pytest.approx(np.sqrt(25.0001))


def test_without_a_compiler_the_reason_is_given(cache, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    out, reason = compiled.compile_functions(_node_functions())
    assert out is None and "no C compiler" in reason
    assert not cache.exists()  # nothing half-written


def test_a_failing_compiler_leaves_no_library(cache, monkeypatch, tmp_path):
    fake = tmp_path / "cc"
    fake.write_text("#!/bin/sh\necho 'fake: cannot compile' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    out, reason = compiled.compile_functions(_node_functions())
    assert out is None and "exit 3" in reason and "cannot compile" in reason
    assert not list(cache.glob("nodes-*.so")) and not list(cache.glob("build-*"))


def test_an_unusable_cache_directory_falls_back_with_the_reason(cache, monkeypatch):
    def no_space(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(compiled.tempfile, "TemporaryDirectory", no_space)
    out, reason = compiled.compile_functions(_node_functions())
    assert out is None and "not usable" in reason and "No space left" in reason


@needs_cc
def test_a_cache_entry_others_can_write_is_not_loaded(cache):
    compiled.compile_functions(_node_functions())
    (lib,) = cache.glob("nodes-*.so")
    lib.chmod(0o777)
    out, reason = compiled.compile_functions(_node_functions())
    assert out is None and "writable by others" in reason


def test_a_hanging_compiler_is_killed_and_not_retried(cache, monkeypatch, tmp_path):
    calls = tmp_path / "calls"
    fake = tmp_path / "slowcc"
    fake.write_text(f'#!/bin/sh\necho x >> {calls}\n[ "$1" = --version ] && exit 0\nsleep 30\n')
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    monkeypatch.setattr(compiled, "COMPILE_TIMEOUT_S", 1.0)
    out, reason = compiled.compile_functions(_node_functions())
    assert out is None and "longer than 1 s" in reason
    n = len(calls.read_text().splitlines())  # --version and the compile
    out, again = compiled.compile_functions(_node_functions())
    assert out is None and again == reason  # remembered: the compiler is not run again
    assert len(calls.read_text().splitlines()) == n


def test_compile_true_warns_when_it_cannot(monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    with pytest.warns(UserWarning, match="no C compiler"):
        tr = ocp.Transcription(examples.bryson_denham(nodes=5, segments=3), "ipopt", compile=True)
    assert not tr.compiled


@needs_cc
def test_public_constraints_stay_differentiable_when_compiled(cache):
    """CasADi AD through Transcription.g is exact (interpreted), not finite differences."""
    ref = ocp.Transcription(examples.gong_kang_ross(nodes=8, segments=2), "ipopt", compile=False)
    tr = ocp.Transcription(examples.gong_kang_ross(nodes=8, segments=2), "ipopt", compile=True)
    assert tr.compiled
    z = tr.initial_vector() + 0.05
    jac = [
        ca.Function("J", [t._z, t._c], [ca.jacobian(t.g, t._z)])(z, t.constants_vector())
        for t in (ref, tr)
    ]
    np.testing.assert_allclose(
        np.asarray(ca.densify(jac[1])), np.asarray(ca.densify(jac[0])), rtol=1e-14, atol=1e-14
    )


@needs_cc
@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
def test_compiled_solve_follows_the_interpreted_one(cache, solver):
    """Same iterations and optimum (the compiled NLP is the same NLP)."""
    sols = {}
    for flag in (False, True):
        tr = ocp.Transcription(examples.bryson_denham(nodes=6, segments=4), solver, compile=flag)
        assert tr.compiled is flag
        sols[flag] = tr.solve()
        assert sols[flag].stats["compiled"] is flag
        # the finite differences enabled on compiled functions are never taken
        assert tr._solver.last.stats().get("n_call_nlp_grad", 0) == 0
    a, b = sols[False], sols[True]
    assert a.success and b.success
    assert a.stats["iterations"] == b.stats["iterations"]
    assert b.objective == pytest.approx(a.objective, rel=1e-10)
    # and near the published optimum 4 / (9 l) = 4 (Bryson & Ho 1975, l = 1/9), which the
    # first mesh reaches to about 1e-3 (the refined meshes of the examples do better)
    assert b.objective == pytest.approx(examples.EXAMPLES["bryson_denham"].objective, rel=1e-2)


@needs_cc
def test_compiled_derivatives_equal_the_interpreted_ones(cache):
    ref = ocp.Transcription(examples.gong_kang_ross(nodes=8, segments=2), "ipopt", compile=False)
    tr = ocp.Transcription(examples.gong_kang_ross(nodes=8, segments=2), "ipopt", compile=True)
    assert tr.compiled and not ref.compiled
    rng = np.random.default_rng(11)
    p = np.concatenate((tr.constants_vector(), [0.5]))
    z = tr.initial_vector() + 0.1 * rng.standard_normal(tr.nz)
    lg = rng.standard_normal(tr.n_constraints)
    for name, args in (("jac_g", (z, p)), ("grad_f", (z, p)), ("hess_lag", (z, p, 0.7, lg))):
        outs = [f._derivatives[name].call(list(args)) for f in (ref, tr)]
        for a, b in zip(*outs, strict=True):
            np.testing.assert_allclose(
                np.asarray(ca.densify(b)), np.asarray(ca.densify(a)), rtol=1e-13, atol=1e-13
            )


def test_compile_auto_skips_small_problems_and_says_why(monkeypatch):
    monkeypatch.delenv("GPMFORM_COMPILE", raising=False)
    tr = ocp.Transcription(examples.bryson_denham(nodes=5, segments=3), "ipopt")
    assert not tr.compiled and "below COMPILE_MIN_VARIABLES" in tr.compiled_reason
    monkeypatch.setenv("GPMFORM_COMPILE", "0")
    tr = ocp.Transcription(examples.bryson_denham(nodes=5, segments=3), "ipopt", compile="auto")
    assert tr.compiled_reason == "GPMFORM_COMPILE=0"
    with pytest.raises(ocp.ProblemError, match="compile must be"):
        ocp.Transcription(examples.bryson_denham(nodes=5, segments=3), "ipopt", compile="yes")


class _Mallinfo2(ctypes.Structure):
    _fields_ = [
        (n, ctypes.c_size_t)
        for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks")
        + ("uordblks", "fordblks", "keepcost")
    ]


def _libc():
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallinfo2.restype = _Mallinfo2
        libc.malloc.restype = ctypes.c_void_p
        libc.malloc.argtypes = [ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]
        return libc
    except (OSError, AttributeError):
        return None


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.skipif(_libc() is None, reason="not glibc >= 2.33")
def test_heap_padding_keeps_freed_memory_while_solving_and_returns_it_after(monkeypatch):
    for var in ("MALLOC_TOP_PAD_", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.delenv("GLIBC_TUNABLES", raising=False)
    libc = _libc()
    size, count = 1 << 20, 64  # 64 MiB in 1 MiB pieces, the size of MUMPS's workspace
    with heap_padding():
        with heap_padding():  # nested (a refinement inside a solve): one padding
            pass
        before = _rss_bytes()
        blocks = [libc.malloc(size) for _ in range(count)]
        for b in blocks:
            ctypes.memset(b, 1, size)  # touch the pages
        for b in blocks:
            libc.free(b)
        kept = _rss_bytes() - before  # freed, but still resident: no page faults next time
    given_back = before + kept - _rss_bytes()
    assert kept >= count * size // 2
    assert given_back >= kept // 2  # malloc_trim after the solve
    # afterwards a 1 MiB block still comes from the heap, as with glibc's own adjusted
    # threshold (had the 128 KiB default been set back, every such block would be mmapped)
    mmapped = libc.mallinfo2().hblks
    b = libc.malloc(size)
    assert libc.mallinfo2().hblks == mmapped
    libc.free(b)


@pytest.mark.skipif(_libc() is None, reason="not glibc")
def test_heap_padding_leaves_a_users_malloc_tuning_alone(monkeypatch):
    import gpmform.ocp.solvers as solvers

    calls = []
    monkeypatch.setenv("MALLOC_TOP_PAD_", "0")
    monkeypatch.setattr(solvers._glibc(), "mallopt", lambda *a: calls.append(a), raising=False)
    with heap_padding():
        pass
    assert calls == []


@needs_cc
def test_auto_builds_only_what_pays_back_and_loads_what_is_cached(cache, monkeypatch):
    """With ``calls`` a library not in the cache is built only if PAYBACK_SOLVES solves'
    savings cover the estimated build; a cached one is loaded whatever the estimate."""
    funs = _node_functions()
    build_s, saved_s = compiled.estimate(funs, [1, 1])
    assert build_s > 0 and saved_s > 0
    monkeypatch.setattr(compiled, "PAYBACK_SOLVES", 0.5 * build_s / saved_s)
    out, reason = compiled.compile_functions(funs, calls=[1, 1])
    assert out is None and "would take about" in reason and "per solve" in reason
    assert not cache.exists() or not list(cache.glob("nodes-*.so"))  # nothing built
    compiled.compile_functions(funs)  # built on request (no calls)
    out, reason = compiled.compile_functions(funs, calls=[1, 1])
    assert reason == "" and out is not None  # cached: loaded


def test_the_build_estimate_schedules_the_largest_files_first(monkeypatch):
    """Two equal functions on two compiler processes build in the time of one; on one,
    of both."""
    funs = _node_functions()[:1] * 2
    one = compiled.BUILD_S_COEFF * funs[0].n_instructions() ** compiled.BUILD_S_POWER
    monkeypatch.setattr(compiled, "jobs", lambda: 2)
    assert compiled.estimate(funs, [1, 1])[0] == pytest.approx(one)
    monkeypatch.setattr(compiled, "jobs", lambda: 1)
    assert compiled.estimate(funs, [1, 1])[0] == pytest.approx(2 * one)

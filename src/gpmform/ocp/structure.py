"""Exact NLP derivatives assembled from per-node derivatives (the transcription's own structure).

A GPM transcription evaluates a few small functions (dynamics, running cost, path
constraints) at every node with ``Function.map``, and combines their outputs linearly::

    g(z) = G0 z + B vec(H(z)) + g_nl(z),        f(z) = b(p)^T vec(H(z)) + f_nl(z),
    H_b(z) = [h_b(t_k, y_k, p)]_k,  y_k = A_b,k z     (b = 1..m blocks, k = 1..n_b calls)

where ``G0``, ``B`` and ``A`` are constant sparse matrices and ``g_nl``, ``f_nl`` are the
few rows that are nonlinear in ``z`` themselves (events, Mayer terms). Then

    dg/dz = G0 + B blockdiag(dh/dy) A + dg_nl/dz
    d2L/dz2 = sum_b sum_k A_b,k^T [d2/dy2 (mu_b,k^T h_b)] A_b,k + d2(lam_f f_nl + lam^T g_nl)/dz2,
    mu_b = B_b^T lam_g + lam_f b_b(p).

The per-node Jacobian and weighted Hessian are CasADi SX functions of one node (cheap to
build, fast to evaluate), mapped over the nodes; their nonzeros are scattered into the
NLP's sparse Jacobian and Hessian by one constant sparse matrix each. So the NLP is built
without expanding the whole graph to SX (CasADi's ``expand``: seconds on the seed
problem) and evaluated without the colored directional sweeps of MX automatic
differentiation (tens of milliseconds per Jacobian there). :func:`structured_derivatives`
checks every assumption above symbolically and returns ``None`` (with the reason) where one
fails, for example a node time that depends on ``z`` (the transcription passes free phase
times to the node functions as inputs instead); CasADi's own AD is then used.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from .compiled import compile_functions

__all__ = ["Block", "structured_derivatives"]


@dataclass
class Block:
    """One mapped per-node function: ``value = fun.map(n)(*args)``, written ``sym`` in g, f."""

    fun: ca.Function  # (t, x, u, p) -> (n_out, 1)
    n: int
    args: tuple[Any, Any, Any, Any]  # MX: T (1, n), X (nx, n), U (nu, n), P (np, n or 1)
    sym: Any  # MX symbol (n_out * n, 1): the output, column-major (node after node)
    value: Any  # MX (n_out * n, 1): vec of the mapped output (compiled, if it was)
    interpreted: Any = None  # the same, of the interpreted function (set when compiled)


def _const(expr: Any) -> sp.csc_matrix:
    """Value of a constant MX expression as a SciPy sparse matrix."""
    val = ca.Function("const", [], [expr]).call([])[0]
    return sp.csc_matrix(val.sparse())


def to_dm(m: sp.spmatrix) -> ca.DM:
    m = sp.csc_matrix(m)
    m.sort_indices()
    sparsity = ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist())
    return ca.DM(sparsity, m.data.tolist())


def _pair_products(
    left: sp.spmatrix, right: sp.spmatrix
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All products ``left[i, e] * right[e, j]``: arrays (i, j, e, value)."""
    left, right = sp.csc_matrix(left), sp.csr_matrix(right)
    nl, nr = np.diff(left.indptr), np.diff(right.indptr)
    cnt = nl * nr
    e = np.repeat(np.arange(cnt.size), cnt)
    g = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    il = left.indptr[e] + g // nr[e]
    ir = right.indptr[e] + g % nr[e]
    return left.indices[il], right.indices[ir], e, left.data[il] * right.data[ir]


class _Scatter:
    """Accumulates ``(row, col) <- coefficient * v[k]`` and constants; builds one sparse MX."""

    def __init__(self, shape: tuple[int, int]):
        self.shape = shape
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vidx: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []
        self.n_v = 0

    def add(
        self, i: npt.ArrayLike, j: npt.ArrayLike, vidx: npt.ArrayLike, val: npt.ArrayLike
    ) -> None:
        self.rows.append(np.asarray(i))
        self.cols.append(np.asarray(j))
        self.vidx.append(np.asarray(vidx))
        self.vals.append(np.asarray(val, dtype=float))

    def build(
        self, v: Any, keep: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    ) -> Any:
        """The sparse MX matrix; ``vidx == -1`` marks a constant entry."""
        nrow, ncol = self.shape
        i, j = np.concatenate(self.rows), np.concatenate(self.cols)
        k, val = np.concatenate(self.vidx), np.concatenate(self.vals)
        if keep is not None:
            mask = keep(i, j)
            i, j, k, val = i[mask], j[mask], k[mask], val[mask]
        key = j.astype(np.int64) * nrow + i
        uniq, pos = np.unique(key, return_inverse=True)
        r, c = uniq % nrow, uniq // nrow
        colind = np.concatenate(([0], np.cumsum(np.bincount(c, minlength=ncol))))
        spars = ca.Sparsity(nrow, ncol, colind.tolist(), r.tolist())
        is_c = k < 0
        const = np.bincount(pos[is_c], weights=val[is_c], minlength=uniq.size)
        m = sp.csr_matrix((val[~is_c], (pos[~is_c], k[~is_c])), shape=(uniq.size, self.n_v))
        nz = ca.mtimes(to_dm(m), v) + ca.DM(const) if self.n_v else ca.MX(ca.DM(const))
        return ca.MX(spars, nz)


def _flags(expr: Any, var: Any, order: int) -> np.ndarray:
    if expr.shape[0] == 0 or var.shape[0] == 0:
        return np.zeros(expr.shape[0], dtype=bool)
    return np.array(ca.which_depends(expr, var, order, True), dtype=bool)


def _unavailable(reason: str) -> tuple[None, str, str]:
    return None, reason, reason  # nothing compiled either, for the same reason


class _Unavailable(Exception):
    """An assumption of the structured derivatives fails; the message says which."""


@dataclass
class _LinearPart:
    """The rows' dependence on the block outputs: ``G0`` and ``B`` of the linear rows, the
    nonlinear rows, ``b`` of the objective, and the curvature of everything but the blocks."""

    nl_rows: np.ndarray  # rows nonlinear in (z, p, H) (free of H)
    g0: sp.csc_matrix  # G0 (linear rows only)
    bmat: sp.csc_matrix  # B (linear rows only)
    b_f: Any  # MX (1, n_H): the objective's coefficients of the block outputs
    lam_f: Any  # MX symbols of the Lagrangian's objective weight and multipliers
    lam_g: Any
    h_rest: Any  # MX: the Hessian of lam_f f_nl + lam_g' g_nl (upper triangle for IPOPT)


def structured_derivatives(
    x: Any,
    p: Any,
    f_h: Any,
    g_h: Any,
    blocks: list[Block],
    *,
    full_hessian: bool = False,
    compile: bool | str = False,
) -> tuple[dict[str, ca.Function] | None, str, str]:
    """``(options, "", compiled)``: the derivative Functions as ``nlpsol`` options, or
    ``(None, reason, reason)`` (nothing compiled either).

    ``f_h``, ``g_h``: the objective and constraints written with each block's ``sym``
    standing for its output. For IPOPT: ``jac_g`` ``(x, p) -> (g, jac_g_x)`` and
    ``hess_lag`` as an upper triangle; with ``full_hessian`` (sqpmethod): ``jac_fg``
    ``(x, p) -> (f, grad_f_x, g, jac_g_x)`` and the full ``hess_lag``.

    With ``compile``, the blocks' functions and their per-node derivatives are compiled
    to C (:mod:`.compiled`; with ``"auto"`` only if the library is cached or pays back)
    and every block's ``value`` is replaced by the compiled map; ``compiled`` is then
    ``""``, else the reason they were not compiled.
    """
    blocks = [b for b in blocks if b.n > 0]
    if not blocks:
        return _unavailable("no mapped node functions")
    hsyms = [b.sym for b in blocks]
    hv = ca.vertcat(*hsyms)
    try:
        in_maps = _input_maps(x, p, blocks)
        lin = _linear_part(x, p, f_h, g_h, hv, full_hessian)
    except _Unavailable as exc:
        return _unavailable(str(exc))
    node = _node_derivatives(blocks)
    compiled_reason = "compilation not requested"
    if compile:
        node, compiled_reason = _compile_blocks(blocks, node, compile == "auto")
    values = [b.value for b in blocks]

    def real(expr: Any) -> Any:
        return ca.substitute([expr], hsyms, values)[0]

    jac, grad_f = _first_derivatives(x, f_h, g_h, hv, blocks, in_maps, node, lin, real)
    hes = _hessian(x, blocks, in_maps, node, lin, full_hessian, real)
    funs = _nlp_functions(x, p, real(f_h), grad_f, real(g_h), jac, hes, lin, full_hessian)
    return funs, "", compiled_reason


def _input_maps(x: Any, p: Any, blocks: list[Block]) -> list[sp.csr_matrix]:
    """``A_b`` of every block: the inputs' times and parameters constant, states and
    controls linear in z (raises :class:`_Unavailable` otherwise)."""
    in_maps = []
    for b in blocks:
        t, xx, uu, pp = b.args
        if ca.depends_on(t, x) or (pp.shape[0] and ca.depends_on(pp, x)):
            raise _Unavailable("node times or parameters depend on the unknowns")
        y = ca.vec(ca.vertcat(xx, uu))
        jac = ca.jacobian(y, x)
        if ca.depends_on(jac, ca.vertcat(x, p)):
            raise _Unavailable("node states are not linear in the unknowns")
        in_maps.append(sp.csr_matrix(_const(jac)))
    return in_maps


def _linear_part(x: Any, p: Any, f_h: Any, g_h: Any, hv: Any, full_hessian: bool) -> _LinearPart:
    """Split the rows into linear in (z, p, H) jointly, or nonlinear but free of H; the
    objective must be linear in H with constant coefficients (raises :class:`_Unavailable`
    otherwise)."""
    nz, ng = x.shape[0], g_h.shape[0]
    joint = ca.vertcat(x, p, hv)
    nl = _flags(g_h, joint, 2)
    nl_rows = np.flatnonzero(nl)
    if nl_rows.size and np.any(_flags(g_h[nl_rows.tolist(), :], hv, 1)):
        raise _Unavailable("a constraint is nonlinear in a node function's output")
    zero = ca.Function("jl", [x, p, hv], [ca.jacobian(g_h, x), ca.jacobian(g_h, hv)])
    g0_full, b_full = zero(np.zeros(nz), np.zeros(p.shape[0]), np.zeros(hv.shape[0]))
    sel = sp.diags((~nl).astype(float))
    g0 = sp.csc_matrix(sel @ sp.csc_matrix(g0_full.sparse()))
    bmat = sp.csc_matrix(sel @ sp.csc_matrix(b_full.sparse()))
    b_f = ca.jacobian(f_h, hv)
    if ca.depends_on(b_f, ca.vertcat(x, hv)):
        raise _Unavailable("the objective is not linear in the node functions' outputs")
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", ng)
    l_rest = lam_f * f_h
    if nl_rows.size:
        l_rest = l_rest + ca.dot(lam_g[nl_rows.tolist()], g_h[nl_rows.tolist()])
    h_rest = ca.hessian(l_rest, x)[0]
    if not full_hessian:
        h_rest = ca.triu(h_rest)
    if ca.depends_on(h_rest, hv):
        raise _Unavailable("the objective's curvature depends on the node functions' outputs")
    return _LinearPart(nl_rows, g0, bmat, b_f, lam_f, lam_g, h_rest)


def _node_derivatives(blocks: list[Block]) -> list[tuple[Any, Any, Any, Any]]:
    """Per block: the sparsity and SX function of the Jacobian of one node's output in its
    (x, u), and of the output's weighted Hessian ``d2/dy2 (mu' h)``."""
    node = []
    for b in blocks:
        t, xx, uu, pp = b.args
        n_x, n_u = xx.shape[0], uu.shape[0]
        ts = ca.SX.sym("t", t.shape[0])
        xs, us = ca.SX.sym("x", n_x), ca.SX.sym("u", n_u)
        ps = ca.SX.sym("p", pp.shape[0])
        ys = ca.vertcat(xs, us)
        out = b.fun(ts, xs, us, ps)
        jy = ca.jacobian(out, ys)
        mus = ca.SX.sym("mu", out.shape[0])
        hy = ca.hessian(ca.dot(mus, out), ys)[0]
        # the nonzeros as one dense column, column-major (``nz[:]``)
        jfun = ca.Function("node_jac", [ts, xs, us, ps], [jy.nz[:]])
        hfun = ca.Function("node_hess", [ts, xs, us, ps, mus], [hy.nz[:]])
        node.append((jy.sparsity(), jfun, hy.sparsity(), hfun))
    return node


def _compile_blocks(
    blocks: list[Block], node: list[tuple[Any, Any, Any, Any]], auto: bool
) -> tuple[list[tuple[Any, Any, Any, Any]], str]:
    """Compile the blocks' functions and per-node derivatives (with ``auto``, only if a
    library is cached or pays back); on success every block's ``value`` becomes the
    compiled map (its ``interpreted`` keeps the other). Returns the node derivatives to
    use and why nothing was compiled ("" when it was)."""
    calls = [b.n for b in blocks] * 3
    funs_c, reason = compile_functions(
        [b.fun for b in blocks] + [j for _, j, _, _ in node] + [h for _, _, _, h in node],
        calls if auto else None,
    )
    if funs_c is None:
        return node, reason
    nb = len(blocks)
    node = [(js, funs_c[nb + i], hs, funs_c[2 * nb + i]) for i, (js, _, hs, _) in enumerate(node)]
    for b, f in zip(blocks, funs_c[:nb], strict=True):
        b.interpreted = b.value
        b.value = ca.vec(f.map(b.n)(*b.args))
    return node, reason


def _node_index(
    b: Block, sparsity: Any, rows_of: int, cols_of: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per nonzero of a per-node derivative, over the block's calls (call-major): its row in
    ``rows_of`` stacked outputs and its column in ``cols_of`` stacked inputs."""
    r, c = sparsity.get_triplet()
    k_call = np.arange(b.n)[:, None]
    return (
        (k_call * rows_of + np.asarray(r)[None, :]).ravel(),
        (k_call * cols_of + np.asarray(c)[None, :]).ravel(),
    )


def _first_derivatives(
    x: Any,
    f_h: Any,
    g_h: Any,
    hv: Any,
    blocks: list[Block],
    in_maps: list[sp.csr_matrix],
    node: list[tuple[Any, Any, Any, Any]],
    lin: _LinearPart,
    real: Any,
) -> tuple[Any, Any]:
    """``dg/dz = G0 + B blockdiag(dh/dy) A + dg_nl/dz`` and the objective's gradient."""
    nz, ng = x.shape[0], g_h.shape[0]
    jac_sc = _Scatter((ng, nz))
    n_hv = hv.shape[0]
    # the objective's gradient (dH_f/dz)^T b_f over the blocks the objective reads (the
    # running cost), so that no compiled node value is differentiated by CasADi
    in_f = np.asarray(ca.which_depends(f_h, hv, 1, False), dtype=bool)
    grad_sc = _Scatter((nz, n_hv))
    grad_parts = []
    g0c = lin.g0.tocoo()
    jac_sc.add(g0c.row, g0c.col, np.full(g0c.nnz, -1), g0c.data)
    jac_parts = []
    h_off = 0
    for b, amap, (jsp, jfun, _, _) in zip(blocks, in_maps, node, strict=True):
        t, xx, uu, pp = b.args
        n_in = xx.shape[0] + uu.shape[0]
        n_out = b.sym.shape[0] // b.n
        if jsp.nnz():
            jac_parts.append(ca.vec(jfun.map(b.n)(t, xx, uu, pp)))
            o, q = _node_index(b, jsp, n_out, n_in)
            i, j, ee, val = _pair_products(lin.bmat[:, (h_off + o).tolist()], amap[q, :])
            jac_sc.add(i, j, jac_sc.n_v + ee, val)
            jac_sc.n_v += b.n * jsp.nnz()
            if np.any(in_f[h_off : h_off + n_out * b.n]):
                grad_parts.append(jac_parts[-1])
                pick_o = sp.csc_matrix(
                    (np.ones(o.size), (h_off + o, np.arange(o.size))), shape=(n_hv, o.size)
                )
                i, j, ee, val = _pair_products(pick_o, amap[q, :])
                grad_sc.add(j, i, grad_sc.n_v + ee, val)
                grad_sc.n_v += b.n * jsp.nnz()
        h_off += n_out * b.n
    jac_v = ca.vertcat(*jac_parts) if jac_parts else ca.MX(0, 1)
    jac = jac_sc.build(jac_v)
    # the objective's gradient without differentiating the (possibly compiled) node values
    grad_f = real(ca.gradient(f_h, x))
    if grad_parts:
        grad_f = grad_f + ca.mtimes(grad_sc.build(ca.vertcat(*grad_parts)), lin.b_f.T)
    nl_rows = lin.nl_rows
    if nl_rows.size:
        pick = sp.csc_matrix(
            (np.ones(nl_rows.size), (nl_rows, np.arange(nl_rows.size))), shape=(ng, nl_rows.size)
        )
        jac = jac + ca.mtimes(to_dm(pick), real(ca.jacobian(g_h[nl_rows.tolist()], x)))
    return jac, grad_f


def _hessian(
    x: Any,
    blocks: list[Block],
    in_maps: list[sp.csr_matrix],
    node: list[tuple[Any, Any, Any, Any]],
    lin: _LinearPart,
    full_hessian: bool,
    real: Any,
) -> Any:
    """``d2L/dz2 = sum_b sum_k A_b,k' [d2/dy2 (mu_b,k' h_b)] A_b,k + d2(lam_f f_nl +
    lam' g_nl)/dz2`` with ``mu_b = B_b' lam_g + lam_f b_b`` (upper triangle for IPOPT)."""
    nz = x.shape[0]
    hes_sc = _Scatter((nz, nz))
    hes_parts = []
    mu_all = ca.mtimes(to_dm(lin.bmat.T), lin.lam_g) + lin.lam_f * lin.b_f.T
    h_off = 0
    for b, amap, (_, _, hsp, hfun) in zip(blocks, in_maps, node, strict=True):
        t, xx, uu, pp = b.args
        n_in = xx.shape[0] + uu.shape[0]
        n_out = b.sym.shape[0] // b.n
        if hsp.nnz():
            mu = ca.reshape(mu_all[h_off : h_off + n_out * b.n], n_out, b.n)
            hes_parts.append(ca.vec(hfun.map(b.n)(t, xx, uu, pp, mu)))
            q1, q2 = _node_index(b, hsp, n_in, n_in)
            i, j, ee, val = _pair_products(amap[q1, :].T, amap[q2, :])
            hes_sc.add(i, j, hes_sc.n_v + ee, val)
            hes_sc.n_v += b.n * hsp.nnz()
        h_off += n_out * b.n
    if hes_parts:
        hes = hes_sc.build(
            ca.vertcat(*hes_parts), keep=None if full_hessian else (lambda i, j: i <= j)
        )
    else:
        hes = ca.MX(nz, nz)
    return hes + real(lin.h_rest)


def _nlp_functions(
    x: Any,
    p: Any,
    f_real: Any,
    grad_f: Any,
    g_real: Any,
    jac: Any,
    hes: Any,
    lin: _LinearPart,
    full_hessian: bool,
) -> dict[str, ca.Function]:
    """The derivatives as the ``nlpsol`` options of IPOPT, or of sqpmethod (``full_hessian``)."""
    if full_hessian:  # sqpmethod: (f, grad f, g, jac g) and the full Hessian
        funs = {
            "jac_fg": ca.Function(
                "nlp_jac_fg",
                [x, p],
                [f_real, grad_f, g_real, jac],
                ["x", "p"],
                ["f", "grad_f_x", "g", "jac_g_x"],
            )
        }
    else:  # IPOPT: (g, jac g), (f, grad f) and the upper triangle
        funs = {
            "jac_g": ca.Function("nlp_jac_g", [x, p], [g_real, jac], ["x", "p"], ["g", "jac_g_x"])
        }
    funs["hess_lag"] = ca.Function(
        "nlp_hess_l",
        [x, p, lin.lam_f, lin.lam_g],
        [hes],
        ["x", "p", "lam_f", "lam_g"],
        ["hess_gamma_x_x" if full_hessian else "triu_hess_gamma_x_x"],
    )
    if not full_hessian:
        funs["grad_f"] = ca.Function(
            "nlp_grad_f", [x, p], [f_real, grad_f], ["x", "p"], ["f", "grad_f_x"]
        )
    return funs

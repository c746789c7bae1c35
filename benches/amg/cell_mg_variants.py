"""The cell multigrid's algebra in SciPy, with the variants issue 26 asks
about, on the systems `wgsph bench --dump-systems` writes (A, b, row
classes, each row's background cell). "engine" is wgsph's constant
transfer (piecewise-constant particle-to-cell and cell-to-cell transfers,
damped Jacobi, W-cycle, corrections scaled by 1.5); the others smooth the
particle-to-cell prolongator, P = (I - w D^-1 A) P0 with the engine's
w = 0.9 (smoothed aggregation), on the first level or on every level
(there w = 0.67 of each level's Jacobi), change the particles' Jacobi
damping and how often they are corrected from the cells, and/or replace
the particle Jacobi sweep by a Chebyshev polynomial of D^-1 A over
[lmax/10, 1.05 lmax] (lmax by 20 power iterations). The last variant is
what `mg_transfer = "smoothed"` runs. Prints PCG iterations to
|r|/|b| < 1e-6 from zero, the first cell level's stencil width, and the
fine-level operator applies per iteration (what a GPU iteration costs, see
`applies`), for design work: the engine itself is measured by compare.sh.

    python cell_mg_variants.py SYSTEM_STEM [SYSTEM_STEM ...]
"""
import re
import sys

import numpy as np
import scipy.io
import scipy.sparse as sp

def load(stem):
    A = scipy.io.mmread(stem + ".A.mtx").tocsr()
    b = scipy.io.mmread(stem + ".b.mtx").ravel()
    cls = scipy.io.mmread(stem + ".class.mtx").ravel()
    cell = scipy.io.mmread(stem + ".cell.mtx").ravel().astype(int)
    head = open(stem + ".cell.mtx").read().split("\n")[1]
    dims = list(map(int, re.search(r"dims \[([^\]]*)\]", head).group(1).split(",")))
    strides = list(map(int, re.search(r"strides \[([^\]]*)\]", head).group(1).split(",")))
    free = np.flatnonzero(cls >= 2)
    return A[free][:, free].tocsr(), b[free], cell[free], dims, strides

def coords(key, dims, strides, d):
    return np.stack([(key // strides[a]) % dims[a] if strides[a] else 0 * key for a in range(d)], 1)

def agg_matrix(ids):
    u, inv = np.unique(ids, return_inverse=True)
    n = len(ids)
    return sp.csr_matrix((np.ones(n), (np.arange(n), inv)), shape=(n, len(u))), u

def build(A, cell, dims, strides, d, smooth_p0=0.0, smooth_cells=0.0):
    # level 0 particles -> cells (aggregates = occupied cells)
    P, u = agg_matrix(cell)
    c = coords(u, dims, strides, d)
    Ps = [P]
    if smooth_p0:
        Dinv = sp.diags(1 / A.diagonal())
        Ps[0] = (P - smooth_p0 * Dinv @ A @ P).tocsr()
    As = [A, (Ps[0].T @ A @ Ps[0]).tocsr()]
    while As[-1].shape[0] > 16:
        c2 = c // 2
        key = c2[:, 0] * 100000 + (c2[:, 1] if d > 1 else 0) * 1000 + (c2[:, 2] if d > 2 else 0)
        P, u2 = agg_matrix(key)
        _, first = np.unique(key, return_index=True)
        c = c2[first]
        Al = As[-1]
        if smooth_cells:
            Dinv = sp.diags(1 / Al.diagonal())
            P = (P - smooth_cells * Dinv @ Al @ P).tocsr()
        Ps.append(P)
        As.append((P.T @ Al @ P).tocsr())
    return As, Ps

def jacobi(A, b, x, omega, sweeps):
    d = A.diagonal()
    for _ in range(sweeps):
        x = x + omega * (b - A @ x) / d
    return x

def cheb(A, b, x, degree, lmax, ratio):
    # Chebyshev on D^-1 A over [lmax/ratio, lmax]
    d = A.diagonal()
    lmin = lmax / ratio
    theta, delta = (lmax + lmin) / 2, (lmax - lmin) / 2
    sigma = theta / delta
    rho = 1 / sigma
    r = b - A @ x
    dk = r / d / theta
    for k in range(degree):
        x = x + dk
        if k + 1 == degree:
            break
        r = r - A @ dk
        rho_new = 1 / (2 * sigma - rho)
        dk = rho_new * rho * dk + 2 * rho_new / delta * r / d
        rho = rho_new
    return x

def lmax_est(A, it=20):
    d = A.diagonal()
    v = np.random.default_rng(0).standard_normal(A.shape[0])
    for _ in range(it):
        w = (A @ v) / d
        lam = np.linalg.norm(w) / np.linalg.norm(v)
        v = w / np.linalg.norm(w)
    return lam

def cycle(As, Ps, l, b, opts):
    A = As[l]
    if l == len(As) - 1:
        return np.linalg.solve(A.toarray(), b)
    # The particles are corrected `visits0` times, each cell level `visits`
    # times but for the one above the bottom (once).
    if l == 0:
        visits, scale = opts["visits0"], opts["scale0"]
    else:
        visits, scale = (opts["visits"] if l + 2 < len(As) else 1), opts["scale"]
    if l == 0:
        x = smooth0(A, b, np.zeros_like(b), opts)
    else:
        x = jacobi(A, b, np.zeros_like(b), opts["omega"], opts["sweeps"])
    for _ in range(visits):
        r = b - A @ x
        xc = cycle(As, Ps, l + 1, Ps[l].T @ r, opts)
        x = x + scale * (Ps[l] @ xc)
    if l == 0:
        x = smooth0(A, b, x, opts)
    else:
        x = jacobi(A, b, x, opts["omega"], opts["sweeps"])
    return x

def smooth0(A, b, x, opts):
    if opts.get("cheb"):
        return cheb(A, b, x, opts["cheb"], opts["lmax"], opts["ratio"])
    return jacobi(A, b, x, opts["omega0"], 1)

def pcg(A, b, M, tol=1e-6, maxit=500):
    x = np.zeros_like(b); r = b.copy(); z = M(r); p = z.copy(); rz = r @ z
    nb = np.linalg.norm(b)
    for k in range(1, maxit + 1):
        Ap = A @ p; a = rz / (p @ Ap); x += a * p; r -= a * Ap
        if np.linalg.norm(r) / nb < tol:
            return k
        z = M(r); rzn = r @ z; p = z + rzn / rz * p; rz = rzn
    return maxit

def applies(cheb):
    """Fine-level operator applies per PCG iteration with the operator's
    rows against the cells stored (A P, or A P_s for a smoothed
    prolongator), as the engine keeps them: CG's one, the pre-smoother's k
    (its last one the residual the coarse level gets), the post-smoother's
    k - 1 (its first residual, and that between two coarse corrections of
    the particles, come from the stored rows)."""
    k = cheb or 1
    return 2 * k


# name, smoothed P0, smoothed cell transfers, Chebyshev degree (0: Jacobi),
# options beside the engine's defaults (W-cycle on the cells, damping 0.7,
# cell corrections scaled by 1.5, the particles corrected once)
SMOOTHED = {"scale0": 1.0}
VARIANTS = [
    ("engine", False, False, 0, {}),
    ("chebyshev 2", False, False, 2, {}),
    ("chebyshev 3", False, False, 3, {}),
    ("smoothed P0", True, False, 0, SMOOTHED),
    ("smoothed P0 + chebyshev 2", True, False, 2, SMOOTHED),
    ("smoothed all", True, True, 0, {"scale0": 1.0, "scale": 1.0}),
    ("smoothed all + chebyshev 2", True, True, 2, {"scale0": 1.0, "scale": 1.0}),
    ("smoothed P0, particles at 0.9", True, False, 0, {**SMOOTHED, "omega0": 0.9}),
    ("smoothed P0, particles at 0.9, corrected twice, V-cycle", True, False, 0,
     {**SMOOTHED, "omega0": 0.9, "visits0": 2, "visits": 1}),
    ("smoothed P0, particles at 0.9, corrected twice (the engine's)", True, False, 0,
     {**SMOOTHED, "omega0": 0.9, "visits0": 2}),
]


def main():
    print("| system | free rows | variant | iterations | level-1 stencil | applies / iteration | applies / solve |")
    print("|---|---|---|---|---|---|---|")
    for stem in sys.argv[1:]:
        d = 3 if "_3d_" in stem else 2
        A, b, cell, dims, strides = load(stem)
        lmax = lmax_est(A)
        w = 0.9
        for name, sp0, spc, degree, extra in VARIANTS:
            opts = dict(visits=2, visits0=1, omega=0.7, omega0=0.7, sweeps=2, scale=1.5, scale0=1.5,
                        lmax=1.05 * lmax, ratio=10, cheb=degree)
            opts.update(extra)
            As, Ps = build(A, cell, dims, strides, d, w if sp0 else 0.0, 0.67 if spc else 0.0)
            it = pcg(A, b, lambda r: cycle(As, Ps, 0, r, opts))
            per = applies(degree)
            width = As[1].nnz / As[1].shape[0]
            print(f"| {stem.split('/')[-1]} | {A.shape[0]} | {name} | {it} | {width:.1f} | {per} | {it * per} |")


if __name__ == "__main__":
    main()

"""PyAMG beside wgsph on the same pressure systems.

Reads the systems `wgsph bench --filter solver --dump-systems DIR` wrote
(Matrix Market: A, b, row classes) and the engine's rows from its JSON
report, solves each system's free rows (class >= 2; fixed rows are
identities) from zero to |b - A x| / |b| < tol with PyAMG smoothed
aggregation + CG, Ruge-Stueben + CG and Jacobi-PCG (SciPy), every true
residual recomputed in f64, and prints one markdown table.

    python pyamg_table.py DIR REPORT.json [--tol 1e-6]
"""
import argparse
import json
import pathlib
import time

import numpy as np
import pyamg
import scipy.io
import scipy.sparse.linalg as sla


def free_system(stem):
    a = scipy.io.mmread(f"{stem}.A.mtx").tocsr()
    b = scipy.io.mmread(f"{stem}.b.mtx").ravel()
    cls = scipy.io.mmread(f"{stem}.class.mtx").ravel()
    free = np.flatnonzero(cls >= 2)
    return a[free][:, free].tocsr(), b[free]


def true_residual(a, b, x):
    return np.linalg.norm(b - a @ x) / np.linalg.norm(b)


def amg(a, b, tol, solver):
    t0 = time.perf_counter()
    ml = solver(a)
    setup = time.perf_counter() - t0
    res = []
    t0 = time.perf_counter()
    x = ml.solve(b, tol=tol, accel="cg", maxiter=1000, residuals=res)
    return len(res) - 1, true_residual(a, b, x), setup + time.perf_counter() - t0


def jacobi_pcg(a, b, tol):
    d = a.diagonal()
    m = sla.LinearOperator(a.shape, matvec=lambda r: r / d)
    count = [0]

    def tick(_):
        count[0] += 1

    t0 = time.perf_counter()
    x, _ = sla.cg(a, b, rtol=tol, atol=0.0, maxiter=5000, M=m, callback=tick)
    return count[0], true_residual(a, b, x), time.perf_counter() - t0


def engine_rows(report):
    """(dim, particles) -> {name: (iterations, true residual, ms)} of the Shao-Lo rows with exact counts."""
    rows = {}
    for r in json.load(open(report))["solvers"]:
        if r["laplacian"] == "shao-lo" and r["solver"] == "cg" and r["check_every"] == 1:
            name = r["preconditioner"] + ("" if r["cycle"] == "-" else f" ({r['cycle']})")
            if r.get("transfer") == "smoothed":
                name += " smoothed"
            rows.setdefault((r["dim"], r["particles"]), {})[name] = (r["iterations"], r["true_residual"], r["ms"])
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("report")
    ap.add_argument("--tol", type=float, default=1e-6)
    args = ap.parse_args()
    engine = engine_rows(args.report)
    stems = sorted(pathlib.Path(args.dir).glob("dam_break_*.A.mtx"), key=lambda p: tuple(map(int, p.name[10:-6].split("d_"))))
    print("| dim | rows | free rows | wgsph MG-PCG (W, smoothed) | wgsph MG-PCG (W) | wgsph MG-PCG (V) | wgsph Jacobi-PCG | PyAMG SA + CG | PyAMG RS + CG | SciPy Jacobi-PCG |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for path in stems:
        stem = str(path)[: -len(".A.mtx")]
        dim, rows = map(int, path.name[len("dam_break_"):-len(".A.mtx")].split("d_"))
        a, b = free_system(stem)
        ours = engine.get((dim, rows), {})

        def cell(name):
            if name not in ours:
                return "-"
            it, res, ms = ours[name]
            return f"{it} ({res:.1e}, {ms / 1e3:.2f} s)"

        sa = amg(a, b, args.tol, lambda m: pyamg.smoothed_aggregation_solver(m, symmetry="symmetric"))
        rs = amg(a, b, args.tol, pyamg.ruge_stuben_solver)
        jac = jacobi_pcg(a, b, args.tol)
        theirs = [f"{it} ({res:.1e}, {s:.2f} s)" for it, res, s in (sa, rs, jac)]
        print(f"| {dim}D | {rows} | {a.shape[0]} | {cell('mg (w) smoothed')} | {cell('mg (w)')} | {cell('mg (v)')} | {cell('jacobi')} | " + " | ".join(theirs) + " |")


if __name__ == "__main__":
    main()

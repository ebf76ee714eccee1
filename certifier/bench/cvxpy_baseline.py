#!/usr/bin/env python3
"""The independent baseline of `certifier_node bench` (issue 13): the direct SOS margin
program a user would write with cvxpy and solve with SCS.

Reads on stdin the JSON `certifier_node bench` writes (the matrix coefficients F_alpha of
L_hat(theta) = M^T L(theta) M, dense, with the orthonormal M for lambda_2 or the grounded E
for lambda_min(L_g), and Omega's constraint polynomials), builds

    maximise gamma  s.t.  L_hat(theta) - gamma I - sum_i R_i s_i(theta) = Phi(S),
                          S >= 0 (basis (1, theta_1, .., theta_r)), R_i >= 0 constant,

i.e. the degree-1 S-lemma with dense blocks, and prints one JSON line: the bound, SCS's
status, SCS's own solve time and the wall clock of compile + solve. Usage (JSON on stdin):
    python3 cvxpy_baseline.py [EPS]        (SCS eps_abs = eps_rel, default 1e-6)
Weights of degree > 1 or constraints of degree > 2 are refused (the ring family has neither).
"""
import json
import sys
import time

import cvxpy as cp
import numpy as np


def main():
    data = json.load(sys.stdin)
    n, r = data["dim"], data["nvars"]
    coef = {tuple(m): np.array(a, dtype=float) for m, a in data["matrix"]}
    if any(sum(m) > 1 for m in coef):
        sys.exit("cvxpy_baseline: weights of degree > 1 are not supported")
    cons_polys = [{tuple(m): c for m, c in p} for p in data["constraints"]]
    if any(sum(m) > 2 for p in cons_polys for m in p):
        sys.exit("cvxpy_baseline: constraints of degree > 2 are not supported")
    zero = (0,) * r

    def unit(k, j=None):
        e = [0] * r
        e[k] += 1
        if j is not None:
            e[j] += 1
        return tuple(e)

    gamma = cp.Variable()
    rs = [cp.Variable((n, n), PSD=True) for _ in cons_polys]
    s = cp.Variable(((r + 1) * n, (r + 1) * n), PSD=True)

    def blk(i, j):
        return s[i * n:(i + 1) * n, j * n:(j + 1) * n]

    def rhs(m):
        out = coef.get(m, np.zeros((n, n)))
        for rk, p in zip(rs, cons_polys):
            if m in p:
                out = out - p[m] * rk
        return out

    eqs = [blk(0, 0) == rhs(zero) - gamma * np.eye(n)]
    for k in range(r):
        eqs.append(blk(0, k + 1) + blk(k + 1, 0) == rhs(unit(k)))
        eqs.append(blk(k + 1, k + 1) == rhs(unit(k, k)))
        for j in range(k + 1, r):
            eqs.append(blk(k + 1, j + 1) + blk(j + 1, k + 1) == rhs(unit(k, j)))
    problem = cp.Problem(cp.Maximize(gamma), eqs)
    t0 = time.perf_counter()
    eps = float(sys.argv[1]) if len(sys.argv) > 1 else 1e-6
    problem.solve(solver=cp.SCS, eps_abs=eps, eps_rel=eps, max_iters=100000)
    total = time.perf_counter() - t0
    stats = problem.solver_stats
    print(json.dumps({
        "bound": None if gamma.value is None else float(gamma.value),
        "status": problem.status,
        "solve_seconds": stats.solve_time,
        "total_seconds": total,
        "iterations": stats.num_iters,
    }))


if __name__ == "__main__":
    main()

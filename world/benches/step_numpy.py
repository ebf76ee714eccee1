"""The same in-process step as formation_world's engine, written as plain numpy: the baseline of
`cargo bench -p formation_world --bench step_cost`, which runs this script beside the Rust engine.

One step: every agent's input u_i of (16) (barrier gradients of (13), (14) with the analytic
factors of formation_agent::barrier, consensus terms weighted by G_ij), the exact zero-order-hold
integration of (1), the hysteresis of Fig. 2 (new edges weigh 1), then the metrics observed
after it (minimum distance, collision-barrier switch-ons, formation error, W of (17), and the
restricted smallest Laplacian eigenvalue after a step that changed the edge set). The
straightforward vectorised way: N x N arrays for every pair, a dense eigenvalue solve.

Usage: python step_numpy.py WORLD.json STEPS  (WORLD.json written by the bench: the state at
t0, the edges with their weights, E^f and the parameters). Prints one JSON line: us per step
(median of 3 runs) and the final positions, which the bench compares with its own.
"""

import json
import sys
import time

import numpy as np


def load(path):
    with open(path) as f:
        w = json.load(f)
    n, dim = w["n"], w["dim"]
    x = np.array(w["positions"], dtype=float).reshape(n, dim)
    v = np.array(w["velocities"], dtype=float).reshape(n, dim)
    tau = np.array(w["offsets"], dtype=float).reshape(n, dim)
    g = np.zeros((n, n))
    e = np.zeros((n, n), dtype=bool)
    for i, j, wt in w["edges"]:
        g[i, j] = g[j, i] = wt
        e[i, j] = e[j, i] = True
    f = np.zeros((n, n), dtype=bool)
    for i, j in w["formation"]:
        f[i, j] = f[j, i] = True
    return w, x, v, tau, g, e, f


def pair_norm(a):
    return np.sqrt((a * a).sum(axis=2))


def restricted_min_eigenvalue(g):
    n = g.shape[0]
    lap = np.diag(g.sum(axis=1)) - g
    shift = 1.0 + 2.0 * np.abs(lap).sum(axis=1).max()
    return np.linalg.eigvalsh(lap + shift / n).min()


class Run:
    def __init__(self, w, x, v, tau, g, e, f):
        self.p = w
        self.x, self.v, self.tau, self.g, self.e, self.f = x.copy(), v.copy(), tau, g.copy(), e.copy(), f
        self.dtau = tau[:, None, :] - tau[None, :, :]
        self.t = pair_norm(self.dtau)
        self.upper = np.triu(np.ones_like(e), 1)
        self.active = np.zeros_like(e)
        self.min_distance = np.inf
        self.activations = 0
        self.lam = restricted_min_eigenvalue(self.g)
        self.w_max = 0.0

    def inputs(self):
        p = self.p
        dx = self.x[:, None, :] - self.x[None, :, :]
        dy = dx - self.dtau
        drho = self.v[:, None, :] - self.v[None, :, :]
        d, y = pair_norm(dx), pair_norm(dy)
        with np.errstate(divide="ignore", invalid="ignore"):
            rhat = p["r_s"] - self.t
            a = rhat + rhat * rhat / p["mu1"]
            ke = (2.0 * a - y) / ((a - y) * (a - y))
            b = (p["d_s"] - self.t) ** 2 / p["mu2"] - p["d_s"]
            kc = (d - self.t) * (d + 2.0 * b + self.t) / ((d + b) * (d + b)) / d
        ky = self.g + np.where(self.f & self.e, ke, 0.0)
        kx = np.where(self.e & (d < p["r_z"]), kc, 0.0)
        return -((ky[:, :, None] * dy).sum(1) + (kx[:, :, None] * dx).sum(1)
                 + (self.g[:, :, None] * drho).sum(1))

    def step(self):
        p, dt = self.p, self.p["dt"]
        u = self.inputs()
        self.x += self.v * dt + u * (0.5 * dt * dt)
        self.v += u * dt
        dx = self.x[:, None, :] - self.x[None, :, :]
        d = pair_norm(dx)
        off_diagonal = ~np.eye(len(d), dtype=bool)
        removed = self.e & (d >= p["r_s"])
        added = ~self.e & (d < p["r_s"] - p["epsilon"]) & off_diagonal
        self.e = (self.e & ~removed) | added
        self.g = np.where(removed, 0.0, np.where(added, 1.0, self.g))
        self.observe(d, dx, removed.any() or added.any())

    def observe(self, d, dx, changed):
        p = self.p
        self.min_distance = min(self.min_distance, d[self.upper].min())
        active = self.e & (d < p["r_z"]) & self.upper
        self.activations += int((active & ~self.active).sum())
        self.active = active
        y = pair_norm(dx - self.dtau)
        self.formation_error = np.where(self.f, y, 0.0).max()
        linked = self.e & self.upper
        with np.errstate(divide="ignore", invalid="ignore"):
            rhat = p["r_s"] - self.t
            a = rhat + rhat * rhat / p["mu1"]
            psi_e = y * y / (a - y)
            b = (p["d_s"] - self.t) ** 2 / p["mu2"] - p["d_s"]
            psi_c = (d - self.t) ** 2 / (d + b)
        energy = (np.where(linked & self.f, psi_e, 0.0).sum()
                  + np.where(linked & (d < p["r_z"]), psi_c, 0.0).sum()
                  + 0.5 * (np.where(linked, self.g, 0.0) * y * y).sum()
                  + 0.5 * (self.v * self.v).sum())
        self.w_max = max(self.w_max, energy)
        if changed:
            self.lam = min(self.lam, restricted_min_eigenvalue(self.g))


def main():
    state = load(sys.argv[1])
    steps = int(sys.argv[2])
    times, final = [], None
    for _ in range(3):
        run = Run(*state)
        start = time.perf_counter()
        for _ in range(steps):
            run.step()
        times.append((time.perf_counter() - start) * 1e6 / steps)
        final = run.x
    times.sort()
    print(json.dumps({"us_per_step": times[1], "positions": final.ravel().tolist()}))


if __name__ == "__main__":
    main()

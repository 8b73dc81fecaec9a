"""Independent simulators for soundness tests: highway-env's own ``Vehicle`` (euler) and
``scipy.integrate.solve_ivp`` at rtol 1e-10 (continuous)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from reach import BicycleParams, Flowpipe, Interval, Zonotope


def sample_cases(
    initial: Zonotope, inputs: Interval, periods: int, n: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` (initial state, input sequence) pairs: every vertex of the initial factor box with
    every constant bang-bang input, then vertices / uniform factors with bang-bang or uniform
    inputs per period. Returns X0 (n, 4) and U (n, periods, 2)."""
    rng = np.random.default_rng(seed)
    c, G = initial.center, initial.generators
    p = G.shape[1]
    signs = (
        np.array(list(itertools.product((-1.0, 1.0), repeat=p))) if p <= 8 else rng.choice([-1.0, 1.0], size=(256, p))
    )
    verts = c + signs @ G.T
    corners = inputs.vertices()
    X0, U = [], []
    for v in verts:
        for u in corners:
            X0.append(v)
            U.append(np.tile(u, (periods, 1)))
    while len(X0) < n:
        if rng.random() < 0.6:
            X0.append(verts[rng.integers(len(verts))])
        else:
            X0.append(c + G @ rng.uniform(-1, 1, size=p))
        if rng.random() < 0.7:
            U.append(corners[rng.integers(len(corners), size=periods)])
        else:
            U.append(rng.uniform(inputs.lower, inputs.upper, size=(periods, 2)))
    return np.array(X0[:n]), np.array(U[:n])


def run_highway_env(X0: np.ndarray, U: np.ndarray, substeps: int, dt: float, params: BicycleParams) -> np.ndarray:
    """States at every sub-step, by highway-env's ``Vehicle.step`` (road=None): (n, K+1, 4)."""
    from highway_env.vehicle.kinematics import Vehicle

    n, periods, _ = U.shape
    out = np.empty((n, periods * substeps + 1, 4))
    for i in range(n):
        v = Vehicle(None, [float(X0[i, 0]), float(X0[i, 1])], float(X0[i, 2]), float(X0[i, 3]))
        v.LENGTH = params.length_m
        v.MIN_SPEED, v.MAX_SPEED = params.min_speed_mps, params.max_speed_mps
        out[i, 0] = X0[i]
        k = 1
        for a, d in U[i]:
            # what ContinuousAction.act does each policy period (steering already in range)
            v.act(
                {
                    "acceleration": float(a),
                    "steering": float(np.clip(d, -params.steering_max_rad, params.steering_max_rad)),
                }
            )
            for _ in range(substeps):
                v.step(dt)
                out[i, k] = (v.position[0], v.position[1], v.heading, v.speed)
                k += 1
    return out


@dataclass
class OdeRun:
    states: np.ndarray  # (n, K+1, 4) at sub-step times
    inner: np.ndarray  # (n, K, m, 4) at interior times of each sub-interval
    inner_fracs: np.ndarray


def run_ode(
    X0: np.ndarray, U: np.ndarray, substeps: int, dt: float, params: BicycleParams, fracs=(0.2, 0.5, 0.8)
) -> OdeRun:
    """The held-input ODE, all trajectories stacked in one system, solved per period."""
    n, periods, _ = U.shape
    lr = params.lr_m
    K = periods * substeps
    states = np.empty((n, K + 1, 4))
    inner = np.empty((n, K, len(fracs), 4))
    states[:, 0] = X0
    cur = X0.copy()
    for k in range(periods):
        a = U[:, k, 0]
        d = np.clip(U[:, k, 1], -params.steering_max_rad, params.steering_max_rad)
        beta = np.arctan(0.5 * np.tan(d))
        sb = np.sin(beta)

        def rhs(t: float, z: np.ndarray, a: np.ndarray = a, beta: np.ndarray = beta, sb: np.ndarray = sb) -> np.ndarray:
            s = z.reshape(n, 4)
            th = s[:, 2] + beta
            out = np.empty_like(s)
            out[:, 0] = s[:, 3] * np.cos(th)
            out[:, 1] = s[:, 3] * np.sin(th)
            out[:, 2] = s[:, 3] * sb / lr
            out[:, 3] = a
            return out.ravel()

        T = dt * substeps
        sol = solve_ivp(rhs, (0.0, T), cur.ravel(), method="DOP853", rtol=1e-10, atol=1e-10, dense_output=True)
        for j in range(substeps):
            states[:, k * substeps + j + 1] = sol.sol((j + 1) * dt).reshape(n, 4)
            for q, f in enumerate(fracs):
                inner[:, k * substeps + j, q] = sol.sol((j + f) * dt).reshape(n, 4)
        cur = states[:, (k + 1) * substeps].copy()
    return OdeRun(states=states, inner=inner, inner_fracs=np.array(fracs))


def count_escapes(fp: Flowpipe, X0: np.ndarray, U: np.ndarray, *, tol: float | None = None) -> dict[str, int]:
    """Escapes of independent trajectories from the step sets and the interval sets."""
    dt = fp.dt_s
    if fp.integration == "euler":
        traj = run_highway_env(X0, U, fp.substeps, dt, fp.params)
        t = 1e-9 if tol is None else tol
        step_esc = sum(int((~fp.step_sets[j].contains_points(traj[:, j], tol=t)).sum()) for j in range(traj.shape[1]))
        int_esc = 0
        for j in range(traj.shape[1] - 1):
            for f in (0.25, 0.5, 0.75):
                pts = traj[:, j] + f * (traj[:, j + 1] - traj[:, j])
                int_esc += int((~fp.interval_sets[j].contains_points(pts, tol=t)).sum())
        return {"step": step_esc, "interval": int_esc, "points": int(traj.shape[0] * traj.shape[1])}
    run = run_ode(X0, U, fp.substeps, dt, fp.params)
    t = 1e-7 if tol is None else tol
    step_esc = sum(
        int((~fp.step_sets[j].contains_points(run.states[:, j], tol=t)).sum()) for j in range(run.states.shape[1])
    )
    int_esc = 0
    for j in range(run.inner.shape[1]):
        pts = np.vstack(
            [run.states[:, j], run.states[:, j + 1]] + [run.inner[:, j, q] for q in range(run.inner.shape[2])]
        )
        int_esc += int((~fp.interval_sets[j].contains_points(pts, tol=t)).sum())
    return {"step": step_esc, "interval": int_esc, "points": int(run.states.shape[0] * run.states.shape[1])}


__all__ = ["sample_cases", "run_highway_env", "run_ode", "count_escapes", "math"]

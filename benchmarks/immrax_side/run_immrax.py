#!/usr/bin/env python
# ruff: noqa: E402 (jax is configured before the imports that read its config)
"""The immrax side of benchmarks/immrax_vehicle.py (runs in a Python with immrax and JAX): closed-loop
"vehicle + 4-100-100-2 ReLU NN" reachability.

Usage:  /work/immrax-venv/bin/python run_immrax.py NET.npz [--partitions 1,16] [--x64]
        [--settings example_euler,example_tsit5,zoh_tsit5] [--zoh-substeps 10] [--mc 2000]

NET.npz: keys W1 b1 W2 b2 W3 b3, torch Linear convention (W: (out, in), y = W x + b),
ReLU after layers 1 and 2, none after layer 3.  Prints ONE JSON object on stdout
(everything else goes to stderr).

Settings
  example_euler : immrax's own vehicle example: NNCEmbeddingSystem(crown, local, local),
                  continuous NN composition u = N(x(t)), embedding integrated by diffrax
                  Euler with dt = 0.125 (one Euler step per control period).
  example_tsit5 : same embedding system, diffrax Tsit5 with fixed dt = 0.125; the NN/CROWN is
                  re-evaluated at every Runge-Kutta stage (control NOT held over the step).
  zoh_tsit5     : sampled-data / zero-order-hold semantics built from immrax pieces: at t_k
                  U_k = CROWN(N)([x_k]) (interval), then the open-loop mixed-Jacobian embedding
                  (irx.mjacemb) with u in U_k held constant is integrated over [t_k, t_k+dt]
                  with Tsit5 and `--zoh-substeps` fixed sub-steps.
Partitioning: irx.utils.get_partitions_ut(x0, N) -> floor(N**(1/4))**4 uniform sub-boxes,
each propagated independently (vmap) over the whole horizon; reported bounds = hull.
"""
import argparse
import contextlib
import json
import os
import sys
import tempfile
import time

ap = argparse.ArgumentParser()
ap.add_argument("net")
ap.add_argument("--partitions", default="1,16")
ap.add_argument("--settings", default="example_euler,example_tsit5,zoh_tsit5")
ap.add_argument("--zoh-substeps", type=int, default=10)
ap.add_argument("--mc", type=int, default=2000, help="Monte-Carlo ZOH samples for containment check (0=off)")
ap.add_argument(
    "--halfwidth", default="0.1,0.1,0.01,0.01", help="x0 half-widths (immrax example itself uses 0.05,0.05,0.01,0.01)"
)
ap.add_argument("--x64", action="store_true", help="jax_enable_x64 (immrax default is float32)")
args = ap.parse_args()

import jax

if args.x64:
    jax.config.update("jax_enable_x64", True)
import importlib.metadata as md

import diffrax
import equinox as eqx
import jax.numpy as jnp
import numpy as np
from immutabledict import immutabledict

with contextlib.redirect_stdout(sys.stderr):
    import immrax as irx
    from immrax.utils import get_partitions_ut

DT, NSTEPS = 0.125, 12
T_END = DT * NSTEPS
X0_C = np.array([8.0, 7.0, -2 * np.pi / 3, 2.0])
X0_R = np.array([float(v) for v in args.halfwidth.split(",")])


# ---------------------------------------------------------------- system + network
class Vehicle(irx.OpenLoopSystem):
    def __init__(self):
        self.evolution = "continuous"
        self.xlen = 4

    def f(self, t, x, u, w):
        px, py, psi, v = x.ravel()
        u1, u2 = u.ravel()
        beta = jnp.arctan(jnp.tan(u2) / 2)
        return jnp.array([v * jnp.cos(psi + beta), v * jnp.sin(psi + beta), v * jnp.sin(beta), u1])


def load_net(path):
    d = np.load(path)
    Ws = [np.asarray(d[f"W{i}"], dtype=np.float64) for i in (1, 2, 3)]
    bs = [np.asarray(d[f"b{i}"], dtype=np.float64) for i in (1, 2, 3)]
    tmp = tempfile.mkdtemp(prefix="immrax_net_")
    with open(os.path.join(tmp, "arch.txt"), "w") as f:
        f.write(f"{Ws[0].shape[1]} {Ws[0].shape[0]} relu {Ws[1].shape[0]} relu {Ws[2].shape[0]}")
    with contextlib.redirect_stdout(sys.stderr):
        net = irx.NeuralNetwork(tmp, load=False)
    lin = [i for i, l in enumerate(net.seq) if isinstance(l, eqx.nn.Linear)]
    seq = net.seq
    for j, i in enumerate(lin):
        seq = eqx.tree_at(lambda s, i=i: s[i].weight, seq, jnp.asarray(Ws[j]))
        seq = eqx.tree_at(lambda s, i=i: s[i].bias, seq, jnp.asarray(bs[j]))
    net = eqx.tree_at(lambda n: n.seq, net, seq)
    return net, Ws, bs


olsys = Vehicle()
net, Ws_np, bs_np = load_net(args.net)
clsys = irx.NNCSystem(olsys, net)
x0 = irx.icentpert(X0_C, X0_R)
w = irx.icentpert([0.0], 0.0)


def w_map(t, x):
    return w


# ---------------------------------------------------------------- settings
clembsys = irx.NNCEmbeddingSystem(clsys, "crown", "local", "local")
PERMS = irx.standard_permutation(1 + 4 + 2 + 1)
CORNERS = irx.two_corners(1 + 4 + 2 + 1)


def make_example(solver):
    def traj(xut):
        tr = clembsys.compute_trajectory(
            0.0, T_END, xut, (w_map,), DT,
            f_kwargs=immutabledict({"corners": CORNERS, "permutations": PERMS}),
            solver=solver,
        )
        return tr.ts, tr.ys

    return jax.jit(jax.vmap(traj))


olemb = irx.mjacemb(olsys)
crown_fn = irx.crown(net)


def make_zoh(nsub):
    def step(xut, k):
        ix = irx.ut2i(xut)
        U = crown_fn(ix)(ix)  # interval bound of N over the box at the sampling instant

        def vf(t, y, a):
            return olemb.E(t, y, a, w)  # control interval held constant over the step

        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vf), diffrax.Tsit5(), k * DT, (k + 1) * DT, DT / nsub, xut,
            args=U, saveat=diffrax.SaveAt(t1=True),
            stepsize_controller=diffrax.ConstantStepSize(), max_steps=nsub + 2,
        )
        x1 = sol.ys[-1]
        return x1, x1

    def traj(xut):
        _, ys = jax.lax.scan(step, xut, jnp.arange(NSTEPS))
        ys = jnp.vstack((xut[None], ys))
        return jnp.arange(NSTEPS + 1) * DT, ys

    return jax.jit(jax.vmap(traj))


def per_step_bounds(ts, ys):
    """ts: (P, K), ys: (P, K, 8) -> (13, 4) lower, (13, 4) upper; hull over partitions."""
    ts = np.asarray(ts[0])
    ys = np.asarray(ys)
    out = []
    for k in range(NSTEPS + 1):
        idx = np.where(np.isfinite(ts) & (np.abs(ts - k * DT) < 1e-6))[0]
        if len(idx) == 0:
            raise RuntimeError(f"no saved state at t={k*DT}; ts={ts[np.isfinite(ts)]}")
        out.append(ys[:, idx[0], :])
    out = np.stack(out)  # (13, P, 8)
    return out[:, :, :4].min(axis=1), out[:, :, 4:].max(axis=1)


# ---------------------------------------------------------------- Monte-Carlo ZOH reference (float64 numpy)
def nn_np(x):
    h = np.maximum(x @ Ws_np[0].T + bs_np[0], 0)
    h = np.maximum(h @ Ws_np[1].T + bs_np[1], 0)
    return h @ Ws_np[2].T + bs_np[2]


def f_np(x, u):
    beta = np.arctan(np.tan(u[:, 1]) / 2)
    return np.stack([x[:, 3] * np.cos(x[:, 2] + beta), x[:, 3] * np.sin(x[:, 2] + beta),
                     x[:, 3] * np.sin(beta), u[:, 0]], axis=1)


def mc_zoh(n, sub=200, seed=0):
    rng = np.random.default_rng(seed)
    verts = np.array(np.meshgrid(*[[-1, 1]] * 4)).reshape(4, -1).T
    x = X0_C + X0_R * np.vstack([verts, rng.uniform(-1, 1, (n, 4))])
    traj = [x.copy()]
    h = DT / sub
    for _ in range(NSTEPS):
        u = nn_np(x)  # evaluated once at the sampling instant, held over the step
        for _ in range(sub):
            k1 = f_np(x, u)
            k2 = f_np(x + h / 2 * k1, u)
            k3 = f_np(x + h / 2 * k2, u)
            k4 = f_np(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        traj.append(x.copy())
    return np.stack(traj)  # (13, S, 4)


# ---------------------------------------------------------------- run
def run(fn, x0s):
    t0 = time.perf_counter()
    ts, ys = fn(x0s)
    jax.block_until_ready(ys)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    ts, ys = fn(x0s)
    jax.block_until_ready(ys)
    warm = time.perf_counter() - t0
    return ts, ys, first, warm


mc = mc_zoh(args.mc) if args.mc > 0 else None
x0_ut = irx.i2ut(x0)
result = {
    "immrax_version": md.version("immrax"), "jax_version": jax.__version__,
    "diffrax_version": md.version("diffrax"), "backend": jax.default_backend(),
    "dtype": str(jnp.asarray(1.0).dtype), "net": os.path.abspath(args.net),
    "dt": DT, "steps": NSTEPS, "x0_center": X0_C.tolist(), "x0_halfwidth": X0_R.tolist(),
    "mc_zoh_reference": None if mc is None else {
        "samples": int(mc.shape[1]), "integrator": "numpy float64 RK4, 200 substeps/step, u=N(x_k) held",
        "final_lower": mc[-1].min(0).tolist(), "final_upper": mc[-1].max(0).tolist()},
    "results": {},
}
INTEGRATOR = {
    "example_euler": (
        "immrax NNCEmbeddingSystem(crown,local,local) + diffrax Euler, dt=0.125; "
        "NN re-bounded at each Euler step start (x-box of step start)"
    ),
    "example_tsit5": (
        "immrax NNCEmbeddingSystem(crown,local,local) + diffrax Tsit5, fixed dt=0.125; "
        "NN re-bounded at every RK stage (continuous composition)"
    ),
    "zoh_tsit5": f"CROWN(N)([x_k]) held + irx.mjacemb(open-loop) + diffrax Tsit5, fixed dt=0.125/{args.zoh_substeps}",
}
for setting in [s for s in args.settings.split(",") if s]:
    for N in [int(p) for p in args.partitions.split(",") if p]:
        key = f"{setting}_P{N}"
        try:
            x0s = get_partitions_ut(x0_ut, N)
            fn = {"example_euler": lambda: make_example("euler"),
                  "example_tsit5": lambda: make_example("tsit5"),
                  "zoh_tsit5": lambda: make_zoh(args.zoh_substeps)}[setting]()
            ts, ys, first, warm = run(fn, x0s)
            lo, hi = per_step_bounds(ts, ys)
            r = {"integrator": INTEGRATOR[setting], "partitions": int(x0s.shape[0]),
                 "final_lower": lo[-1].tolist(), "final_upper": hi[-1].tolist(),
                 "final_width": (hi[-1] - lo[-1]).tolist(),
                 "lower_per_step": lo.tolist(), "upper_per_step": hi.tolist(),
                 "first_call_s": first, "warm_call_s": warm, "warm_per_step_s": warm / NSTEPS,
                 "finite": bool(np.isfinite(lo).all() and np.isfinite(hi).all())}
            if mc is not None:
                viol = np.maximum(lo[:, None, :] - mc, 0) + np.maximum(mc - hi[:, None, :], 0)
                viol = np.where(np.isfinite(viol), viol, np.inf)  # NaN bounds count as violation
                vstep = viol.reshape(NSTEPS + 1, -1).max(1)
                bad = np.where(vstep > 1e-5)[0]  # 1e-5 tolerance: float32 rounding of the x0 box
                r["mc_zoh_contained"] = bool(len(bad) == 0)
                r["mc_zoh_max_violation_per_step"] = [float(v) for v in vstep]
                r["mc_zoh_first_violating_step"] = int(bad[0]) if len(bad) else None
        except Exception as e:  # keep going, report honestly
            r = {"error": f"{type(e).__name__}: {e}"[:2000]}
        result["results"][key] = r
        print(f"[done] {key}", file=sys.stderr)

print(json.dumps(result))

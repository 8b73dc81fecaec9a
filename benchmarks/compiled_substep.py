"""What compiling the reach's hot loop would buy: the Euler sub-step of
``reach.solve.substep._euler_substep`` (its common path: the speed set inside the speed
limits, no saturation) written once more for numba, timed against the Python one on the
sub-steps of real decisions, with their outputs compared.

    pip install numba   # not a dependency of the project: this benchmark asks whether it should be
    python benchmarks/compiled_substep.py [--decisions 40] [--repeat 200] [--json PATH]

The sub-steps are recorded from ``--decisions`` decisions of the monitor (ppo-shield as AC,
k = 1, density 1.5, seed 0); each is replayed ``--repeat`` times by both. Reported: the
median time per sub-step of each, their ratio, the largest difference of the outputs, the share
of the decision time spent in sub-steps (timed around each call), and the median decision time
that share projects with every sub-step compiled (the rest of a decision unchanged; the
saturating sub-steps, not ported, counted at the compiled speed: an optimistic projection).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from reach.solve import substep
from rta import closed_loop
from rta.controllers import ActuatorLimits, OrcaDrive
from rta.highway import make_env
from rta.monitor import RuntimeMonitor
from rta.registry import make

try:
    import numba
except ImportError:  # pragma: no cover - the benchmark's own question
    numba = None


def _kernel():
    """The numba version of the sub-step's non-saturating path (same operations, same order):
    the project's own interval functions compiled as they are, the sub-step's array work written
    as loops."""
    njit = numba.njit(cache=False, fastmath=False)
    from reach import interval_arith as ia

    icos_t, isin_t, imul_t, iabs_max = njit(ia.icos), njit(ia.isin), njit(ia.imul), njit(ia.iabs_max)
    nhq_t = njit(substep._neg_half_q)

    @njit
    def icos(lo, hi):
        return icos_t((lo, hi))

    @njit
    def isin(lo, hi):
        return isin_t((lo, hi))

    @njit
    def imul(a0, a1, b0, b1):
        return imul_t((a0, a1), (b0, b1))

    @njit
    def nhq(lo, hi, q):
        return nhq_t((lo, hi), q)

    @njit
    def step(c, G, dt, lr, rel, absm):
        x, y, psi, v, a, b = c[0], c[1], c[2], c[3], c[4], c[5]
        th = psi + b
        cth, sth = math.cos(th), math.sin(th)
        sb, cb = math.sin(b), math.cos(b)
        p0 = G.shape[1]
        r = np.zeros(6)
        for i in range(6):
            for j in range(p0):
                r[i] += abs(G[i, j])
        rth = 0.0
        for j in range(p0):
            rth += abs(G[2, j] + G[5, j])
        rv, rb = r[3], r[5]
        cn = c.copy()
        cn[0] = x + dt * v * cth
        cn[1] = y + dt * v * sth
        cn[2] = psi + dt * v * sb / lr
        cn[3] = v + dt * a
        Gn = np.zeros((6, p0 + 5))
        for j in range(p0):
            gth = G[2, j] + G[5, j]
            for i in range(6):
                Gn[i, j] = G[i, j]
            Gn[0, j] += dt * (-v * sth * gth + cth * G[3, j])
            Gn[1, j] += dt * (v * cth * gth + sth * G[3, j])
            Gn[2, j] += (dt / lr) * (sb * G[3, j] + v * cb * G[5, j])
            Gn[3, j] += dt * G[4, j]
        s_lo, s_hi = isin(th - rth, th + rth)
        c_lo, c_hi = icos(th - rth, th + rth)
        v_lo, v_hi = v - rv, v + rv
        P, Q = rv * rth, rth * rth
        t1 = iabs_max((s_lo, s_hi)) * P
        m_lo, m_hi = imul(v_lo, v_hi, c_lo, c_hi)
        t2 = nhq(m_lo, m_hi, Q)
        rx = (dt * (t2[0] - t1), dt * (t2[1] + t1))
        t1 = iabs_max((c_lo, c_hi)) * P
        m_lo, m_hi = imul(v_lo, v_hi, s_lo, s_hi)
        t2 = nhq(m_lo, m_hi, Q)
        ry = (dt * (t2[0] - t1), dt * (t2[1] + t1))
        R3 = rth * Q
        mvs = imul(v_lo, v_hi, s_lo, s_hi)
        cub_x = 0.5 * iabs_max((c_lo, c_hi)) * rv * Q + iabs_max(mvs) * R3 / 6.0
        qx = nhq(v * cth, v * cth, Q)
        rx2 = (dt * (qx[0] - abs(sth) * P - cub_x), dt * (qx[1] + abs(sth) * P + cub_x))
        mvc = imul(v_lo, v_hi, c_lo, c_hi)
        cub_y = 0.5 * iabs_max((s_lo, s_hi)) * rv * Q + iabs_max(mvc) * R3 / 6.0
        qy = nhq(v * sth, v * sth, Q)
        ry2 = (dt * (qy[0] - abs(cth) * P - cub_y), dt * (qy[1] + abs(cth) * P + cub_y))
        rx = (max(rx[0], rx2[0]), min(rx[1], rx2[1]))
        ry = (max(ry[0], ry2[0]), min(ry[1], ry2[1]))
        cb_lo, cb_hi = icos(b - rb, b + rb)
        sb_lo, sb_hi = isin(b - rb, b + rb)
        t1 = iabs_max((cb_lo, cb_hi)) * rv * rb
        m_lo, m_hi = imul(v_lo, v_hi, sb_lo, sb_hi)
        t2 = nhq(m_lo, m_hi, rb * rb)
        k = dt / lr
        rpsi = (k * (t2[0] - t1), k * (t2[1] + t1))
        rem = ((rx[0], rx[1]), (ry[0], ry[1]), (rpsi[0], rpsi[1]))
        for row in range(3):
            lo, hi = rem[row]
            cn[row] += 0.5 * (lo + hi)
            Gn[row, p0 + row] = 0.5 * (hi - lo)
        for row in range(4):
            rn = 0.0
            for j in range(p0 + 5):
                rn += abs(Gn[row, j])
            Gn[row, p0 + row] += absm + rel * 1e-3 * (abs(cn[row]) + rn)
        return cn, Gn

    return step


def _record(decisions: int) -> tuple[list[tuple[np.ndarray, np.ndarray, float, object]], list[float], float]:
    """The (c, G, dt, params) of every Euler sub-step of ``decisions`` monitor decisions, the
    decision times (ms) and the time spent in the sub-steps (ms, timed around each call)."""
    calls: list[tuple[np.ndarray, np.ndarray, float, object]] = []
    orig = substep._euler_substep
    spent = [0.0]

    def spy(c, G, dt, params):
        calls.append((c.copy(), G.copy(), dt, params))
        t0 = time.perf_counter()
        out = orig(c, G, dt, params)
        spent[0] += time.perf_counter() - t0
        return out

    substep._euler_substep = spy
    import reach.solve.bicycle_reach as br

    br_orig = getattr(br, "_euler_substep", None)
    if br_orig is not None:
        br._euler_substep = spy
    try:
        env = make_env(1.5, seed=0)
        mon = RuntimeMonitor(make("ppo-shield"), OrcaDrive(), horizon_periods=1)
        dec_ms = [st.decision_ms for st in closed_loop.run(env, closed_loop.policy(mon), decisions,
                                                          limits=ActuatorLimits())]
    finally:
        substep._euler_substep = orig
        if br_orig is not None:
            br._euler_substep = br_orig
    return calls, dec_ms, 1e3 * spent[0]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--decisions", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if numba is None:
        print("numba is not installed (pip install numba): nothing to compare", file=sys.stderr)
        return 2
    calls, dec_ms, sub_ms = _record(args.decisions)
    plain = []
    for c, G, dt, params in calls:
        r = np.abs(G).sum(axis=1)
        if params.min_speed_mps <= c[3] - r[3] and c[3] + r[3] <= params.max_speed_mps:
            plain.append((c, G, dt, params))
    kernel = _kernel()
    c, G, dt, params = plain[0]
    kernel(c, G, dt, params.lr_m, substep._REL_MARGIN, substep._ABS_MARGIN)  # compile
    t_py, t_nb, worst = [], [], 0.0
    for c, G, dt, params in plain:
        t0 = time.perf_counter()
        for _ in range(args.repeat):
            cn, Gn, _ = substep._euler_substep(c, G, dt, params)
        t_py.append((time.perf_counter() - t0) / args.repeat)
        t0 = time.perf_counter()
        for _ in range(args.repeat):
            kn, KG = kernel(c, G, dt, params.lr_m, substep._REL_MARGIN, substep._ABS_MARGIN)
        t_nb.append((time.perf_counter() - t0) / args.repeat)
        KG = KG[:, np.any(KG != 0.0, axis=0)]
        if KG.shape != Gn.shape:
            worst = math.inf
        else:
            worst = max(worst, float(np.max(np.abs(kn - cn))), float(np.max(np.abs(KG - Gn))))
    py_us, nb_us = 1e6 * float(np.median(t_py)), 1e6 * float(np.median(t_nb))
    total_ms = float(np.sum(dec_ms))
    share = sub_ms / total_ms
    # every sub-step at the compiled speed (the saturating ones assumed as fast: optimistic)
    projected = float(np.median(dec_ms)) * (1.0 - share * (1.0 - nb_us / py_us))
    out = {
        "benchmark": "compiled_substep", "numba": numba.__version__, "decisions": args.decisions,
        "substeps_recorded": len(calls), "substeps_without_saturation": len(plain),
        "python_us_median": round(py_us, 2), "numba_us_median": round(nb_us, 2),
        "speedup": round(py_us / nb_us, 1), "largest_output_difference": worst,
        "decision_ms_median": round(float(np.median(dec_ms)), 2),
        "share_of_decision_time_in_substeps": round(share, 3),
        "projected_decision_ms_median_with_compiled_substeps": round(projected, 2),
    }
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

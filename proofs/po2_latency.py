"""PO2 — Theorem 1's condition (2): ``Δt > T_AC`` and ``Δt > T_BC``.

The controllers' and the monitor's answer times are measured over decisions of seeded Table II
episodes; the obligation holds when the largest measured time of the AC, of the BC and of a
whole monitor decision is below the period Δt (0.5 s). The certificate states the measured
maxima and 99th percentiles and the machine they were measured on; a measurement is evidence
for this machine, not a bound for another one. The monitor also enforces the AC's budget at
run time (a late answer is a fault).
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from rta.constants import POLICY_PERIOD_S

__all__ = ["PO2Result", "check_po2"]


@dataclass
class PO2Result:
    holds: bool
    period_s: float
    measured: dict[str, dict[str, float]]
    machine: str

    def to_dict(self) -> dict[str, Any]:
        return {"obligation": "PO2 dt > T_AC and dt > T_BC", "holds": self.holds, "period_s": self.period_s,
                "measured_ms": self.measured, "machine": self.machine}


def check_po2(
    advanced: Any = None, episodes: int = 2, steps: int = 40, density: float = 1.5, period_s: float = POLICY_PERIOD_S
) -> PO2Result:
    from rta import closed_loop
    from rta.controllers import DUMMY_SLOW, OrcaDrive
    from rta.highway import make_env
    from rta.monitor import RuntimeMonitor

    ac = advanced or DUMMY_SLOW
    bc = OrcaDrive()
    mon = RuntimeMonitor(ac, OrcaDrive())
    t_ac, t_bc, t_mon = [], [], []

    def decide(_k: int, w: Any) -> tuple[tuple[float, float], Any]:
        t0 = time.perf_counter()
        ac.command(w)
        t_ac.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        bc.command(w)
        t_bc.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        d = mon.decide(w)
        t_mon.append(time.perf_counter() - t0)
        return d.command, d

    for ep in range(episodes):
        env = make_env(density, seed=ep)
        mon.reset()
        for _ in closed_loop.run(env, decide, steps):
            pass
    def stats(x: list[float]) -> dict[str, float]:
        a = 1e3 * np.array(x)
        return {"max": float(a.max()), "p99": float(np.percentile(a, 99)), "p90": float(np.percentile(a, 90)),
                "median": float(np.median(a)), "n": int(a.size)}
    measured = {"advanced": stats(t_ac), "baseline": stats(t_bc), "monitor_decision": stats(t_mon)}
    holds = all(m["max"] < 1e3 * period_s for m in measured.values())
    return PO2Result(holds, period_s, measured, f"{platform.machine()} {platform.processor() or ''}".strip())

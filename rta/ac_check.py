"""The monitor's checks of the AC's proposal at one decision: the answer as a command or a fault
(:func:`validate`), and Eq. (1)'s ``R(s, AC, kΔt) ⊆ phi_safe`` with Definition 1 (3)'s
recoverability (:func:`check_horizon`; :func:`check_one_period` from one flowpipe for k = 1).
``mon`` is the deciding :class:`~rta.monitor.RuntimeMonitor` (its certifier, AC and k)."""

from __future__ import annotations

import math
from typing import Any

from reach import Flowpipe
from rta.controllers.base import ActuatorLimits
from rta.decision import DecisionPass
from rta.spec import Verdict

__all__ = ["validate", "check_horizon", "check_one_period", "recovery_reason"]


def validate(out: Any, dt: float, limits: ActuatorLimits,
             budget_s: float) -> tuple[tuple[float, float] | None, str | None]:
    """The AC's answer ``out`` (after ``dt`` s) as a command, or a fault description."""
    try:
        a, s = float(out[0]), float(out[1])
        if len(out) != 2:
            raise ValueError
    except Exception:
        return None, f"AC returned {out!r}, expected (accel_mps2, steering_rad)"
    if not (math.isfinite(a) and math.isfinite(s)):
        return (a, s), f"AC returned a non-finite command ({a}, {s})"
    if not limits.contains(a, s):
        return (a, s), f"AC command ({a:.3f}, {s:.3f}) outside the actuator box"
    if dt > budget_s:
        return (a, s), f"AC answered late ({1e3 * dt:.1f} ms > {1e3 * budget_s:.1f} ms)"
    return (a, s), None


def check_horizon(mon: Any, p: DecisionPass, proposal: tuple[float, float]) -> tuple[bool, str, str | None]:
    """Eq. (1)'s ``R(s, AC, kΔt) ⊆ phi_safe`` and Definition 1 (3) for the proposal:
    ``(ok, reason, fault)``, ``fault`` set when the AC's ``command_set`` failed."""
    try:
        fp_h = mon.ac_horizon_flowpipe(p.ws, proposal, context=p.context)
    except Exception as exc:  # the AC's command_set failed: a fault of the AC
        msg = f"AC command_set failed: {type(exc).__name__}: {exc}"
        return False, msg, msg
    vh = mon.spec.check(fp_h, p.ws, mon.assumptions, context=p.context)
    p.add("ac_horizon", fp_h, vh)
    if not vh.ok:
        return False, f"R(s, AC, {mon.k}Δt) leaves phi_safe: {vh.describe()}", None
    ok_r, vr, fp_r = mon.recoverable(p.ws, proposal, context=p.context)
    p.add("ac_recovery", fp_r, vr)
    return ok_r, recovery_reason(ok_r, vr), None


def check_one_period(mon: Any, p: DecisionPass, proposal: tuple[float, float]) -> tuple[bool, str]:
    """The same two checks for k = 1 from one flowpipe: ``R(s, AC, Δt)`` is the first
    period of ``R(R(s, AC, Δt), BK, ∞)`` (same initial set, same first command), and
    :meth:`SafetySpec.check` returns the earliest violation, so the horizon check fails
    iff the recovery check's violation lies in the first period."""
    ok_r, vr, fp_r = mon.recoverable(p.ws, proposal, context=p.context)
    m = fp_r.substeps
    fp_h = Flowpipe(
        step_sets=fp_r.step_sets[: m + 1],
        times_s=fp_r.times_s[: m + 1],
        policy_period_s=fp_r.policy_period_s,
        substeps=m,
        integration=fp_r.integration,
        params=fp_r.params,
        pieces=fp_r.pieces,
        _interval_builder=lambda: fp_r.interval_sets[:m],
    )
    if vr.violation is not None and vr.violation.step <= m:
        p.add("ac_horizon", fp_h, vr)
        return False, f"R(s, AC, 1Δt) leaves phi_safe: {vr.describe()}"
    p.add("ac_horizon", fp_h, Verdict(True, None, vr.checked_vehicles))
    p.add("ac_recovery", fp_r, vr)
    return ok_r, recovery_reason(ok_r, vr)


def recovery_reason(ok: bool, vr: Verdict) -> str:
    """The reason of a recovery check's verdict, in words."""
    if ok:
        return "AC reach safe and recoverable"
    why = vr.describe() if vr.violation else "backup does not stop within its horizon"
    return f"AC proposal not recoverable: {why}"


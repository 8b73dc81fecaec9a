"""The runtime monitor on any road network (:class:`NetworkMonitor`): the straight monitor's
switching (:mod:`rta.monitor`, Eq. (1) by :func:`rta.mode_manager.next_mode`) with the network's
pieces — the road (:class:`rta.road_network.NetworkRoad`), phi_safe
(:class:`rta.spec.network_safety.NetworkSafetySpec`), the others' prediction
(:mod:`rta.spec.network_prediction`), its runtime premise check (:mod:`rta.spec.network_premises`)
and the lane-following backup (:class:`rta.backup_lane.BrakeAlongLane`).

For the measured-state box ``s`` and the AC's proposal ``u``: *u is recoverable at s* iff
``R(R(s, u, Δt), BK, ∞)`` (:meth:`rta.certify.Certifier.recovery_flowpipe_from`: one period of
``u``, then the backup until its speed set is ``{0}``) is in phi_safe with the backup standing at
its end (``standing_tail``). With ``k = 1`` the AC's horizon ``R(s, AC, Δt)`` is that flowpipe's
first period. In AC mode the proposal is applied iff it is recoverable; in BC mode iff it is and
``s`` is in phi_rec (the invariant holds, or ``R(s, BK, ∞)`` is checked now). Otherwise the
backup drives.

**The BC is the backup itself**: ``BrakeAlongLane`` along the chain from the ego's lane (ORCA-Drive
plans on straight lanes only). It is recoverable by construction of the invariant: every applied
AC command was certified with the flowpipe that continues with *this* backup (the chain chosen at
that decision), so the backup from the next state is inside a certified flowpipe. The monitor
keeps the chain of the certificate in force and drives that chain's law, never a chain chosen
later (a fresh certificate from the state, when one is found, replaces it). Before any
certificate the backup drives uncertified, and the decision says so (``guarantee="none"``).

**The prediction**, once per decision, over windows of one period up to the longest flowpipe of
the decision: per vehicle first the disc its speed bound allows (centre path length at most
``P_hi(t) + reverse t``, plus half the footprint's diagonal), refined to
``predict_on_network``'s polygons only for a vehicle a check finds too close. A disc holds the
polygon (both hold every footprint the speed bounds allow), and the check is monotone in the
occupancies, so a verdict that holds with a disc holds with the polygon. The expectation kept
for the premise check is the occupancy the checks used.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from shapely.geometry import Polygon

from reach import BicycleParams, Flowpipe, Interval, Zonotope
from reach.errors import InvalidInputError
from rta import ac_check
from rta.backup_lane import BrakeAlongLane
from rta.certify import Certifier
from rta.controllers.base import ActuatorLimits
from rta.decision import Proposal
from rta.mode_manager import Mode, Source, Verdicts, next_mode
from rta.road_network import NetworkRoad
from rta.spec import network_premises as npm
from rta.spec.network_prediction import NetworkBounds, NetworkVehicle, _travel, predict_on_network_detail
from rta.spec.network_safety import NetworkSafetySpec
from rta.spec.safety import SafetySpec, Verdict

__all__ = ["NetworkWorld", "NetworkDecision", "NetworkMonitor", "Certificate", "LazyPrediction"]


@dataclass(frozen=True)
class NetworkWorld:
    """What one decision reads: the ego (its centre, heading, speed, ``lane_index``), the other
    vehicles (unique identities >= 0), the static obstacles (shapely polygons) and the time."""

    ego: NetworkVehicle
    others: tuple[NetworkVehicle, ...]
    obstacles: tuple[Any, ...] = ()
    time_s: float = 0.0


@dataclass(frozen=True)
class Certificate:
    """A recovery flowpipe that held: the backup (its chain) it continues with, the flowpipe, the
    verdict, the occupancies checked (per vehicle, per window of ``times``) and when."""

    backup: BrakeAlongLane
    flowpipe: Flowpipe = field(repr=False)
    verdict: Verdict
    first: tuple[float, float] | None
    times: tuple[float, ...]
    time_s: float
    expectation: npm.NetworkExpectation | None = field(default=None, repr=False)


@dataclass(frozen=True)
class NetworkDecision:
    """One decision: the mode, the command applied, its source (``"ac"`` or ``"backup"``), the
    reason, whether the applied command is certified (recoverable, or the backup of the
    certificate in force), the guarantee (``"holds"``, ``"outside"``: a premise report at this
    decision, ``"none"``: no certificate in force), the AC's proposal and fault, the certificate
    made (``ac``: the proposal's; ``backup``: the backup's from the state), the verdicts, the
    premise reports on this decision's world against the certificate in force, the times."""

    mode: Mode
    command: tuple[float, float]
    source: str
    reason: str
    certified: bool
    guarantee: str
    ac_proposal: tuple[float, float] | None
    ac_fault: str | None
    ac_verdict: Verdict | None
    backup_verdict: Verdict | None
    ac_certificate: Certificate | None = field(repr=False)
    backup_certificate: Certificate | None = field(repr=False)
    premise_reports: tuple[npm.NetworkPremiseViolation, ...]
    decision_ms: float
    prediction_ms: float
    refined: int
    world: NetworkWorld = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode.value, "command": list(self.command), "source": self.source, "reason": self.reason,
                "certified": self.certified, "guarantee": self.guarantee,
                "ac_proposal": None if self.ac_proposal is None else list(self.ac_proposal),
                "ac_fault": self.ac_fault, "premise_reports": [v.to_dict() for v in self.premise_reports],
                "decision_ms": self.decision_ms, "prediction_ms": self.prediction_ms, "refined": self.refined}


class LazyPrediction:
    """One decision's prediction of ``vehicles`` at ``times`` (see the module docstring): discs
    first, :func:`predict_on_network_detail`'s polygons for a vehicle once :meth:`refine` asks."""

    def __init__(self, vehicles: Sequence[NetworkVehicle], road: NetworkRoad, bounds: NetworkBounds,
                 times: np.ndarray) -> None:
        self.vehicles, self.road, self.bounds, self.times = list(vehicles), road, bounds, times
        self.windows: list[list[tuple[Any, dict]]] = [self._discs(v) for v in self.vehicles]
        self.exact = [v.crashed for v in self.vehicles]
        self.seconds = 0.0
        self.tails: dict[tuple[int, float], Any] = {}
        for i, v in enumerate(self.vehicles):
            if v.crashed:  # the crashed slide is cheap: exact at once
                self.windows[i] = predict_on_network_detail([v], road, bounds, times)[0]

    def _discs(self, v: NetworkVehicle) -> list[tuple[Any, dict]]:
        b, t = self.bounds, self.times
        _, p_hi = _travel(v, b, t)
        half = 0.5 * math.hypot(v.length_m, v.width_m) + b.position_error_m + 1e-6
        ang = np.linspace(0.0, 2 * math.pi, 32, endpoint=False)
        out = []
        for k in range(len(t) - 1):
            # the centre's path: forward at most P_hi, then back at most the reversing bound
            rad = max(float(np.max(p_hi[: k + 2])), 0.0) + b.reverse_speed_max_mps * float(t[k + 1]) + half
            out.append((Polygon(np.array([v.x_m, v.y_m]) + rad / math.cos(math.pi / 32)
                                * np.column_stack([np.cos(ang), np.sin(ang)])), {}))
        return out

    def refine(self, i: int) -> bool:
        """The polygons of vehicle ``i``; False when they were already in."""
        if self.exact[i]:
            return False
        t0 = time.perf_counter()
        self.windows[i] = predict_on_network_detail([self.vehicles[i]], self.road, self.bounds, self.times)[0]
        self.seconds += time.perf_counter() - t0
        self.exact[i] = True
        return True

    def polygons(self) -> list[list[Any]]:
        return [[w for w, _ in wins] for wins in self.windows]


class NetworkMonitor:
    """The monitor on a network road (see the module docstring).

    Args:
        road: the network road.
        params: the ego's bicycle (its actuator box, speed clamp and size).
        period_s, substeps: the policy period Δt and the plant's sub-steps per period.
        advanced: the AC (``command(world) -> (accel_mps2, steering_rad)``), asked when
            :meth:`decide` gets no proposal.
        backup: a factory ``(road, lane_id, distance_m) -> BrakeAlongLane`` (default:
            :meth:`BrakeAlongLane.along` with ``brake_mps2``, the period and the actuator box).
        spec: phi_safe (default ``NetworkSafetySpec(road)`` with the ego's braking).
        bounds: the other vehicles' model (default :class:`NetworkBounds`).
        brake_mps2: the backup's braking (at most ``-accel_min``).
        state_half_width: the measured state's box half-widths (x, y, heading, speed).
        ac_time_budget_s: an AC answer later than this is a fault.
    """

    def __init__(self, road: NetworkRoad, params: BicycleParams, period_s: float, substeps: int, *,
                 advanced: Any = None, backup: Any = None, spec: NetworkSafetySpec | None = None,
                 bounds: NetworkBounds | None = None, brake_mps2: float = 5.0,
                 state_half_width: Sequence[float] = (0.05, 0.05, 0.005, 0.05),
                 ac_time_budget_s: float = 0.1) -> None:
        if not isinstance(road, NetworkRoad):
            raise InvalidInputError(f"NetworkMonitor: expected road a NetworkRoad, got {type(road).__name__}")
        if not isinstance(params, BicycleParams):
            raise InvalidInputError(f"NetworkMonitor: expected params a BicycleParams, got {type(params).__name__}")
        for name, v in (("period_s", period_s), ("brake_mps2", brake_mps2), ("ac_time_budget_s", ac_time_budget_s)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < math.inf:
                raise InvalidInputError(f"NetworkMonitor: expected {name} a finite number > 0, got {v!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise InvalidInputError(f"NetworkMonitor: expected substeps an int >= 1, got {substeps!r}")
        if brake_mps2 > -params.accel_min_mps2 + 1e-12:
            raise InvalidInputError(f"NetworkMonitor: expected brake_mps2 <= -accel_min = {-params.accel_min_mps2}, "
                                    f"got {brake_mps2!r}")
        hw = np.asarray(state_half_width, dtype=float)
        if hw.shape != (4,) or not np.all(np.isfinite(hw)) or np.any(hw < 0):
            raise InvalidInputError(f"NetworkMonitor: expected state_half_width 4 finite numbers >= 0, got "
                                    f"{list(np.ravel(hw))!r}")
        if spec is not None and (not isinstance(spec, NetworkSafetySpec) or spec.road is not road):
            raise InvalidInputError("NetworkMonitor: expected spec a NetworkSafetySpec of the monitor's road, got "
                                    f"{type(spec).__name__}")
        self.road, self.params, self.period_s, self.substeps = road, params, float(period_s), substeps
        self.advanced, self.brake_mps2, self.half = advanced, float(brake_mps2), hw
        self.limits = ActuatorLimits(params.accel_min_mps2, params.accel_max_mps2, params.steering_max_rad)
        self.bounds = bounds if bounds is not None else NetworkBounds()
        self.spec = spec if spec is not None else NetworkSafetySpec(
            road, rules=SafetySpec(reaction_s=self.period_s, ego_brake_mps2=self.brake_mps2), bounds=self.bounds,
            ego_length_m=params.length_m, ego_width_m=params.width_m)
        self._backup_factory = backup
        self.ac_time_budget_s = float(ac_time_budget_s)
        self.reset()

    def reset(self) -> None:
        self.mode = Mode.BC
        self.certificate: Certificate | None = None  # the certificate in force
        self.last_expectation: npm.NetworkExpectation | None = None  # before any certificate: the last decision's
        self.history: list[NetworkDecision] = []
        if hasattr(self.advanced, "reset"):
            self.advanced.reset()

    # ------------------------------------------------------------------ the sets
    def backup_for(self, world: NetworkWorld, v_hi: float) -> BrakeAlongLane:
        """The backup along the chain from the ego's lane, long enough for the stop from ``v_hi``."""
        lane = world.ego.lane_index
        if lane is None or tuple(lane) not in self.road.lanes:
            raise InvalidInputError(f"NetworkMonitor: expected the ego on a lane of the road, got {lane!r}")
        dist = max(v_hi, 0.0) ** 2 / (2 * self.brake_mps2) + max(v_hi, 0.0) * self.period_s + 30.0
        if self._backup_factory is not None:
            return self._backup_factory(self.road, tuple(lane), dist)
        return BrakeAlongLane.along(self.road, tuple(lane), dist, brake_mps2=self.brake_mps2, period_s=self.period_s,
                                    limits=self.limits, length_m=self.params.length_m)

    def ego_set(self, world: NetworkWorld) -> Zonotope:
        e = world.ego
        c = np.array([e.x_m, e.y_m, e.heading_rad, e.speed_mps], dtype=float)
        return Interval(c - self.half, c + self.half)

    def certifier(self, backup: BrakeAlongLane) -> Certifier:
        return Certifier(params=self.params, backup=backup, substeps=self.substeps)

    def horizon_times(self, world: NetworkWorld) -> np.ndarray:
        """The prediction's windows: one period each, up to the longest flowpipe of a decision
        (full acceleration for a period, then the stop, plus one standing period)."""
        v_hi = world.ego.speed_mps + self.half[3] + max(self.limits.accel_max_mps2, 0.0) * self.period_s
        n = int(math.ceil(max(v_hi, 0.0) / (self.brake_mps2 * self.period_s) + 1e-9)) + 2
        return self.period_s * np.arange(n + 1, dtype=float)

    def certify(self, world: NetworkWorld, pred: LazyPrediction, backup: BrakeAlongLane,
                first: tuple[float, float] | None) -> tuple[bool, Verdict, Flowpipe]:
        """Whether ``first`` (``None``: the backup from now) is recoverable: the flowpipe, in
        phi_safe against ``pred`` (vehicles refined while the earliest violation is a disc's) with
        the backup standing at its end."""
        cert = self.certifier(backup)
        fp = cert.recovery_flowpipe_from(self.ego_set(world), first)
        stopped = cert.stopped(fp)
        n = len(pred.vehicles)
        regions = _Tails(self.spec, pred, float(fp.times_s[-1])) if stopped else None
        while True:
            v = self.spec.check(fp, pred.vehicles, pred.polygons(), standing_tail=stopped, obstacles=world.obstacles,
                                prediction_times=pred.times, tail_regions=regions)
            bad = v.violation  # a disc's violation: that vehicle's polygons, then again
            if (v.ok or bad is None or not 0 <= bad.vehicle < n or bad.kind == "standing"
                    or not pred.refine(bad.vehicle)):
                break
        if v.ok and not stopped:
            return False, Verdict(False, None, v.checked_vehicles), fp
        return v.ok, v, fp

    # ------------------------------------------------------------------ premises
    def observe(self, world: NetworkWorld) -> tuple[npm.NetworkPremiseViolation, ...]:
        """The premise check of ``world`` against the prediction of the certificate in force (or,
        before any, the last decision's), at the time elapsed since it was made."""
        if not isinstance(world, NetworkWorld):
            raise InvalidInputError(f"NetworkMonitor.observe: expected a NetworkWorld, got {type(world).__name__}")
        c = self.certificate
        exp = self.last_expectation if c is None else c.expectation
        return npm.check(exp, world.others, time_s=world.time_s)

    # ------------------------------------------------------------------ the AC
    def propose(self, world: NetworkWorld, proposal: Proposal | None) -> tuple[tuple[float, float] | None, str | None]:
        """The AC's proposal, or a fault description (never raises)."""
        if proposal is not None:
            if not isinstance(proposal, Proposal):
                return None, f"proposal: expected a Proposal, got {type(proposal).__name__}"
            if proposal.fault is not None:
                return proposal.command, proposal.fault
            if proposal.command is None:
                return None, "proposal: expected a command or a fault, got neither"
            return ac_check.validate(proposal.command, 0.0, self.limits, self.ac_time_budget_s)
        if self.advanced is None:
            return None, "no proposal and no advanced controller"
        t0 = time.perf_counter()
        try:
            out = self.advanced.command(world)
        except Exception as exc:  # a faulty AC is a verdict, not a crash
            return None, f"AC raised {type(exc).__name__}: {exc}"
        return ac_check.validate(out, time.perf_counter() - t0, self.limits, self.ac_time_budget_s)

    # ------------------------------------------------------------------ the decision
    def decide(self, world: NetworkWorld, proposal: Proposal | None = None) -> NetworkDecision:
        """One decision (module docstring). Never raises on a valid world; a fault of the AC, of
        the chain's construction or of a check falls back to the backup, with the reason."""
        t0 = time.perf_counter()
        if not isinstance(world, NetworkWorld):
            raise InvalidInputError(f"NetworkMonitor.decide: expected a NetworkWorld, got {type(world).__name__}")
        reports = self.observe(world)
        cmd_ac, fault = self.propose(world, proposal)
        raw = cmd_ac
        times = self.horizon_times(world)
        pred = LazyPrediction(world.others, self.road, self.bounds, times)
        ac_ok, vac, ac_cert, vbk, bk_cert = False, None, None, None, None
        reason = fault or ""
        new_bk: BrakeAlongLane | None = None
        try:
            new_bk = self.backup_for(world, float(times[-1]) * self.brake_mps2)
        except Exception as exc:  # no chain from here: only an earlier certificate's backup can drive
            reason = (reason + "; " if reason else "") + f"no backup chain: {type(exc).__name__}: {exc}"
        if fault is None and cmd_ac is not None and new_bk is not None:
            v_min = max(world.ego.speed_mps - self.half[3], 0.0)
            cmd_ac = (max(cmd_ac[0], -v_min / self.period_s), cmd_ac[1])  # no reversing: checked is applied
            try:
                ac_ok, vac, fp = self.certify(world, pred, new_bk, cmd_ac)
                if ac_ok:
                    ac_cert = Certificate(new_bk, fp, vac, cmd_ac, tuple(times), world.time_s)
                reason = "AC recoverable" if ac_ok else f"R(R(s, AC, Δt), BK, ∞) leaves phi_safe: {_why(vac)}"
            except Exception as exc:  # a check that fails to run certifies nothing
                reason = f"AC check failed to run: {type(exc).__name__}: {exc}"
        in_rec = False
        if self.mode is Mode.BC and ac_ok and self.certificate is None:
            vbk, bk_cert = self._backup_now(world, pred, new_bk)
            in_rec = bk_cert is not None
            if not in_rec:
                reason = f"AC recoverable but s not in phi_rec: R(s, BK, ∞) leaves phi_safe: {_why(vbk)}"
        elif ac_ok:
            in_rec = True
        mode = next_mode(self.mode, Verdicts(ac_reach_safe=ac_ok, in_phi_rec=in_rec, ac_fault=fault is not None))
        if mode is Mode.AC:
            assert cmd_ac is not None and ac_cert is not None
            source, cmd, certified, made = Source.AC, cmd_ac, True, ac_cert
        else:
            if bk_cert is None and vbk is None:
                vbk, bk_cert = self._backup_now(world, pred, new_bk)
            made = bk_cert
            drive = bk_cert.backup if bk_cert is not None else (
                self.certificate.backup if self.certificate is not None else new_bk)
            certified = bk_cert is not None or self.certificate is not None
            source, cmd, why = Source.BACKUP, *self._backup_command(drive, world)
            tag = ("backup certified now" if bk_cert is not None else "backup of the certificate in force"
                   if certified else f"backup UNCERTIFIED (no certificate yet: {_why(vbk)})")
            reason = f"BC (backup): {reason + '; ' if reason else ''}{tag}{why}"
        # the expectation the premise check follows: the occupancies this decision's checks used
        self.last_expectation = npm.expect(pred.vehicles, self.road, tuple(times), pred.windows, world.time_s)
        if made is not None:  # the certificate in force from now on
            self.certificate = dataclasses.replace(made, expectation=self.last_expectation)
            ac_cert = self.certificate if made is ac_cert else ac_cert
            bk_cert = self.certificate if made is bk_cert else bk_cert
        self.mode = mode
        guarantee = "none" if not certified else ("outside" if reports else "holds")
        dec = NetworkDecision(mode, (float(cmd[0]), float(cmd[1])), source.value, reason, certified, guarantee, raw,
                              fault, vac, vbk, ac_cert, bk_cert, tuple(reports),
                              1e3 * (time.perf_counter() - t0), 1e3 * pred.seconds, sum(pred.exact), world)
        self.history.append(dec)
        return dec

    def _backup_now(self, world: NetworkWorld, pred: LazyPrediction, bk: BrakeAlongLane | None
                    ) -> tuple[Verdict | None, Certificate | None]:
        if bk is None:
            return None, None
        try:
            ok, v, fp = self.certify(world, pred, bk, None)
        except Exception:  # a check that fails to run certifies nothing
            return Verdict(False, None, 0), None
        return v, (Certificate(bk, fp, v, None, tuple(pred.times), world.time_s) if ok else None)

    def _backup_command(self, bk: BrakeAlongLane | None, world: NetworkWorld) -> tuple[tuple[float, float], str]:
        """The backup's command, or (a fault of its law) full braking straight on, with why."""
        e = world.ego
        try:
            if bk is None:
                raise InvalidInputError("no backup chain")
            a, d = bk.command_at(e.x_m, e.y_m, e.heading_rad, e.speed_mps)
            if math.isfinite(a) and math.isfinite(d):
                return (a, d), ""
            raise InvalidInputError(f"non-finite command ({a}, {d})")
        except Exception as exc:
            a = -min(self.brake_mps2, max(e.speed_mps, 0.0) / self.period_s)
            return (a, 0.0), f"; BACKUP FAULT {type(exc).__name__}: {exc}: braking straight"


class _Tails(Sequence):
    """The vehicles' standing-tail regions at the stop ``t_stop``, each computed on first use
    (``NetworkSafetySpec._standing`` reads only those of vehicles the ego is responsible for) and
    kept on the decision's prediction for every check that stops at the same time."""

    def __init__(self, spec: NetworkSafetySpec, pred: LazyPrediction, t_stop: float) -> None:
        self.spec, self.pred, self.t = spec, pred, t_stop

    def __len__(self) -> int:
        return len(self.pred.vehicles)

    def __getitem__(self, i: Any) -> Any:
        key = (int(i), round(self.t, 9))
        got = self.pred.tails.get(key)
        if got is None:
            got = self.pred.tails[key] = self.spec.tail_region(self.pred.vehicles[int(i)], self.t)
        return got


def _why(v: Verdict | None) -> str:
    if v is None:
        return "not checked"
    return v.violation and v.describe() or "the backup does not stop within its horizon"



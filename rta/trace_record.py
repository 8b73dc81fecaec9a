"""The trace record: a replayable closed-loop run as data (:class:`Trace`, JSON round trip),
its result (:class:`TraceResult`) and the monitor configuration it carries
(:data:`MONITOR_DEFAULTS`). Running and checking a trace: :mod:`rta.trace`."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

from reach.errors import InvalidInputError
from rta.highway.disturbance import Disturbance
from rta.constants import POLICY_PERIOD_S, SUBSTEPS_PER_PERIOD

__all__ = ["ROLES", "MONITOR_FIELDS", "MONITOR_DEFAULTS", "Trace", "TraceResult", "plant_config"]


ROLES = ("ac", "guarded", "alone")

#: The monitor's configuration a trace carries, by the names of :class:`rta.monitor.RuntimeMonitor`'s
#: keywords (``horizon_periods`` is k), with the values a trace file without them reads as (the
#: monitor's defaults when these fields were added; the plant is Table II's, 10 Hz / 2 Hz).
MONITOR_DEFAULTS: dict[str, Any] = {
    "horizon_periods": 4,
    "intervention": "switch",
    "bc_filter": False,
    "progress_periods": 2,
    "creep_accel_mps2": 1.0,
    "block_lookahead_m": 60.0,
    "stall_speed_mps": 10.0,
    "resume_speed_mps": 12.0,
    "filter_iterations": 4,
    "period_s": POLICY_PERIOD_S,
    "substeps": SUBSTEPS_PER_PERIOD,
}
MONITOR_FIELDS = tuple(MONITOR_DEFAULTS)
_INTERVENTIONS = ("switch", "filter")  # rta.monitor.INTERVENTIONS (not imported: no monitor import here)


@dataclass(frozen=True)
class Trace:
    """One replayable run (see the module docstring). JSON round-trip with :meth:`to_json` /
    :meth:`from_json`."""

    controller: dict[str, Any]
    role: str = "ac"
    density: float = 1.5
    seed: int = 0
    world: dict[str, Any] | None = None
    lanes: int = 3
    disturbance: Disturbance = field(default_factory=Disturbance)
    horizon_periods: int = 4
    steps: int = 16
    first_command: tuple[float, float] | None = None
    obligation: str = ""
    violation: str = ""
    # the monitor's configuration beside horizon_periods (MONITOR_DEFAULTS; RuntimeMonitor's keywords)
    intervention: str = "switch"
    bc_filter: bool = False
    progress_periods: int | None = 2
    creep_accel_mps2: float = 1.0
    block_lookahead_m: float = 60.0
    stall_speed_mps: float = 10.0
    resume_speed_mps: float = 12.0
    filter_iterations: int = 4
    # the plant: the policy period Δt and highway-env's sub-steps per period
    period_s: float = POLICY_PERIOD_S
    substeps: int = SUBSTEPS_PER_PERIOD

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise InvalidInputError(f"Trace: expected role one of {list(ROLES)}, got {self.role!r}")
        if not isinstance(self.controller, dict):
            raise InvalidInputError(f"Trace: expected controller a spec dict, got {type(self.controller).__name__}")
        if not isinstance(self.disturbance, Disturbance):
            raise InvalidInputError(f"Trace: expected disturbance a Disturbance, got {type(self.disturbance).__name__}")
        if self.first_command is not None and self.role == "ac":
            raise InvalidInputError(
                "Trace: expected no first_command with role 'ac' (the monitor decides every period)"
            )
        for name in ("steps", "horizon_periods", "lanes", "substeps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InvalidInputError(f"Trace: expected {name} an int >= 1, got {v!r}")
        if self.intervention not in _INTERVENTIONS:
            raise InvalidInputError(
                f"Trace: expected intervention one of {list(_INTERVENTIONS)}, got {self.intervention!r}")
        if not isinstance(self.bc_filter, bool):
            raise InvalidInputError(f"Trace: expected bc_filter a bool, got {self.bc_filter!r}")
        pp = self.progress_periods
        if pp is not None and (isinstance(pp, bool) or not isinstance(pp, int) or pp < 1):
            raise InvalidInputError(f"Trace: expected progress_periods an int >= 1 or None, got {pp!r}")
        fi = self.filter_iterations
        if isinstance(fi, bool) or not isinstance(fi, int) or fi < 0:
            raise InvalidInputError(f"Trace: expected filter_iterations an int >= 0, got {fi!r}")
        for name in ("creep_accel_mps2", "block_lookahead_m", "stall_speed_mps", "resume_speed_mps", "period_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                    or (name == "period_s" and v <= 0):
                bound = "> 0" if name == "period_s" else ">= 0"
                raise InvalidInputError(f"Trace: expected {name} a finite number {bound}, got {v!r}")
        if not self.stall_speed_mps < self.resume_speed_mps:
            raise InvalidInputError("Trace: expected stall_speed_mps < resume_speed_mps, got "
                                    f"{self.stall_speed_mps!r} and {self.resume_speed_mps!r}")
        if self.creep_accel_mps2 > 5.0:
            raise InvalidInputError(f"Trace: expected creep_accel_mps2 in [0, 5], got {self.creep_accel_mps2!r}")
        try:
            plant_config(self.period_s, self.substeps)
        except InvalidInputError as exc:
            raise InvalidInputError(f"Trace: {exc}") from None

    def monitor_kwargs(self) -> dict[str, Any]:
        """The keywords of :class:`rta.monitor.RuntimeMonitor` this trace's monitor is built with
        (:data:`MONITOR_FIELDS`)."""
        return {k: getattr(self, k) for k in MONITOR_FIELDS}

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": "trace", "role": self.role, "controller": self.controller}
        if self.world is None:
            d["density"], d["seed"] = self.density, self.seed
        else:
            d["world"], d["lanes"] = self.world, self.lanes
        d["disturbance"] = self.disturbance.to_dict()
        d["steps"] = self.steps
        d.update(self.monitor_kwargs())  # the whole configuration, explicit: a file replays as it was run
        if self.first_command is not None:
            d["first_command"] = list(self.first_command)
        for k in ("obligation", "violation"):
            if getattr(self, k):
                d[k] = getattr(self, k)
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str) -> Trace:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InvalidInputError(f"Trace.from_json: expected JSON, got {text[:60]!r}: {exc}") from None
        return cls.from_dict(d)

    @classmethod
    def from_dict(cls, d: Any) -> Trace:
        """A trace from its dict: ``kind`` ``trace``, or the earlier ``simplex-trace`` and
        ``controller-trace`` (validated against their schemas, then converted)."""
        from rta.schemas import validate

        kind = d.get("kind") if isinstance(d, dict) else None
        if kind not in ("trace", "simplex-trace", "controller-trace"):
            got = str(d)[:80] if isinstance(d, dict) else type(d).__name__
            raise InvalidInputError(f"Trace.from_dict: expected an object with kind 'trace' (or the earlier "
                                    f"'simplex-trace' / 'controller-trace'), got {got}")
        validate(d, kind, "Trace")
        try:
            first = d.get("first_command")
            first_cmd = None if first is None else (float(first[0]), float(first[1]))
            if kind == "simplex-trace":
                return cls(
                    dict(d["advanced"]),
                    "ac" if d.get("monitored", True) else "alone",
                    float(d["density"]),
                    int(d["seed"]),
                    d.get("world"),
                    int(d.get("lanes", 3)),
                    Disturbance(**d.get("disturbance", {})),
                    int(d.get("horizon_periods", 4)),
                    int(d.get("decisions", 16)),
                )
            if kind == "controller-trace":
                return cls(
                    dict(d["controller"]),
                    "guarded" if d.get("guarded", True) else "alone",
                    world=dict(d["world"]),
                    disturbance=Disturbance(**d.get("disturbance", {})),
                    steps=int(d.get("steps", 20)),
                    first_command=first_cmd,
                    obligation=str(d.get("obligation", "")),
                    violation=str(d.get("violation", "")),
                )
            cfg = {k: d.get(k, v) for k, v in MONITOR_DEFAULTS.items()}
            for k in ("horizon_periods", "filter_iterations", "substeps"):
                cfg[k] = int(cfg[k])
            if cfg["progress_periods"] is not None:
                cfg["progress_periods"] = int(cfg["progress_periods"])
            for k in ("creep_accel_mps2", "block_lookahead_m", "stall_speed_mps", "resume_speed_mps", "period_s"):
                cfg[k] = float(cfg[k])
            return cls(
                dict(d["controller"]),
                str(d.get("role", "ac")),
                float(d.get("density", 1.5)),
                int(d.get("seed", 0)),
                d.get("world"),
                int(d.get("lanes", 3)),
                Disturbance(**d.get("disturbance", {})),
                steps=int(d.get("steps", 16)),
                first_command=first_cmd,
                obligation=str(d.get("obligation", "")),
                violation=str(d.get("violation", "")),
                **cfg,
            )
        except (TypeError, ValueError, IndexError) as exc:
            raise InvalidInputError(f"Trace: a field has the wrong type: {exc}") from None

    def replay_command(self) -> str:
        return f"simplex-drive replay '{self.to_json()}'"

    def describe(self) -> str:
        start = f"density {self.density}, seed {self.seed}" if self.world is None else "a given world"
        progress = ("no progress rule" if self.progress_periods is None else
                    f"progress rule after {self.progress_periods} periods (creep {self.creep_accel_mps2:g} m/s², "
                    f"lookahead {self.block_lookahead_m:g} m, stall {self.stall_speed_mps:g} / resume "
                    f"{self.resume_speed_mps:g} m/s)")
        monitor = (f"{self.intervention}{' + bc_filter' if self.bc_filter else ''}, {progress}")
        who = {
            "ac": f"AC {self.controller}, k = {self.horizon_periods}, {monitor}",
            "guarded": f"controller {self.controller} guarded by the backup ({monitor})",
            "alone": f"controller {self.controller} alone",
        }
        plant = "" if (self.period_s, self.substeps) == (POLICY_PERIOD_S, SUBSTEPS_PER_PERIOD) else \
            f", plant period {self.period_s:g} s in {self.substeps} sub-steps"
        return (f"{self.obligation + ': ' if self.obligation else ''}{start}, {who[self.role]}{plant}, "
                f"{self.steps} steps, disturbance {self.disturbance.to_dict()}")

    def plant_overrides(self) -> dict[str, Any]:
        """The highway-env config that makes the environment's plant this trace's
        (:func:`plant_config`); empty for Table II's."""
        return plant_config(self.period_s, self.substeps)


def plant_config(period_s: float, substeps: int) -> dict[str, Any]:
    """highway-env's ``policy_frequency`` and ``simulation_frequency`` for a plant of period
    ``period_s`` in ``substeps`` simulation steps (what ``AbstractEnv._simulate`` runs per
    action: ``int(simulation_frequency // policy_frequency)``); empty for Table II's 0.5 s in 5."""
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1 or isinstance(period_s, bool) \
            or not isinstance(period_s, (int, float)) or not 0.0 < period_s < math.inf:
        raise InvalidInputError(f"plant_config: expected period_s > 0 and substeps an int >= 1, got {period_s!r} and "
                                f"{substeps!r}")
    if (float(period_s), substeps) == (POLICY_PERIOD_S, SUBSTEPS_PER_PERIOD):
        return {}
    pol, sim = 1.0 / period_s, substeps / period_s

    def held(sim: float) -> float:  # what highway-env holds each action for, in sub-steps
        return sim // pol if math.isfinite(sim) and math.isfinite(pol) else math.nan

    if held(sim) != substeps:  # a rounding below the integer ratio
        sim = math.nextafter(sim, math.inf)
    if held(sim) != substeps:
        raise InvalidInputError(f"plant_config: period_s {period_s!r} with {substeps} sub-steps is no highway-env "
                                "plant (simulation_frequency // policy_frequency differs)")
    return {"policy_frequency": pol, "simulation_frequency": sim}


@dataclass
class TraceResult:
    """What :func:`run_trace` saw: the modes, commands, sources and reasons of every decision,
    every violation found (empty when the trace is safe; ``guarded`` and ``alone`` stop at
    the first), whether the ego collided (and was responsible), the replayed modes (``ac``),
    and the number of steps run."""

    trace: Trace
    modes: list[str]
    commands: list[tuple[float, float]]
    sources: list[str]
    reasons: list[str]
    violations: list[str]
    collided: bool
    ego_caused: bool
    replay_modes: list[str]
    steps: int = 0
    error: Exception | None = None  # alone: what the controller raised (also a violation)

    @property
    def ok(self) -> bool:
        return not self.violations

    @property
    def why(self) -> str:
        return self.violations[0] if self.violations else "safe"

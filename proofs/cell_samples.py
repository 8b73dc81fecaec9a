"""Sampling the *proven* cells of PO3 and PO4 in highway-env.

A proven cell is a claim about every state of the cell under every behaviour of the other
vehicle inside the declared model (docs/assumptions.md). :func:`sample_cell` tests the claim
where it is cheapest to contradict: the cell's corners, its centre and ``n_random`` uniform
points (:meth:`proofs.cells.Cell.samples`), each run in highway-env under every behaviour of
:func:`behaviours` —

* ``brake-now``: the other vehicle brakes at ``-6 m/s²`` (the assumptions' bound, IDM's
  ``ACC_MAX``) from t = 0 until it stands;
* ``brake-delayed``: the same, from a seeded step in 1-6 (0.5-3 s);
* ``accelerate-to-cap``: ``+6 m/s²`` from t = 0 to highway-env's speed cap (40 m/s, the
  assumptions' ``speed_max``) — the worst case of a follower;
* ``queue-stop`` (a leader): standing (crashed) vehicles across every lane ahead of it, so that
  it brakes to a stop behind them with IDM's own braking (clipped to ±6 by IDM itself);
* ``lane-change``: one standing vehicle ahead of it in its lane, so that highway-env's MOBIL
  changes it to another lane (a leader out of the ego's lane, a follower into it behind the
  ego);

— with the ego driven as the obligation's proof closes the loop:

* **PO3**: the controller as the BC guarded by the certified backup (``role="guarded"``, the
  monitor in BC mode, as ``prove_cell`` certifies and ``falsify_cell`` runs);
* **PO4**: the controller as the AC alone for ``k`` periods, then the certified backup
  ``BrakeInLane`` until the run ends (``R(cell, AC, kΔt)`` and ``R(., BK, ∞)`` of
  ``prove_cell``): :class:`ACThenBackup`, named in a trace by :func:`then_backup_spec`.

A sample fails when the true state leaves phi_safe or the ego collides and is responsible
(:func:`rta.trace.run_trace`'s checks; the runs are :func:`rta.highway.cell_sim.run_observed`,
the same runs). The first failure of a cell is returned with its :class:`rta.trace.Trace`;
``proofs.verify`` writes it under ``traces/`` and raises :class:`ProvenCellFalsifiedError`.

The queue and lane-change samples add standing vehicles to the cell's world (highway-env's
IDM and MOBIL need a reason to stop or change), so their worlds are the cell's state *plus*
standing traffic far ahead, not a state of the cell itself. They are run only where that
world is itself covered: for PO3 where it is certified (``R(s, BK, ∞) ⊆ phi_safe`` at the
point, the lemma's premise), for PO4 where the monitor's own check of the AC's first command
passes at the point (``ac_reach_safe``: ``R(s, AC, kΔt) ⊆ phi_safe`` and recoverable after it;
exact for k = 1); the standing vehicles are placed at least far enough that the other vehicle
can stop behind them with IDM's comfortable braking and moved farther until the world is
covered (else the sample is skipped and counted as such).
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from proofs.cells import Cell, Region
from reach.errors import InvalidInputError, SimplexDriveError
from rta.highway.disturbance import Disturbance
from rta.world import VehicleState, WorldState

__all__ = ["ProvenCellFalsifiedError", "ACThenBackup", "Behaviour", "then_backup_spec", "behaviours", "sample_cell",
           "failed_record", "DEFAULT_PROVEN_SAMPLES", "PO3_STEPS"]

#: random points per proven cell besides its corners and centre (small: CI runs it)
DEFAULT_PROVEN_SAMPLES = 1
#: policy steps of a PO3 sample (10 s: a delayed stop of a 35 m/s leader included)
PO3_STEPS = 20
#: standing periods a PO4 sample keeps after the backup has stopped the ego
PO4_STANDING_STEPS = 4


class ProvenCellFalsifiedError(SimplexDriveError, AssertionError):
    """A cell the reachable sets proved failed in highway-env: the proof, the model or the
    simulation is wrong. ``failures`` holds one record per cell (obligation, region, cell
    bounds, behaviour, violation, ``trace_file``)."""

    def __init__(self, message: str, failures: list[dict[str, Any]]) -> None:
        super().__init__(message)
        self.failures = failures


# ---------------------------------------------------------------------------- PO4's closed loop
_THEN_BK = "ac_then_backup__"


@dataclass
class ACThenBackup:
    """PO4's closed loop as one controller: the AC's command for the first ``k`` decisions,
    then the certified backup's (``BrakeInLane``). Counts its own decisions from the last
    :meth:`reset` (a fresh one per run, as :func:`rta.registry.controller_from_spec` builds it
    and resets it after its probe)."""

    ac: Any
    k: int = 1
    backup: Any = None
    calls: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        if self.backup is None:
            from rta.monitor import BrakeInLane

            self.backup = BrakeInLane()

    @property
    def name(self) -> str:
        return f"{getattr(self.ac, 'name', 'ac')} for {self.k} period(s), then the backup"

    def reset(self) -> None:
        """A new run (the registry's load-time probe calls it after its probe command)."""
        self.calls = 0
        if hasattr(self.ac, "reset") and callable(self.ac.reset):
            self.ac.reset()

    def command(self, world: WorldState) -> tuple[float, float]:
        i = self.calls
        self.calls += 1
        if i < self.k:
            return self.ac.command(world)
        return self.backup.command(world)


def then_backup_spec(ac_spec: dict[str, Any], k: int) -> dict[str, Any]:
    """A controller spec (kind ``import``) of :class:`ACThenBackup` around ``ac_spec``: the
    AC's spec and ``k`` are encoded in the attribute name (URL-safe base64 of JSON), so a
    trace holding it replays with ``simplex-drive replay`` and nothing else."""
    blob = json.dumps({"ac": ac_spec, "k": int(k)}, sort_keys=True, separators=(",", ":")).encode()
    return {"kind": "import", "path": f"proofs.cell_samples:{_THEN_BK}{base64.urlsafe_b64encode(blob).decode()}"}


def __getattr__(name: str) -> Any:
    if name.startswith(_THEN_BK):
        from rta.registry import controller_from_spec

        try:
            d = json.loads(base64.urlsafe_b64decode(name[len(_THEN_BK):].encode()))
            ac_spec, k = d["ac"], int(d["k"])
        except Exception as exc:
            raise AttributeError(f"proofs.cell_samples: {name!r} is not an encoded AC-then-backup ({exc})") from None
        return ACThenBackup(controller_from_spec(ac_spec), k)
    raise AttributeError(f"module 'proofs.cell_samples' has no attribute {name!r}")


# ------------------------------------------------------------------------------- behaviours
@dataclass(frozen=True)
class Behaviour:
    """One behaviour of the cell's other vehicle: a disturbance on highway-env's own vehicle,
    and ``standing`` vehicles (x, lane) added ahead of it (queue and lane change)."""

    name: str
    disturbance: Disturbance = field(default_factory=Disturbance)
    standing: str | None = None  # None, "queue" (every lane) or "lane" (its own lane)


def behaviours(region: Region, rng: np.random.Generator) -> list[Behaviour]:
    """The behaviours a point of ``region``'s cells is run under (see the module docstring)."""
    delay = int(rng.integers(1, 7))
    out = [
        Behaviour("brake-now", Disturbance(brake_rank=0, brake_start_step=0, brake_steps=400, brake_accel_mps2=-6.0)),
        Behaviour(f"brake-delayed-{delay}",
                  Disturbance(brake_rank=0, brake_start_step=delay, brake_steps=400, brake_accel_mps2=-6.0)),
        Behaviour("accelerate-to-cap",
                  Disturbance(brake_rank=0, brake_start_step=0, brake_steps=400, brake_accel_mps2=6.0)),
    ]
    if region.kind == "leader":
        out.append(Behaviour("queue-stop", standing="queue"))
    out.append(Behaviour("lane-change", standing="lane"))
    return out


def _kind(name: str) -> str:
    return "brake-delayed" if name.startswith("brake-delayed") else name


def _with_standing(w: WorldState, how: str, ahead_m: float, lanes: int) -> WorldState:
    """``w`` with standing (crashed) vehicles ``ahead_m`` ahead of its other vehicle's front:
    one in its lane (``"lane"``) or one in every lane (``"queue"``). The cell's vehicle stays
    the first of ``others``."""
    from rta.constants import LANE_WIDTH_M

    o = w.others[0]
    x = o.x_m + o.length_m + ahead_m
    own = int(round(o.y_m / LANE_WIDTH_M)) if o.lane < 0 else o.lane
    ls = range(lanes) if how == "queue" else (own,)
    add = tuple(VehicleState(x, ln * LANE_WIDTH_M, 0.0, 0.0, o.length_m, o.width_m, ln, True) for ln in ls)
    return WorldState(w.ego, (*w.others, *add), w.time_s)


def _covered(po: str, w: WorldState, spec: dict[str, Any], horizon: int) -> bool:
    """A world beyond the cell's is sampled only where it is covered (module docstring)."""
    if po == "PO3":
        from proofs.po3_bc_invariance import in_premise

        return in_premise(w, "certified")
    from rta.controllers import OrcaDrive
    from rta.monitor import RuntimeMonitor
    from rta.registry import controller_from_spec
    from rta.spec import SafetySpec

    if not SafetySpec().is_safe(w):
        return False
    mon = RuntimeMonitor(controller_from_spec(spec), OrcaDrive(), horizon_periods=horizon)
    v = mon.decide(w).verdicts
    return bool(v.ac_reach_safe and not v.ac_fault)


def _extended(po: str, w: WorldState, how: str, spec: dict[str, Any], horizon: int,
              lanes: int) -> WorldState | None:
    """The cell's world ``w`` with the standing vehicles, placed where the other vehicle stops
    behind them with IDM's comfortable braking (or later), moved farther (15 m at a time) until
    the world is covered; ``None`` when no placement up to 8 tries is."""
    v = max(w.others[0].speed_mps, 0.0)
    ahead = max(12.0, v * v / (2.0 * 4.0) + 8.0)
    for m in range(8):
        we = _with_standing(w, how, ahead + 15.0 * m, lanes)
        if _covered(po, we, spec, horizon):
            return we
    return None


# ------------------------------------------------------------------------------ one cell
def _driver(po: str, spec: dict[str, Any], guarded: bool, horizon: int) -> tuple[dict[str, Any], str]:
    if po == "PO3":
        return spec, "guarded" if guarded else "alone"
    return then_backup_spec(spec, horizon), "alone"


def _steps(po: str, w: WorldState, horizon: int, po3_steps: int) -> int:
    if po == "PO3":
        return po3_steps
    # the AC's k periods at up to +5 m/s², then the backup from there to a stop, then standing
    v = w.ego.speed_mps + 5.0 * 0.5 * horizon
    return horizon + int(math.ceil(v / 2.5)) + 1 + PO4_STANDING_STEPS


def _realised(beh: Behaviour, obs: Any, v0: float) -> bool:
    """The behaviour happened in the run (a lane change changed the vehicle's lane, a stop
    reached < 0.5 m/s, braking slowed it by 1 m/s or stopped it, acceleration raised it by
    1 m/s or held the cap)."""
    k = _kind(beh.name)
    if k == "lane-change":
        return obs.changed_lane(0)
    if k == "queue-stop":
        return obs.min_speed(0) < 0.5
    if k in ("brake-now", "brake-delayed"):
        return obs.min_speed(0) <= max(v0 - 1.0, 0.05)
    return obs.max_speed(0) >= min(v0 + 1.0, 40.0 - 0.01)


def sample_cell(po: str, cell: Cell, region: Region, spec: dict[str, Any], *, guarded: bool = True,
                horizon: int = 1, n_random: int = DEFAULT_PROVEN_SAMPLES, seed: int = 0,
                po3_steps: int = PO3_STEPS, lanes: int = 3) -> dict[str, Any]:
    """Run the proven ``cell`` of ``po`` ("PO3" or "PO4") at its corners, centre and
    ``n_random`` points under every behaviour (module docstring). Returns ``{"points",
    "samples", "passed", "skipped", "by_behaviour": {name: {"run", "passed", "realised",
    "skipped"}}, "failure"}``; ``failure`` (``None`` when every sample passed) holds the
    behaviour, the point, the violation and the trace (``Trace.to_dict``). Stops at the
    first failure. ``other_caused_collisions`` counts the passed runs that ended in a collision
    the other vehicle was responsible for (docs/assumptions.md's rules: not the ego's failure)."""
    from rta.highway.cell_sim import run_observed
    from rta.trace import Trace, with_violation

    if po not in ("PO3", "PO4"):
        raise InvalidInputError(f"sample_cell: expected po 'PO3' or 'PO4', got {po!r}")
    if n_random < 0 or horizon < 1 or po3_steps < 1:
        raise InvalidInputError(
            f"sample_cell: expected n_random >= 0, horizon >= 1, po3_steps >= 1, got {n_random}, {horizon}, {po3_steps}"
        )
    rng = np.random.default_rng([seed, 31, 3 if po == "PO3" else 4, cell.i, cell.j])
    points = cell.samples(region, n_random, rng)
    ctrl, role = _driver(po, spec, guarded, horizon)
    out: dict[str, Any] = {"points": len(points), "samples": 0, "passed": 0, "skipped": 0, "by_behaviour": {},
                           "failure": None}
    for p_i, w in enumerate(points):
        for beh in behaviours(region, rng):
            slot = out["by_behaviour"].setdefault(_kind(beh.name), {"run": 0, "passed": 0, "realised": 0,
                                                                    "skipped": 0, "other_caused_collisions": 0})
            world = w
            if beh.standing is not None:
                we = _extended(po, w, beh.standing, spec, horizon, lanes)
                if we is None:
                    slot["skipped"] += 1
                    out["skipped"] += 1
                    continue
                world = we
            tr = Trace(ctrl, role, world=world.to_dict(), lanes=lanes, disturbance=beh.disturbance,
                       steps=_steps(po, w, horizon, po3_steps), horizon_periods=horizon,
                       obligation=f"{po} proven-cell sample ({beh.name})")
            res, obs = run_observed(tr)
            if res.error is not None:
                raise res.error  # the controller raised: an error of the cell, not a sample failure
            slot["run"] += 1
            out["samples"] += 1
            slot["realised"] += int(_realised(beh, obs, w.others[0].speed_mps))
            # a collision the other vehicle caused is outside what the obligations promise (the
            # responsibility rules), not a failure: counted so that it is seen
            slot["other_caused_collisions"] += int(res.collided and not res.ego_caused)
            if not res.ok:
                out["failure"] = {"behaviour": beh.name, "point": p_i, "violation": res.why,
                                  "trace": with_violation(tr, res).to_dict()}
                return out
            slot["passed"] += 1
            out["passed"] += 1
    return out


def failed_record(record: dict[str, Any], failure: dict[str, Any], trace_file: str) -> dict[str, Any]:
    """A proven cell's report record turned into an error by a failed sample."""
    why = (f"PROVEN BY REACHABLE SETS BUT A SAMPLE FAILED in highway-env ({failure['behaviour']}, point "
           f"{failure['point']}): {failure['violation']}; trace {trace_file}; the proof said: {record['detail']}")
    return {**record, "status": "error", "detail": why, "rests_on": None}


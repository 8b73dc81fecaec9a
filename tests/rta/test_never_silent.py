"""The guarantee is never silent: every way highway-env's vehicles were found to leave the model
either stays inside it (the shielded ego unharmed, the decisions unchanged) or is reported by the
runtime premise check, at or before the step it matters — run through the shield on highway-env's
own vehicles (``docs/assumptions.md``, "Never silent").

Each scenario is built with ``env_from_world`` plus an ``IDMVehicle`` placed by hand (MOBIL's
decision forced through its ``target_lane_index`` or left to its own timer); the ego stands (the
agent brakes), as in the cases found."""

from __future__ import annotations

import pytest

from reach.errors import GuaranteeVoidError
from rta import Assumptions, OrcaDrive, VehicleState, WorldState
from rta.highway.scenario import env_from_world
from rta.highway.shield import SimplexShield

from highway_env.vehicle.behavior import IDMVehicle  # noqa: E402  (after rta: the env registry)

BRAKE = [-1.0, 0.0]  # the agent's normalised action: full braking, no steering


def _scene(ego: VehicleState, fixed: tuple[VehicleState, ...], idm: dict, **shield_kw):
    env = env_from_world(WorldState(ego, fixed))
    road = env.unwrapped.road
    c = IDMVehicle(road, [idm["x"], idm["y"]], 0.0, idm["v"], target_speed=idm.get("target", 15.0))
    c.enable_lane_change = idm.get("mobil", False)
    if "target_lane" in idm:
        c.target_lane_index = ("0", "1", idm["target_lane"])
    if "timer" in idm:
        c.timer = idm["timer"]
    road.vehicles.append(c)
    return env, c, SimplexShield(env, baseline=OrcaDrive(), horizon_periods=1, **shield_kw)


def _index(env, c) -> int:
    return [v for v in env.unwrapped.road.vehicles if v is not env.unwrapped.vehicle].index(c)


# ---------------------------------------------------------------- 1. reversing mid lane change
@pytest.mark.parametrize(("behind_m", "speed_mps", "block_m"), [(4.0, 2.5, 7.0), (4.0, 3.0, 8.0), (4.5, 2.0, 7.0),
                                                                (4.5, 1.5, 7.0)])
def test_a_vehicle_reversing_mid_change_into_the_standing_ego_is_reported_first(behind_m, speed_mps, block_m) -> None:
    """C in lane 1 changes to lane 2 (away from the standing ego in lane 0, ``behind_m`` behind
    it); both lanes are blocked ``block_m`` ahead, so IDM (the minimum over both lanes) stops C
    and reverses it, and at v < 0 ``steering_control`` swings C's front toward the ego's lane.
    Outside the model: the ego is hit — and the premise check names C at or before that step
    (before the fix: hit with nothing reported in 24 of 36 such variants)."""
    env, c, sh = _scene(VehicleState(100.0 - behind_m, 0.0, 0.0, 0.0),
                        tuple(VehicleState(100.0 + block_m, y, 0.0, 0.0, crashed=True) for y in (4.0, 8.0)),
                        {"x": 100.0, "y": 4.0, "v": speed_mps, "target_lane": 2})
    first_report = hit = None
    for k in range(20):
        _, _, terminated, truncated, info = sh.step(BRAKE)
        r = info["rta"]
        if first_report is None and any(v["vehicle"] == _index(env, c) for v in r["assumption_violations"]):
            first_report = k
        if "collision" in r:
            hit = (k, r["collision"], r["guarantee"])
            break
        if terminated or truncated:
            break
    env.close()
    assert hit is not None, "the scenario should reach the ego (it is outside the model)"
    assert hit[1]["premise_reported"] and first_report is not None and first_report <= hit[0], (first_report, hit)
    assert hit[2] != "failed"


# ---------------------------------------------------------------- 2. cut-ins ahead of a standing ego
@pytest.mark.parametrize("speed_mps", [4.0, 9.0])
@pytest.mark.parametrize("phase", range(5))
def test_every_cut_in_ahead_of_a_standing_ego_is_reported(speed_mps, phase) -> None:
    """MOBIL lets a vehicle in directly ahead of a standing ego (from 7.75 m, outside the model);
    its decision falls on each of the five sub-steps of a period (``phase``). The cut-in lands
    and is reported at or before the step its centre crosses into the ego's lane — also where it
    turns so gently within the period that the next decision takes it as changing (then the
    certificate's prediction, which it nests in, still excludes the ego's lane: before the
    nesting and the footprint check on every class, 5 of 20 such cut-ins were reported)."""
    env, c, sh = _scene(VehicleState(100.0, 4.0, 0.0, 0.0), (VehicleState(133.0, 0.0, 0.0, 0.0, crashed=True),),
                        {"x": 103.0, "y": 0.0, "v": speed_mps, "mobil": True, "timer": 1.05 - 0.1 * phase})
    ego = env.unwrapped.vehicle
    reported = landed = None
    for k in range(12):
        info = sh.step(BRAKE)[4]
        if reported is None and any(v["vehicle"] == _index(env, c) for v in info["rta"]["assumption_violations"]):
            reported = k
        if landed is None and c.position[1] > 2.0 and c.position[0] > ego.position[0]:
            landed = k
    env.close()
    assert landed is not None, "MOBIL should let the vehicle in ahead of the standing ego"
    assert reported is not None and reported <= landed, (reported, landed)


# ---------------------------------------------------------------- 3. the prediction nests
@pytest.mark.parametrize("speed_mps", [2.0, 5.0])
@pytest.mark.parametrize("beside_m", [-3.0, 0.0, 3.0])
def test_a_change_away_from_the_standing_ego_does_not_drop_the_ac(speed_mps, beside_m) -> None:
    """A lane keeper beside the standing ego starts an ordinary change away from it. At the next
    decision it is "changing" (heading ±π/4 both sides, its occupancy 0.40-0.45 m from the ego):
    a wider prediction than the one the certificate rested on, with nothing physical behind it.
    The prediction nests in the certificate's (``premises.Prior``), so the AC keeps driving until
    the progress rule (liveness: the ego stood for 4 periods) hands over; nothing is reported.
    Without the nesting the monitor dropped to the backup at the second decision."""
    env, c, sh = _scene(VehicleState(100.0, 0.0, 0.0, 0.0), (),
                        {"x": 100.0 + beside_m, "y": 4.0, "v": speed_mps, "target": speed_mps, "target_lane": 2})
    sources, reports = [], 0
    for _ in range(4):
        r = sh.step(BRAKE)[4]["rta"]
        sources.append(r["source"])
        reports += len(r["assumption_violations"])
    assert c.position[1] > 4.5  # it did move away
    env.close()
    assert sources == ["ac"] * 4 and reports == 0, sources


# ---------------------------------------------------------------- 4. a model plainly wrong
def test_a_flood_of_premise_reports_voids_the_guarantee_loudly() -> None:
    """A model that says no vehicle ever brakes or accelerates, on dense queues that IDM brakes
    at once: the premise check reports vehicle after vehicle; past the flood threshold (more than
    20 reports over 10 decisions) the shield's ``info`` says the guarantee is void, and with
    ``on_flood="raise"`` the monitor raises a typed error."""
    frozen = Assumptions(accel_min_mps2=0.0, accel_max_mps2=0.0)
    world = WorldState(VehicleState(0.0, 0.0, 0.0, 10.0),
                       tuple(VehicleState(40.0 + 7.0 * i, 4.0 + 4.0 * (i % 2), 0.0, 15.0) for i in range(10)))

    def run(on_flood: str) -> list[str]:
        env = env_from_world(world)
        sh = SimplexShield(env, baseline=OrcaDrive(), assumptions=frozen, horizon_periods=1)
        sh.monitor.on_flood = on_flood
        try:
            return [sh.step(BRAKE)[4]["rta"]["guarantee"] for _ in range(10)]
        finally:
            env.close()

    seen = run("report")
    assert "outside" in seen and seen[-1] == "void", seen
    assert seen.index("outside") < seen.index("void")
    with pytest.raises(GuaranteeVoidError, match="guarantee is void"):
        run("raise")


def test_the_speed_premise_holds_at_highway_envs_speed_clip() -> None:
    """highway-env clips the acceleration only once a vehicle is above MAX_SPEED (40 m/s), so a
    vehicle accelerating at IDM's +6 m/s² (ACC_MAX) overshoots it by up to one sub-step of it
    (the cap of 40 m/s was reported as a speed violation): the declared cap covers the overshoot, so the premise
    check stays quiet on a vehicle that does nothing wrong."""
    from highway_env.vehicle.kinematics import Vehicle

    env = env_from_world(WorldState(VehicleState(0.0, 8.0, 0.0, 0.0), ()))
    road = env.unwrapped.road
    fast = Vehicle(road, [50.0, 0.0], 0.0, 38.5)
    fast.action = {"acceleration": IDMVehicle.ACC_MAX, "steering": 0.0}  # held: Vehicle.act keeps it
    # the shield models IDMVehicles (and refuses other classes at construction): a scripted
    # vehicle inside the model's bounds is added after, the premise check reads it as any other
    sh = SimplexShield(env, baseline=OrcaDrive(), horizon_periods=1)
    road.vehicles.append(fast)
    top, reports = 0.0, []
    for _ in range(8):
        r = sh.step(BRAKE)[4]["rta"]
        reports += r["assumption_violations"]
        top = max(top, fast.speed)
    env.close()
    assert top > 40.0, top  # the overshoot happened
    assert top <= Assumptions().speed_max_mps
    assert reports == [], reports


def test_the_step_that_leaves_the_model_reports_it() -> None:
    """The shield checks the world each step ends in: a vehicle driven at 10 m/s² (the model's
    bound is 6) is reported in the info of the very step it leaves the model — a step that ends
    the episode in a collision still says what led to it."""
    from highway_env.vehicle.kinematics import Vehicle

    env = env_from_world(WorldState(VehicleState(0.0, 8.0, 0.0, 0.0), ()))
    road = env.unwrapped.road
    sh = SimplexShield(env, baseline=OrcaDrive(), horizon_periods=1)
    rocket = Vehicle(road, [50.0, 0.0], 0.0, 10.0)
    rocket.action = {"acceleration": 10.0, "steering": 0.0}
    road.vehicles.append(rocket)
    first = sh.step(BRAKE)[4]["rta"]  # the first decision predicted it; the step's end shows it left
    env.close()
    assert {v["premise"] for v in first["assumption_violations"]} >= {"speed", "longitudinal"}, first
    assert first["guarantee"] == "outside"


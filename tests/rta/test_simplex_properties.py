"""Theorem 1's invariant over random traces in highway-env, with ORCA-Drive as BC behind the
monitor and random / constant / bang-bang / adversarial ACs, the shipped PPO and the PPO with
noise, with and without disturbances inside the assumption model (hypothesis).

The CI profile runs a few short traces; ``HYPOTHESIS_PROFILE=slow`` runs ``RTA_SLOW_FACTOR``
(default 20) times as many (``benchmarks/property_campaign.py`` reports them). A failing
example prints its trace and the command that replays it (``simplex-drive replay ...``).
Every checked trace is appended to ``$RTA_TRACE_LOG`` (JSON lines) when that is set.
"""

from __future__ import annotations

import json
import os
import time

from hypothesis import assume, given, note, settings
from hypothesis import strategies as st

from rta.testing import (
    TraceSpec,
    advanced_controller_specs,
    disturbances,
    run_trace,
    scenario_seeds,
    traffic_scenarios,
)


def budget(ci: int) -> int:
    if os.environ.get("HYPOTHESIS_PROFILE", "ci") == "ci":
        return ci
    return ci * int(os.environ.get("RTA_SLOW_FACTOR", "20"))


def check(spec: TraceSpec) -> None:
    note(f"trace: {spec.to_json()}")
    note(f"replay: {spec.replay_command()}")
    t0 = time.perf_counter()
    res = run_trace(spec)
    log = os.environ.get("RTA_TRACE_LOG")
    if log:
        with open(log, "a") as f:
            f.write(json.dumps({"spec": json.loads(spec.to_json()), "decisions": len(res.modes), "ok": res.ok,
                                "bc": res.modes.count("BC"), "seconds": round(time.perf_counter() - t0, 3)}) + "\n")
    assert res.ok, "; ".join(res.violations) + f"\nreplay with: {spec.replay_command()}"


@settings(max_examples=budget(3), deadline=None)
@given(scenario_seeds(), advanced_controller_specs(), st.sampled_from([4, 1]))
def test_invariant_holds_at_every_decision(scenario, ac, k) -> None:
    density, seed = scenario
    check(TraceSpec(density, seed, ac, horizon_periods=k, decisions=16))


@settings(max_examples=budget(2), deadline=None)
@given(scenario_seeds(), advanced_controller_specs(include=("ppo", "ppo-noise")), st.sampled_from([1, 4]))
def test_invariant_with_the_ppo_and_the_noisy_ppo(scenario, ac, k) -> None:
    density, seed = scenario
    check(TraceSpec(density, seed, ac, horizon_periods=k, decisions=16))


@settings(max_examples=budget(2), deadline=None)
@given(scenario_seeds(), advanced_controller_specs(include=("constant", "bang-bang", "adversarial", "ppo-noise")), disturbances())
def test_no_ego_caused_collision_under_disturbances(scenario, ac, dist) -> None:
    density, seed = scenario
    check(TraceSpec(density, seed, ac, disturbance=dist, horizon_periods=1, decisions=16))


@settings(max_examples=budget(2), deadline=None)
@given(traffic_scenarios(max_vehicles=8), advanced_controller_specs(include=("constant", "bang-bang", "adversarial")))
def test_invariant_on_drawn_traffic_scenarios(scenario, ac) -> None:
    from rta.spec import SafetySpec

    assume(SafetySpec(lanes=scenario.lanes).initial_state_ok(scenario.world).ok)  # condition (1)
    check(TraceSpec(scenario.density, 0, ac, horizon_periods=1, decisions=12, world=scenario.world.to_dict(),
                    lanes=scenario.lanes))

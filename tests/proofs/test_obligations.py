"""PO1 and PO2 certify the scenario and find planted counterexamples."""

from __future__ import annotations

from proofs.po1_initial_state import check_po1
from proofs.po2_latency import check_po2


def test_po1_certifies_the_scenarios_initial_states() -> None:
    r = check_po1(densities=(1.0, 2.0), seeds=range(3))
    assert r.holds and len(r.checked) == 6 and not r.counterexamples


def test_po1_finds_a_planted_unsafe_initial_state() -> None:
    """A spec that demands a 50 m clearance makes every dense layout a counterexample."""
    from rta.spec import SafetySpec

    r = check_po1(densities=(2.0,), seeds=range(2), spec=SafetySpec(clearance_m=50.0))
    assert not r.holds and r.counterexamples
    assert r.counterexamples[0]["replay"].startswith("rta.make_env(2.0, seed=")


def test_po2_latency_below_the_period() -> None:
    r = check_po2(episodes=1, steps=8)
    assert r.holds and r.measured["monitor_decision"]["max"] < 500.0


def test_po2_finds_a_slow_controller() -> None:
    import time

    class Slow:
        name = "slow"

        def command(self, world):
            time.sleep(0.6)
            return (0.0, 0.0)

        def command_set(self, ws):
            from reach import Interval

            return Interval([0.0, 0.0], [0.0, 0.0])

    r = check_po2(advanced=Slow(), episodes=1, steps=1)
    assert not r.holds and r.measured["advanced"]["max"] > 500.0

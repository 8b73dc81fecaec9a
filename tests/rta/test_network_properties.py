"""Theorem 1's invariant as the network monitor runs it, over random traces on merge-v0 and
roundabout-v0 (hypothesis draws the environment, the seed and the agent's actions, and shrinks a
failure to a minimal trace): at every decision that applied the agent's command, the certificate
it rests on holds when rechecked from scratch against every vehicle's full prediction, and the
ego's real state one period later — highway-env's own simulation — lies in the certificate's
flowpipe at that time; whenever the premises held, the ego is never in a collision while moving
and its centre never leaves the road."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("highway_env")

from tests.rta.test_network_monitor import ENVS, _recheck, _shield  # noqa: E402

# an agent's actions: anything in the action box, or gentle forward driving (which the monitor
# lets through on merge, so that the certified path is exercised)
_ACTION = st.one_of(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
                    st.tuples(st.floats(0.2, 1.0), st.floats(-0.05, 0.05)))


def _state(ego) -> np.ndarray:
    return np.array([ego.position[0], ego.position[1], ego.heading, ego.speed], dtype=float)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(ENVS), seed=st.integers(0, 40), actions=st.lists(_ACTION, min_size=3, max_size=8))
def test_the_invariant_holds_on_random_traces(name, seed, actions) -> None:
    from shapely.geometry import Point

    sh = _shield(name, seed)
    ego = sh.env.unwrapped.vehicle
    road = sh.monitor.road
    for a in actions:
        moving = abs(float(ego.speed)) > 1e-6
        _, _, term, trunc, info = sh.step(np.array(a, dtype=float))
        dec = sh.last_decision
        premises_held = not info["rta"]["premise_reports"] and not dec.premise_reports
        if dec.source == "ac":
            assert dec.certified
            _recheck(sh, dec)
            if premises_held and not ego.crashed:
                fp = dec.ac_certificate.flowpipe
                state = _state(ego)
                assert fp.step_sets[fp.substeps].contains_point(state, tol=1e-6), (state, dec.command)
        if premises_held:
            assert not (ego.crashed and moving), (name, seed, dec.reason)
            assert road.drivable_outer.contains(Point(float(ego.position[0]), float(ego.position[1])))
        if term or trunc or ego.crashed:
            break
    sh.close()


def test_the_certified_path_is_exercised_and_the_real_state_lands_in_its_flowpipe() -> None:
    """A gentle agent on merge-v0: the monitor applies its command (the certified path), and the
    ego's real state one period later lies in the certificate's flowpipe at that time, not in its
    start set (the check can fail)."""
    sh = _shield("merge-v0", 0)
    ego = sh.env.unwrapped.vehicle
    landed = []
    for _ in range(10):
        sh.step(np.array([0.6, 0.0]))
        dec = sh.last_decision
        if dec.source == "ac":
            _recheck(sh, dec)
            fp = dec.ac_certificate.flowpipe
            landed.append((fp.step_sets[fp.substeps].contains_point(_state(ego), tol=1e-6),
                           fp.step_sets[0].contains_point(_state(ego), tol=1e-6)))
    sh.close()
    assert len(landed) >= 2, landed
    assert all(end and not start for end, start in landed), landed

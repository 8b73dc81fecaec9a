"""The stopped-invariance lemma: its premises checked on the prediction over cells, and the
standing tail of ``SafetySpec.check`` that makes the monitor's finite check cover all later
times."""

from __future__ import annotations

import numpy as np
import pytest

from proofs import po_stopped
from reach import Interval, reach_bicycle
from rta.controllers import DUMMY_SLOW, OrcaDrive
from rta.monitor import RuntimeMonitor
from rta.world import VehicleState, WorldState


def _standing_check(other: VehicleState) -> tuple[bool, bool, str]:
    """A standing ego's one-period flowpipe against ``other``: (ok without the tail, ok with it,
    the tail's verdict) — the tail's far value read both from the decision's shared prediction
    (a cache, as the monitor runs) and from a two-point prediction (no cache): the same verdict."""
    mon = RuntimeMonitor(DUMMY_SLOW, OrcaDrive())
    w = WorldState(VehicleState(0.0, 4.0, 0.0, 0.0, lane=1), (other,))
    assert mon.spec.is_safe(w)
    ws = mon.world_set(w)
    fp = reach_bicycle(ws.ego_set, lambda S: Interval([0.0, 0.0], [0.0, 0.0]), 1, params=mon.params)
    a = mon.spec.check(fp, ws, mon.assumptions)
    b = mon.spec.check(fp, ws, mon.assumptions, standing_tail=True)
    ctx = mon.certifier.context(ws)
    c = mon.spec.check(fp, ws, mon.assumptions, standing_tail=True, context=ctx)
    assert any(v.times_s[-1] == mon.spec.STANDING_TAIL_S for v in ctx._grids.values())
    assert (c.ok, c.describe()) == (b.ok, b.describe())
    return a.ok, b.ok, b.describe()


def test_the_tail_covers_a_lateral_range_still_widening_after_the_stop() -> None:
    """A vehicle beside, in the next lane, 0.5 s after the decision its lateral range has not
    reached its lane band: the check up to the stop passes, the tail does not."""
    before, after, why = _standing_check(VehicleState(0.0, 9.25, 0.0, 0.0, lane=2))
    assert before and not after and why.startswith("standing"), why


def test_the_tail_covers_a_crashed_vehicle_rolling_back_after_the_stop() -> None:
    """A crashed vehicle 8 m ahead with a negative speed keeps rolling back after 0.5 s
    (highway-env's a = -v): the tail reads the lower of its bounds at the stop and later."""
    before, after, why = _standing_check(VehicleState(8.0, 4.0, 0.0, -3.0, lane=1, crashed=True))
    assert before and not after and why.startswith("standing"), why


def test_the_lemma_premises_hold_on_the_prediction() -> None:
    r = po_stopped.check_stopped(x_step_m=15.0, speeds=(0.0, 6.0, 20.0))
    assert r.holds and r.cells > 100, r.violations[:3]


def test_the_lemma_check_finds_a_prediction_that_rolls_back_for_ever(monkeypatch) -> None:
    """Planted: every predicted lower x bound drifts back at 1 cm/s for ever (a vehicle that
    may reverse without bound): the premise check must report it."""
    import rta.spec.prediction as pred

    real = pred.predict_others

    def drifting(*a, **k):
        p = real(*a, **k)
        p.occ_lo[:, :, 0] -= 0.01 * np.asarray(a[3])[None, :]
        return p

    monkeypatch.setattr(pred, "predict_others", drifting)
    r = po_stopped.check_stopped(x_step_m=45.0, speeds=(0.0, 20.0))
    assert not r.holds and "lower x bound" in r.violations[0]["why"]


@pytest.mark.parametrize("kw", [{"x_step_m": 0.0}])
def test_bad_grid_is_a_typed_error(kw) -> None:
    from reach.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="x_step_m"):
        po_stopped.check_stopped(**kw)

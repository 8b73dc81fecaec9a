"""The compiled policy period of the reach (``reach.solve.kernels._period_kernel``: the input's
augmentation, the Euler sub-steps and the order reduction in one call) equals the Python period
bit for bit: on random periods, and on the flowpipes of real decisions (a Table II episode
through the monitor), step sets and interval sets alike; the order reduction's choice of
generators is one (ties by index) whatever the sort."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reach import BicycleParams, Zonotope
from reach.solve import kernels, substep
from reach.solve.merge import _reduce_raw

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")

PRM = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    was = kernels.enabled()
    assert kernels.set_enabled(True), "the kernels did not compile or disagree with the reference"
    yield
    kernels.set_enabled(was)


def _run(c4, G4, u, shared, n_sub=5, dt=0.1, order=6.0):
    return kernels.period_kernel()(
        c4, G4, np.ascontiguousarray(u.center), np.ascontiguousarray(u.generators), shared, n_sub, dt, PRM.lr_m,
        PRM.min_speed_mps, PRM.max_speed_mps, PRM.steering_max_rad, substep._REL_MARGIN, substep._ABS_MARGIN,
        float(substep._REMAINDER_SCALE), substep._BETA_DD_MAX, order, 8)


def _random_period(rng: np.random.Generator):
    p = int(rng.integers(1, 45))
    v = float(rng.choice([rng.uniform(0.5, 19.5), 0.0, 20.0, rng.uniform(19.0, 21.0)]))
    G4 = rng.normal(0.0, 1.0, (4, p)) * rng.choice([0.0, 1e-7, 0.01, 0.2], size=(4, 1))
    G4[:, rng.random(p) < 0.15] = 0.0
    c4 = np.array([rng.uniform(-50, 300), rng.uniform(-2, 10), rng.normal(0, 0.1), v])
    shared = int(rng.choice([0, p]))
    q = int(rng.integers(0, 3))
    Gu = np.zeros((2, shared + q))
    if shared:
        Gu[:, :shared] = rng.normal(0.0, 0.05, (2, shared)) * (rng.random((2, 1)) < 0.7)
    if q:
        Gu[:, shared:] = rng.normal(0.0, 1.0, (2, q)) * rng.choice([0.0, 1e-9, 0.05, 0.5], size=(2, 1))
    smax = PRM.steering_max_rad
    d = float(rng.choice([rng.uniform(-smax, smax), smax, -smax, 0.0, rng.uniform(-1.2, 1.2)]))
    a = float(rng.choice([rng.uniform(-5, 3), -5.0, 3.0, 0.0]))
    return c4, G4, Zonotope(np.array([a, d]), Gu), shared


def _same_as_reference(c4, G4, u, shared, n_sub=5, dt=0.1, order=6.0) -> None:
    ref = kernels._period_reference(c4, G4, u, shared, n_sub, dt, PRM, order)
    got = _run(c4, G4, u, shared, n_sub, dt, order)
    assert got[0], "the kernel declined a finite period"
    ok, c, G, cin, Gin, pin, cns, Gfull, Gout, pout, _ = got
    for j, (rc, rG) in enumerate(ref):
        assert cns[j].tobytes() == rc.tobytes()
        assert np.ascontiguousarray(Gout[j, :, : pout[j]]).tobytes() == np.ascontiguousarray(rG).tobytes()
    rc, rG = ref[-1]
    assert c.tobytes() == rc.tobytes() and G.shape == rG.shape
    assert G.flags.f_contiguous == rG.flags.f_contiguous  # the layout decides the next period's sums
    assert np.ascontiguousarray(G).tobytes() == np.ascontiguousarray(rG).tobytes()


def test_random_periods_bit_identical() -> None:
    rng = np.random.default_rng(20261220)
    for _ in range(400):
        c4, G4, u, shared = _random_period(rng)
        _same_as_reference(c4, G4, u, shared, n_sub=int(rng.choice([1, 3, 5, 8])),
                           order=float(rng.choice([2.0, 4.0, 6.0, 8.0])))


def test_the_reduction_keeps_ties_by_index_in_their_order() -> None:
    """Five equal generators and a bigger one, reduced to keep two: the bigger one and the first
    of the equal ones, in their original order, the rest boxed — numpy and the kernel alike."""
    G = np.zeros((2, 6))
    G[:, 0] = [1.0, 1.0]
    G[:, 1] = [1.0, 1.0]
    G[:, 2] = [3.0, 3.0]
    G[:, 3] = [1.0, 1.0]
    G[:, 4] = [1.0, 1.0]
    G[:, 5] = [1.0, 1.0]
    G = np.asfortranarray(G)
    out = _reduce_raw(np.zeros(2), G, 2.0, slack=0)  # target 4: keep 4 - 2 = 2 columns
    assert out[:, 0].tolist() == [1.0, 1.0] and out[:, 1].tolist() == [3.0, 3.0]
    assert out[:, 2:].tolist() == [[4.0, 0.0], [0.0, 4.0]]
    got = kernels._reduce_f_kernel(G, 2.0, 0)
    assert np.ascontiguousarray(got).tobytes() == np.ascontiguousarray(out).tobytes()


def test_non_finite_periods_are_declined() -> None:
    G4 = np.zeros((4, 2))
    u = Zonotope(np.array([0.0, 0.0]), np.zeros((2, 0)))
    assert not _run(np.array([0.0, 0.0, math.nan, 10.0]), G4, u, 0)[0]
    G4[1, 1] = math.inf
    assert not _run(np.array([0.0, 0.0, 0.0, 10.0]), G4, u, 0)[0]


def test_the_flowpipes_of_real_decisions_are_unchanged(monkeypatch: pytest.MonkeyPatch) -> None:
    """The recovery flowpipes of a Table II episode's decisions (the AC's first period, then
    the backup's closed-loop input law) and the AC's horizon set: compiled and reference equal
    in every step set and interval set."""
    from rta import closed_loop
    from rta.certify import Certifier
    from rta.controllers import ActuatorLimits
    from rta.evaluation import make_controller
    from rta.highway import make_env

    captured: list[tuple[Zonotope, object]] = []
    orig = Certifier.recovery_flowpipe_from

    def spy(self, S0, first):
        captured.append((self, S0, first))
        return orig(self, S0, first)

    monkeypatch.setattr(Certifier, "recovery_flowpipe_from", spy)
    ctrl = make_controller("simplex/ppo-shield", 1, "filter")
    ctrl.reset()
    env = make_env(1.5, seed=3)
    for _ in closed_loop.run(env, closed_loop.policy(ctrl), 12, limits=ActuatorLimits()):
        pass
    monkeypatch.undo()
    assert len(captured) >= 20
    for cert, S0, first in captured[:60]:
        fp_c = cert.recovery_flowpipe_from(S0, first)
        with monkeypatch.context() as m:
            m.setattr(kernels, "euler_substep", None)
            assert kernels.period_kernel() is None
            fp_r = cert.recovery_flowpipe_from(S0, first)
        for a, b in zip(fp_c.step_sets, fp_r.step_sets, strict=True):
            assert a.center.tobytes() == b.center.tobytes() and a.generators.tobytes() == b.generators.tobytes()
        for a, b in zip(fp_c.interval_sets, fp_r.interval_sets, strict=True):
            assert a.center.tobytes() == b.center.tobytes() and a.generators.tobytes() == b.generators.tobytes()


def test_the_braking_law_compiled_equals_its_reference() -> None:
    from reach.solve.laws import brake_heading_input

    rng = np.random.default_rng(11)
    for _ in range(500):
        p = int(rng.integers(0, 40))
        G = rng.normal(0.0, 1.0, (4, p)) * rng.choice([0.0, 1e-6, 0.05, 2.0], size=(4, 1))
        c = np.array([rng.uniform(0, 100), rng.uniform(-2, 10), rng.normal(0, 0.1),
                      float(rng.choice([rng.uniform(0, 25), 2.5, 0.0, rng.uniform(2.0, 3.0)]))])
        brake, k_psi, period = float(rng.choice([5.0, 3.0, 6.5])), float(rng.uniform(0.1, 2.0)), 0.5
        rc, rG = brake_heading_input(c, G, brake, k_psi, period)
        kc, kG = kernels._brake_heading_kernel(c, G, brake, k_psi, period)
        assert rc.tobytes() == kc.tobytes() and rG.tobytes() == kG.tobytes()


@pytest.mark.parametrize("first", [None, (3.0, 0.05), (-5.0, -0.1), "box"])
def test_a_whole_backup_flowpipe_compiled_equals_the_python_loop(monkeypatch: pytest.MonkeyPatch, first) -> None:
    """The flowpipe under the braking law in one compiled call against the Python loop (the
    law's Python input sets, the Python sub-steps), from many start sets."""
    from reach import Interval, reach_bicycle
    from reach.solve.laws import BrakeHeadingLaw

    rng = np.random.default_rng(3)
    for _ in range(25):
        v0 = float(rng.choice([0.0, 0.4, rng.uniform(1, 24), 20.0]))
        r = [rng.uniform(0, 0.5), rng.uniform(0, 0.5), rng.uniform(0, 0.05), rng.uniform(0, 0.6) if v0 else 0.0]
        S0 = Interval.from_center_radius([rng.uniform(0, 50), rng.uniform(0, 8), rng.normal(0, 0.05), v0], r)
        if first == "box":
            U = Interval([-1.0, -0.05], [2.0, 0.05])
        else:
            U = None if first is None else Interval([first[0], first[1]], [first[0], first[1]])
        law = BrakeHeadingLaw(5.0, 0.8, 0.5, U)
        n = int(rng.integers(1, 14))
        fp_c = reach_bicycle(S0, law, n, params=PRM, order=6.0)
        with monkeypatch.context() as m:
            m.setattr(kernels, "euler_substep", None)
            assert kernels.flowpipe_kernel() is None
            fp_r = reach_bicycle(S0, law, n, params=PRM, order=6.0)
        for a, b in zip(fp_c.step_sets, fp_r.step_sets, strict=True):
            assert a.center.tobytes() == b.center.tobytes() and a.generators.tobytes() == b.generators.tobytes()
        for a, b in zip(fp_c.interval_sets, fp_r.interval_sets, strict=True):
            assert a.center.tobytes() == b.center.tobytes() and a.generators.tobytes() == b.generators.tobytes()


def test_the_interval_sets_of_a_compiled_flowpipe_asked_after_the_switch_is_off(monkeypatch: pytest.MonkeyPatch) -> None:
    """The chords of a compiled backup flowpipe are computed when the interval sets are first
    asked for; with the compiled path switched off by then, the Python loop gives them: the
    same sets either way."""
    from reach import Interval, reach_bicycle
    from reach.solve.laws import BrakeHeadingLaw

    S0 = Interval.from_center_radius([0.0, 4.0, 0.01, 15.0], [0.3, 0.3, 0.02, 0.3])
    law = BrakeHeadingLaw(5.0, 0.8, 0.5, Interval([1.0, 0.05], [1.0, 0.05]))
    a = reach_bicycle(S0, law, 6, params=PRM, order=6.0)
    b = reach_bicycle(S0, law, 6, params=PRM, order=6.0)
    ref_sets = a.interval_sets
    with monkeypatch.context() as m:
        m.setattr(kernels, "euler_substep", None)
        late = b.interval_sets
    for x, y in zip(ref_sets, late, strict=True):
        assert x.center.tobytes() == y.center.tobytes() and x.generators.tobytes() == y.generators.tobytes()

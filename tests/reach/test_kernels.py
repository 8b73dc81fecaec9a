"""The compiled Euler sub-step (reach.solve.kernels) equals its Python reference bit for bit,
on random sub-steps covering every branch of the speed clip and on the sub-steps of real
flowpipes (the backup's stop, the AC's horizon); the switch forces the reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reach import BicycleParams, Interval, reach_bicycle
from reach.solve import kernels, substep

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")

PRM = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    was = kernels.enabled()
    assert kernels.set_enabled(True), "the kernels did not compile or disagree with the reference"
    yield
    kernels.set_enabled(was)


def _kernel(c, G, dt, prm=PRM, scale=1.0):
    return kernels.euler_substep(c, G, dt, prm.lr_m, prm.min_speed_mps, prm.max_speed_mps, substep._REL_MARGIN,
                                 substep._ABS_MARGIN, scale, not G.flags.c_contiguous)


def _same(c, G, dt, prm=PRM) -> None:
    cn, Gn, chord = substep._euler_substep_reference(c, G, dt, prm)
    ok, kc, kfull, kG = _kernel(c, G, dt, prm)
    assert ok
    assert kG.shape == Gn.shape and kfull.shape == chord[3].shape
    assert kG.flags.f_contiguous == Gn.flags.f_contiguous and kG.flags.c_contiguous == Gn.flags.c_contiguous
    # bit for bit (the byte images, so that signed zeros count too)
    assert kc.tobytes() == cn.tobytes()
    assert kG.tobytes() == Gn.tobytes()
    assert kfull.tobytes() == chord[3].tobytes()


def _random_case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    p = int(rng.integers(0, 70))
    kind = rng.integers(0, 8)
    v = {0: rng.uniform(1, 19), 1: rng.uniform(19.5, 22), 2: rng.uniform(-1.5, 0.5), 3: 0.0,
         4: rng.uniform(5, 15), 5: rng.uniform(19.9, 20.1), 6: rng.uniform(-0.1, 0.1), 7: rng.uniform(0, 20)}[int(kind)]
    rv = {4: rng.uniform(8, 20), 3: 0.0}.get(int(kind), rng.uniform(0, 1.5))
    G = rng.normal(0.0, 1.0, (6, p)) * rng.choice([0.0, 1e-6, 0.01, 0.1], size=(6, 1))
    if p:
        w = rng.random(p)
        G[3] = rv * w / max(w.sum(), 1e-300) * rng.choice([-1.0, 1.0], p)
        G[:, rng.random(p) < 0.2] = 0.0  # zero columns, dropped by the sub-step
    a = rng.choice([rng.uniform(-5, 3), -5.0, 3.0, 0.0, -v / 0.5 if v > 0 else 0.0])
    beta_max = math.atan(0.5 * math.tan(PRM.steering_max_rad))
    b = rng.choice([rng.uniform(-beta_max, beta_max), beta_max, -beta_max, 0.0])
    c = np.array([rng.uniform(-50, 300), rng.uniform(-2, 10), rng.normal(0, 0.1), v, a, b])
    return c, np.ascontiguousarray(G)


def test_random_substeps_bit_identical() -> None:
    rng = np.random.default_rng(30)
    branches = {"inside": 0, "beyond": 0, "straddle": 0, "both": 0}
    for _ in range(3000):
        c, G = _random_case(rng)
        r = np.abs(G).sum(axis=1)
        lo, hi = c[3] - r[3], c[3] + r[3]
        key = ("inside" if lo >= 0 and hi <= 20 else "beyond" if lo > 20 or hi < 0
               else "both" if lo < 0 and hi > 20 else "straddle")
        branches[key] += 1
        dt = float(rng.choice([0.1, 0.05, 0.5 / 3]))
        _same(c, G, dt)
        _same(c, np.asfortranarray(G), dt)  # the layout of G[:, mask] (sequential row sums, strided ddot)
    assert min(branches.values()) > 50, branches


def test_the_sample_of_the_self_check_is_bit_identical() -> None:
    assert kernels.self_check()
    for c, G, dt in kernels._sample_substeps():
        _same(c, G, dt)


def test_pairwise_sum_is_numpys() -> None:
    rng = np.random.default_rng(3)
    for n in list(range(0, 300)) + [513, 1000, 4099]:
        a = np.abs(rng.standard_normal(n)) * 10.0 ** rng.uniform(-4, 4, n)
        assert kernels._sum(a) == float(a.sum())
        M = rng.standard_normal((6, n))
        r = np.abs(M).sum(axis=1)
        assert all(kernels._abs_sum(M[i].copy()) == r[i] for i in range(6))


def _recording() -> tuple[list, object]:
    calls: list = []
    orig = substep._euler_substep_reference

    def spy(c, G, dt, params):
        calls.append((c.copy(), G.copy(order="K"), dt, params))
        return orig(c, G, dt, params)

    return calls, spy


@pytest.mark.parametrize("v0", [0.0, 0.3, 4.0, 19.0, 20.0])
def test_flowpipes_of_the_backup_and_an_input_box_are_unchanged(monkeypatch: pytest.MonkeyPatch, v0: float) -> None:
    """Whole flowpipes (the sub-steps chained through the order reduction): the compiled path
    gives the reference's sets; every sub-step of the reference run, replayed through the
    kernel, is bit-identical."""
    from rta.certify import Certifier

    cert = Certifier()
    S0 = Interval.from_center_radius([0.0, 4.0, 0.01, v0], [0.3, 0.3, 0.02, 0.3 if v0 else 0.0])
    for first in (None, (3.0, 0.05), (-5.0, -0.1), (0.0, cert.params.steering_max_rad)):
        fp_c = cert.recovery_flowpipe_from(S0, first)
        calls, spy = _recording()
        monkeypatch.setattr(kernels, "euler_substep", None)
        monkeypatch.setattr(substep, "_euler_substep_reference", spy)
        fp_r = cert.recovery_flowpipe_from(S0, first)
        monkeypatch.undo()
        assert kernels.enabled()
        for a, b in zip(fp_c.step_sets, fp_r.step_sets, strict=True):
            assert a.center.tobytes() == b.center.tobytes() and a.generators.tobytes() == b.generators.tobytes()
        for a, b in zip(fp_c.interval_sets, fp_r.interval_sets, strict=True):
            assert a.center.tobytes() == b.center.tobytes() and a.generators.tobytes() == b.generators.tobytes()
        assert calls
        for c, G, dt, params in calls:
            _same(c, G, dt, params)
    U = Interval([-5.0, -PRM.steering_max_rad], [3.0, PRM.steering_max_rad])
    fp_c = reach_bicycle(S0, U, 3, params=PRM)
    monkeypatch.setattr(kernels, "euler_substep", None)
    fp_r = reach_bicycle(S0, U, 3, params=PRM)
    for a, b in zip(fp_c.step_sets, fp_r.step_sets, strict=True):
        assert a.center.tobytes() == b.center.tobytes() and a.generators.tobytes() == b.generators.tobytes()


def test_non_finite_sets_run_the_reference() -> None:
    c = np.array([0.0, 0.0, math.nan, 10.0, 0.0, 0.0])
    G = np.zeros((6, 2))
    ok, *_ = _kernel(c, G, 0.1)
    assert not ok
    with pytest.raises(ValueError):
        substep._euler_substep(c, G, 0.1, PRM)  # the reference's own error, as before


def test_non_contiguous_arrays_run_the_reference(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(5)
    c, G = _random_case(rng)
    Gs = np.hstack([G, G, np.ones((6, 3))])[:, ::2]  # neither C nor Fortran order
    called = []
    monkeypatch.setattr(kernels, "euler_substep", lambda *a: called.append(1) or (False, None, None, None))
    got = substep._euler_substep(c, Gs, 0.1, PRM)
    ref = substep._euler_substep_reference(c, Gs, 0.1, PRM)
    assert not called
    assert got[1].tobytes() == ref[1].tobytes()


def test_the_switch_forces_the_reference(monkeypatch: pytest.MonkeyPatch) -> None:
    assert kernels.set_enabled(False) is False
    assert kernels.euler_substep is None and not kernels.enabled()
    assert kernels.set_enabled(True) and kernels.enabled()
    assert kernels.COMPILE_S is not None and kernels.COMPILE_S >= 0.0


def test_the_remainder_canary_reaches_the_kernel(monkeypatch: pytest.MonkeyPatch) -> None:
    """The soundness canary (``_REMAINDER_SCALE = 0``) acts on the compiled path too."""
    rng = np.random.default_rng(8)
    c, G = _random_case(rng)
    G = np.ascontiguousarray(G + 0.05)
    full = substep._euler_substep(c, G, 0.1, PRM)
    monkeypatch.setattr(substep, "_REMAINDER_SCALE", 0.0)
    cut = substep._euler_substep(c, G, 0.1, PRM)
    ref = substep._euler_substep_reference(c, G, 0.1, PRM)
    assert cut[1].tobytes() == ref[1].tobytes()
    assert np.abs(cut[1]).sum() < np.abs(full[1]).sum()

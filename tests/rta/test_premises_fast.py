"""The premise check, vectorised (``rta.spec.premises``), against its reference (the check as
it was, ``tests/rta/_premises_reference.py``): the same verdicts and the same floats — every
``PremiseViolation``, every ``Expectation`` and ``Prior`` field — on the calls a real episode
through the monitor makes and on the adversarial worlds of ``test_premises.py`` and
``test_never_silent.py``, each call's arguments captured as it is made and given to both."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

from rta.spec import premises
from tests.rta import _premises_reference as ref


def same(a: Any, b: Any) -> bool:
    """Equal to the bit: arrays of one dtype and shape and the same values (NaN equal to NaN),
    floats identical, dataclasses field by field, sequences and sets element by element."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)) or a.dtype != b.dtype or a.shape != b.shape:
            return False
        if a.dtype.kind == "f":
            return bool(np.array_equal(a, b, equal_nan=True)) and bool(np.array_equal(np.signbit(a), np.signbit(b)))
        return bool(np.array_equal(a, b))
    if type(a) is not type(b):
        return False
    if dataclasses.is_dataclass(a):
        # (a private field is a memo: Prior's index searches)
        return all(same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
                   if not f.name.startswith("_"))
    if isinstance(a, float):
        return (a == b and np.signbit(a) == np.signbit(b)) or (a != a and b != b)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    return a == b


@dataclasses.dataclass
class Capture:
    """Every call compared: ``calls[name]`` its arguments, ``differ`` the calls whose results differ."""

    calls: dict[str, list[tuple[tuple, dict]]] = dataclasses.field(default_factory=dict)
    differ: list[tuple[str, tuple, dict]] = dataclasses.field(default_factory=list)
    keep: bool = False

    @property
    def count(self) -> int:
        return sum(len(v) for v in self.calls.values())


# the fast function (as an attribute of the premises module or of Prior) and its reference
PAIRS: dict[str, tuple[Any, str, Callable]] = {
    "check": (premises, "check", ref.check),
    "expect": (premises, "expect", ref.expect),
    "prior": (premises, "prior", ref.prior),
    "check_start": (premises, "check_start", ref.check_start),
    "Prior.clip": (premises.Prior, "clip", ref.clip),
    "Prior.tail": (premises.Prior, "tail", ref.tail),
}


@contextmanager
def compared() -> Iterator[Capture]:
    """While inside, every call of the premise check's functions (from the monitor, the spec, a
    test) runs both implementations on the same arguments and records whether they agree; the
    fast one's result is returned."""
    cap = Capture()
    saved = {}
    for name, (owner, attr, reference) in PAIRS.items():
        fast = owner.__dict__[attr]
        saved[name] = fast

        def wrapper(*args, _fast=fast, _ref=reference, _name=name, **kw):
            out = _fast(*args, **kw)
            want = _ref(*args, **kw)
            cap.calls.setdefault(_name, []).append((args, kw) if cap.keep else ((), {}))
            if not same(out, want):
                cap.differ.append((_name, args, kw))
            return out

        setattr(owner, attr, wrapper)
    try:
        yield cap
    finally:
        for name, (owner, attr, _) in PAIRS.items():
            setattr(owner, attr, saved[name])


def run_episodes(seeds: tuple[int, ...] = (0,), steps: int = 40, density: float = 1.5) -> None:
    from rta import closed_loop
    from rta.controllers import ActuatorLimits
    from rta.evaluation import make_controller
    from rta.highway import make_env

    for seed in seeds:
        ctrl = make_controller("simplex/ppo-shield", 1, "switch")
        ctrl.reset()
        env = make_env(density, seed=seed)
        for _ in closed_loop.run(env, closed_loop.policy(ctrl), steps, limits=ActuatorLimits()):
            pass


def run_adversarial() -> None:
    """The adversarial worlds: every test of ``test_premises.py`` and a selection of
    ``test_never_silent.py``'s scenarios (each premise, cut-ins, reversing mid change, the flood)."""
    from tests.rta import test_never_silent as ns
    from tests.rta import test_premises as tp

    for name in dir(tp):
        if name.startswith("test_"):
            getattr(tp, name)()
    ns.test_a_vehicle_reversing_mid_change_into_the_standing_ego_is_reported_first(4.0, 2.5, 7.0)
    ns.test_a_vehicle_reversing_mid_change_into_the_standing_ego_is_reported_first(4.5, 1.5, 7.0)
    for phase in (0, 2, 4):
        ns.test_every_cut_in_ahead_of_a_standing_ego_is_reported(4.0, phase)
    ns.test_every_cut_in_ahead_of_a_standing_ego_is_reported(9.0, 1)
    for beside in (-3.0, 3.0):
        ns.test_a_change_away_from_the_standing_ego_does_not_drop_the_ac(2.0, beside)
    ns.test_a_flood_of_premise_reports_voids_the_guarantee_loudly()
    ns.test_the_speed_premise_holds_at_highway_envs_speed_clip()
    ns.test_the_step_that_leaves_the_model_reports_it()


def time_calls(cap: Capture, repeat: int = 3) -> dict[str, tuple[int, float, float]]:
    """Per function: (calls, reference µs per call, fast µs per call), the best of ``repeat``."""
    out = {}
    for name, calls in cap.calls.items():
        owner, attr, reference = PAIRS[name]
        fast = owner.__dict__[attr]
        best = []
        for fn in (reference, fast):
            ts = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                for args, kw in calls:
                    fn(*args, **kw)
                ts.append(time.perf_counter() - t0)
            best.append(min(ts) / max(len(calls), 1) * 1e6)
        out[name] = (len(calls), best[0], best[1])
    return out


def test_an_episode_through_the_monitor_gives_the_same_floats() -> None:
    with compared() as cap:
        run_episodes((0,), steps=25)
    assert cap.calls.get("check") and cap.calls.get("expect") and cap.calls.get("prior") and cap.calls.get("Prior.clip")
    assert not cap.differ, [d[0] for d in cap.differ]


def test_the_adversarial_worlds_give_the_same_floats() -> None:
    with compared() as cap:
        run_adversarial()
    assert cap.count > 100
    assert not cap.differ, [d[0] for d in cap.differ]


def _perturbed(expected: premises.Expectation, world, spec, j: int):
    """Worlds with one vehicle moved to either side of each premise's threshold (the centre's
    x, the speed, the occupancy's y edges, the heading, each lane's centre): the screen's edges."""
    from rta.world import WorldState

    p = expected.prediction
    pairs, _ = ref._match(expected, world)
    for i, k in pairs[:: max(1, len(pairs) // 5)]:
        o = world.others[i]
        lo, hi = p.centre_lo[k, j], p.centre_hi[k, j]
        moves: list[dict[str, float]] = []
        for d in (-1e-7, 1e-7, 1e-3, 0.5):
            t = ref._TOL + d
            moves += [{"x_m": float(lo[0]) - t}, {"x_m": float(hi[0]) + t},
                      {"speed_mps": float(p.speed_lo[k, j]) - t}, {"speed_mps": float(p.speed_hi[k, j]) + t},
                      {"y_m": float(p.occ_lo[k, j, 1]) + o.width_m / 2 - t},
                      {"y_m": float(p.occ_hi[k, j, 1]) - o.width_m / 2 + t},
                      {"x_m": float(p.occ_lo[k, j, 0]) + o.length_m / 2 - t}]
        moves += [{"heading_rad": h} for h in (-0.3, -0.05, 0.05, 0.3)]
        moves += [{"y_m": spec.lane_center(ln) + dy} for ln in range(spec.lanes) for dy in (-1.5, 0.0, 1.5)]
        moves += [{"x_m": world.ego.x_m + dx, "y_m": world.ego.y_m + dy} for dx in (-6.0, 3.0, 8.0) for dy in (-3.0, 3.0)]
        for mv in moves:
            others = list(world.others)
            others[i] = dataclasses.replace(o, **mv)
            yield WorldState(world.ego, tuple(others), time_s=world.time_s)


def test_worlds_at_each_premises_edge_give_the_same_floats() -> None:
    """Every captured check's world with one vehicle moved to either side of a threshold (a
    screen that missed a violation, or read the wrong column, differs here)."""
    with compared() as cap:
        cap.keep = True
        run_episodes((0,), steps=12)
    found: set[str] = set()
    n = 0
    for (expected, world, spec), kw in cap.calls["check"][::2]:
        if expected is None:
            continue
        j = ref._column(expected, world, kw.get("elapsed_s"))
        if j is None:
            continue
        for w in _perturbed(expected, world, spec, j):
            got, want = premises.check(expected, w, spec, **kw), ref.check(expected, w, spec, **kw)
            assert same(got, want), (got, want)
            assert same(premises.prior(expected, w, spec, frozenset(), got), ref.prior(expected, w, spec, frozenset(), want))
            found |= {v.premise for v in want}
            n += 1
    assert n > 500
    assert {"longitudinal", "speed", "footprint", "band"} <= found, found


def test_the_memoised_arrays_give_the_same_floats_however_made() -> None:
    """The check and the prior on an expectation whose arrays are made by ``expect``, made
    again from its intervals (an expectation made elsewhere), with a vehicle given a fourth
    allowed interval (wider rows) or none of its own band's neighbours, and on a world checked
    a second time (the memoised match): each the reference's; the scene's directly-ahead
    verdicts of every vehicle at once the per-vehicle ones."""
    from rta.spec import premise_scene

    with compared() as cap:
        cap.keep = True
        run_episodes((0,), steps=12)
    n = 0
    for (expected, world, spec), kw in cap.calls["check"]:
        if expected is None:
            continue
        iv = list(expected.y_allowed)
        wide = ((-50.0, -40.0), *iv[0], (40.0, 50.0)) if len(iv[0]) == 3 else (*iv[0], (-50.0, -40.0), (40.0, 50.0))
        variants = [expected, dataclasses.replace(expected), dataclasses.replace(expected, y_allowed=(wide, *iv[1:])),
                    dataclasses.replace(expected, y_allowed=tuple((ivals[0],) for ivals in iv))]
        for e in variants:
            for _ in range(2):
                got, want = premises.check(e, world, spec, **kw), ref.check(e, world, spec, **kw)
                assert same(got, want), (got, want)
                assert same(premises.prior(e, world, spec, frozenset(), got), ref.prior(e, world, spec, frozenset(), want))
                n += 1
        scene = premise_scene._scene(world, spec)
        for lane in range(spec.lanes):
            assert scene.ahead(lane).tolist() == [ref._directly_ahead(world, i, spec, lane)
                                                  for i in range(len(world.others))]
    assert n > 50

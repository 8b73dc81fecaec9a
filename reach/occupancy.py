"""2-D occupancy of vehicle footprints, and the clearance between two occupancies.

* :func:`ego_occupancy`: the footprint (length x width rectangle, rotated by the heading)
  over a 4-D state set (a step set or an interval set of a :class:`~reach.Flowpipe`).
* :func:`other_vehicle_reach` / :func:`other_vehicle_occupancy`: another vehicle's
  reachable occupancy under a bounded-acceleration, bounded-speed, bounded-heading,
  no-reversing assumption (:class:`OtherVehicleBounds`), on a straight road along +x.
* :func:`clearance`: whether two 2-D occupancies are disjoint, and a lower bound on the gap.

Every function returns an over-approximation of the true occupancy (stated per function).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from reach._validate import as_vector, check_positive_float
from reach.errors import InvalidInputError, ShapeError
from reach.sets.zonotope import Interval, Zonotope
from reach.solve import predict_kernels as _pk

__all__ = [
    "ego_occupancy_hulls",
    "footprint_offsets",
    "ego_occupancy",
    "OtherVehicleBounds",
    "other_vehicle_reach",
    "other_vehicle_reach_bounds",
    "other_vehicles_reach_bounds",
    "other_vehicle_occupancy",
    "other_vehicle_occupancy_bounds",
    "other_vehicle_footprint_pad",
    "motion_direction_max_rad",
    "Clearance",
    "clearance",
]


def _rect_half_extents(length_m: float, width_m: float, dpsi_rad: float) -> tuple[float, float]:
    """Half-extents, in a frame rotated by ``psi_c``, of ``R(d) rect`` over ``|d| <= dpsi``.

    Sound: ``|qx cos d - qy sin d| <= L/2 + W/2 sin(dpsi)`` and
    ``|qx sin d + qy cos d| <= L/2 sin(dpsi) + W/2`` for ``dpsi < pi/2``; beyond, the
    circumscribed circle.
    """
    if dpsi_rad >= math.pi / 2:
        r = 0.5 * math.hypot(length_m, width_m)
        return r, r
    s = math.sin(dpsi_rad)
    return 0.5 * length_m + 0.5 * width_m * s, 0.5 * length_m * s + 0.5 * width_m


def footprint_offsets(
    heading_center_rad: float, heading_radius_rad: float, length_m: float, width_m: float
) -> Zonotope:
    """A 2-D zonotope containing ``{R(psi) q : |psi - psi_c| <= r, q in rect}``.

    Over-approximation (exact when ``r = 0``): the rotated box of :func:`_rect_half_extents`.
    """
    hx, hy = _rect_half_extents(length_m, width_m, max(heading_radius_rad, 0.0))
    cpsi, spsi = math.cos(heading_center_rad), math.sin(heading_center_rad)
    Rm = np.array([[cpsi, -spsi], [spsi, cpsi]])
    return Zonotope._trusted(np.zeros(2), Rm @ np.diag([hx, hy]))


def ego_occupancy(state_set: Zonotope, length_m: float = 5.0, width_m: float = 2.0) -> Zonotope:
    """The footprint's occupancy over a 4-D state set (x_m, y_m, heading_rad, speed_mps).

    Returns ``proj_xy(S) + footprint_offsets(heading range of S)``. Over-approximation: the
    footprint offset is taken independent of the position.
    """
    if not isinstance(state_set, Zonotope):
        raise InvalidInputError(
            f"ego_occupancy: expected a reach.Zonotope over the 4-D state, got {type(state_set).__name__}"
        )
    if state_set.dim < 3:
        raise ShapeError(
            f"ego_occupancy: expected a set over (x, y, heading, ...), got dimension {state_set.dim}"
        )
    L = check_positive_float(length_m, where="ego_occupancy", name="length_m")
    W = check_positive_float(width_m, where="ego_occupancy", name="width_m")
    c, G = state_set.center, state_set.generators
    r_psi = float(np.abs(G[2]).sum())
    off = footprint_offsets(float(c[2]), r_psi, L, W)
    return Zonotope._trusted(c[:2], np.hstack([G[:2], off.generators]))


def ego_occupancy_hulls(
    state_sets: Sequence[Zonotope], length_m: float = 5.0, width_m: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """The interval hulls over (x, y) of :func:`ego_occupancy` of each set, as arrays
    ``(lower, upper)`` of shape ``(n, 2)``: the same boxes as
    ``ego_occupancy(S).interval_hull()``, without building the zonotopes. Compiled
    (:mod:`reach.solve.predict_kernels`, equal to the last bit to the Python reference) while
    ``reach.solve.kernels`` is enabled."""
    if _pk.active():
        return _ego_occupancy_hulls_compiled(state_sets, length_m, width_m)
    return _ego_occupancy_hulls_reference(state_sets, length_m, width_m)


def _ego_occupancy_hulls_reference(
    state_sets: Sequence[Zonotope], length_m: float = 5.0, width_m: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ego_occupancy_hulls` in Python: the reference of the compiled kernel."""
    L = check_positive_float(length_m, where="ego_occupancy_hulls", name="length_m")
    W = check_positive_float(width_m, where="ego_occupancy_hulls", name="width_m")
    n = len(state_sets)
    lo = np.empty((n, 2))
    hi = np.empty((n, 2))
    for j, S in enumerate(state_sets):
        if not isinstance(S, Zonotope) or S.dim < 3:
            raise InvalidInputError(f"ego_occupancy_hulls: expected 4-D reach.Zonotope state sets, got {S!r} at {j}")
        c, G = S.center, S.generators
        absG = np.abs(G[:3])
        hx, hy = _rect_half_extents(L, W, max(float(absG[2].sum()), 0.0))
        cpsi, spsi = abs(math.cos(float(c[2]))), abs(math.sin(float(c[2])))
        rx = float(absG[0].sum()) + cpsi * hx + spsi * hy
        ry = float(absG[1].sum()) + spsi * hx + cpsi * hy
        lo[j, 0], hi[j, 0] = c[0] - rx, c[0] + rx
        lo[j, 1], hi[j, 1] = c[1] - ry, c[1] + ry
    return lo, hi


def _ego_occupancy_hulls_compiled(
    state_sets: Sequence[Zonotope], length_m: float = 5.0, width_m: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ego_occupancy_hulls` by the kernel ``predict_kernels.hulls`` (the same checks and
    errors as the reference; the generators' first three rows gathered into one array)."""
    L = check_positive_float(length_m, where="ego_occupancy_hulls", name="length_m")
    W = check_positive_float(width_m, where="ego_occupancy_hulls", name="width_m")
    n = len(state_sets)
    lo = np.empty((n, 2))
    hi = np.empty((n, 2))
    if n == 0:
        return lo, hi
    if all(type(S) is Zonotope for S in state_sets):
        # one concatenation of the centres and one of the generators (all of one dimension)
        gs = [S._G for S in state_sets]
        d = gs[0].shape[0]
        if d >= 3 and all(G.shape[0] == d for G in gs):
            C = np.concatenate([S._c for S in state_sets]).reshape(n, d)
            widths = np.array([G.shape[1] for G in gs], dtype=np.int64)
            _pk.hulls(C, np.concatenate(gs, axis=1), widths, L, W, 0.5 * math.hypot(L, W), lo, hi)
            return lo, hi
    cs = []
    blocks = []
    for j, S in enumerate(state_sets):
        if not isinstance(S, Zonotope) or S.dim < 3:
            raise InvalidInputError(f"ego_occupancy_hulls: expected 4-D reach.Zonotope state sets, got {S!r} at {j}")
        cs.append(S.center[:3])
        blocks.append(S.generators[:3])
    widths = np.array([G.shape[1] for G in blocks], dtype=np.int64)
    _pk.hulls(np.array(cs), np.concatenate(blocks, axis=1), widths, L, W, 0.5 * math.hypot(L, W), lo, hi)
    return lo, hi


@dataclass(frozen=True)
class OtherVehicleBounds:
    """The declared model of another vehicle's motion on a straight road along +x.

    Attributes:
        accel_min_mps2, accel_max_mps2: longitudinal acceleration bounds (min <= 0 <= max)
            while the vehicle is not crashed.
        speed_min_mps, speed_max_mps: speed bounds, ``0 <= min <= max`` of the kinematic
            bound (a vehicle moving backwards is covered by ``x_lower_alt_m`` of
            :func:`other_vehicle_reach_bounds`: the chain bound of the vehicles ahead).
        heading_max_rad: ``|heading| <= heading_max`` at all times (< pi/2).
        lateral_speed_max_mps: ``|dy/dt| <= this`` (``inf``: only the heading bound).
        y_min_m, y_max_m: the centre stays in this band (the road), or ``None``.
        length_m, width_m: the footprint.
        slip_max_rad: the largest slip angle ``|beta|`` (highway-env moves a vehicle along
            ``heading + beta``, ``beta = arctan(tan(delta) / 2)``; 0: along the heading).
        heading_gain_per_s, lateral_gain_per_s, heading_ref_max_rad, lateral_offset_max_m:
            highway-env's ``steering_control`` (``KP_HEADING``, ``KP_LATERAL``, the
            ``pi/4`` clip of the heading reference, and the largest lateral offset from the
            lane it steers to): they bound the slip by speed
            (:func:`motion_direction_max_rad`).
        crashed: highway-env's crashed vehicle (``a = -v``, steering 0): it moves at most
            ``v0 * min(t, 1 s)`` forward and never reverses (``x_lower_alt_m`` still applies).
        impact_push_max_m: how far a collision among other vehicles may push this one
            forward beyond its kinematic bound (half the overlap, highway-env's ``impact``).
        heading_from_steering: the direction of motion is bounded from the heading *now* and
            ``steering_control``'s reference (``heading_max_rad`` then bounds only the footprint's
            rotation): a lane-keeping vehicle may start a lane change at any time.
    """

    accel_min_mps2: float = -6.0
    accel_max_mps2: float = 6.0
    speed_min_mps: float = 0.0
    speed_max_mps: float = 40.0
    heading_max_rad: float = math.pi / 3
    lateral_speed_max_mps: float = math.inf
    y_min_m: float | None = None
    y_max_m: float | None = None
    length_m: float = 5.0
    width_m: float = 2.0
    slip_max_rad: float = 0.0
    heading_gain_per_s: float = 5.0
    lateral_gain_per_s: float = 1.0 / 0.6
    heading_ref_max_rad: float = math.pi / 4
    lateral_offset_max_m: float = math.inf
    crashed: bool = False
    impact_push_max_m: float = 0.0
    heading_from_steering: bool = False

    def __post_init__(self) -> None:
        w = "OtherVehicleBounds"
        if not self.accel_min_mps2 <= 0.0 <= self.accel_max_mps2:
            raise InvalidInputError(
                f"{w}: expected accel_min <= 0 <= accel_max, got {self.accel_min_mps2}, {self.accel_max_mps2}"
            )
        if not 0.0 <= self.speed_min_mps <= self.speed_max_mps or not math.isfinite(self.speed_max_mps):
            raise InvalidInputError(
                f"{w}: expected 0 <= speed_min <= speed_max < inf, got {self.speed_min_mps}, {self.speed_max_mps}"
            )
        if not 0.0 <= self.heading_max_rad < math.pi / 2:
            raise InvalidInputError(f"{w}: expected 0 <= heading_max < pi/2, got {self.heading_max_rad}")
        if not self.lateral_speed_max_mps >= 0.0:
            raise InvalidInputError(f"{w}: expected lateral_speed_max >= 0, got {self.lateral_speed_max_mps}")
        if (self.y_min_m is None) != (self.y_max_m is None) or (
            self.y_min_m is not None and self.y_max_m is not None and self.y_min_m > self.y_max_m
        ):
            raise InvalidInputError(
                f"{w}: expected y_min <= y_max, both or neither, got {self.y_min_m}, {self.y_max_m}"
            )
        if self.length_m <= 0 or self.width_m <= 0:
            raise InvalidInputError(f"{w}: expected a positive footprint, got {self.length_m} x {self.width_m}")
        if not 0.0 <= self.slip_max_rad < math.pi / 2:
            raise InvalidInputError(f"{w}: expected 0 <= slip_max < pi/2, got {self.slip_max_rad}")
        for name in ("heading_gain_per_s", "lateral_gain_per_s", "heading_ref_max_rad", "lateral_offset_max_m",
                     "impact_push_max_m"):
            if not getattr(self, name) >= 0.0:
                raise InvalidInputError(f"{w}: expected {name} >= 0, got {getattr(self, name)}")

    @cached_property
    def _kernel_row(self) -> tuple[float, ...]:
        """The parameters ``predict_kernels.reach_live`` reads (its columns ``P_*``), once per
        instance (the fields are frozen)."""
        has_y = self.y_min_m is not None and self.y_max_m is not None
        return (float(self.accel_min_mps2), float(self.accel_max_mps2), float(self.speed_min_mps),
                float(self.speed_max_mps), float(self.heading_max_rad), float(self.lateral_speed_max_mps),
                float(self.impact_push_max_m), float(self.y_min_m) if has_y else math.nan,  # type: ignore[arg-type]
                float(self.y_max_m) if has_y else math.nan, 1.0 if has_y else 0.0,  # type: ignore[arg-type]
                1.0 if self.slip_max_rad > 0.0 else 0.0)

    @cached_property
    def _steering_key(self) -> tuple[Any, ...]:
        """:func:`_direction_key`'s arguments after the heading, with ``heading_from_steering``
        and a heading now (once per instance)."""
        return (self.slip_max_rad, self.heading_gain_per_s, self.lateral_gain_per_s, self.heading_ref_max_rad,
                self.lateral_offset_max_m, self.length_m, True)


_SPEED_GRID = np.linspace(0.0, 60.0, 1201)  # 0.05 m/s


def _overshoot_rad(c: float, slip_max: float) -> float:
    """``max_{e >= 0} min(slip_max, arcsin(min(1, c e))) - e`` (how far the direction of
    motion ``psi + beta`` passes the heading reference), on a grid with a Lipschitz margin.
    Over-approximation."""
    if slip_max <= 0.0:
        return 0.0
    e = np.linspace(0.0, slip_max, 2001)
    f = np.minimum(slip_max, np.arcsin(np.minimum(1.0, c * e))) - e
    # derivative of arcsin(c e) while below slip_max: c / sqrt(1 - (c e)^2) <= c / cos(slip_max)
    lip = c / math.cos(slip_max) + 1.0
    return float(f.max() + 0.5 * lip * (e[1] - e[0]))


@functools.lru_cache(maxsize=16)
def _reference_and_overshoot(slip_max: float, k_h: float, k_lat: float, ref_max: float, offset_max: float,
                             length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The heading reference ``psi_ref(v)`` and the slip's overshoot over it at each speed of
    ``_SPEED_GRID``: the parts of :func:`_direction_table` that do not depend on the heading
    (computed once per vehicle model; the overshoot's grid search is the table's cost)."""
    ref = np.empty_like(_SPEED_GRID)
    over = np.empty_like(_SPEED_GRID)
    for i, v in enumerate(_SPEED_GRID.tolist()):
        if v <= 0.0 or not math.isfinite(offset_max):
            ref[i] = ref_max
        else:
            ref[i] = min(ref_max, math.asin(min(1.0, k_lat * offset_max / v)))
        c = math.inf if v <= 0.0 else 0.5 * length_m * k_h / v
        over[i] = slip_max if not math.isfinite(c) else _overshoot_rad(c, slip_max)
    return ref, over


@functools.lru_cache(maxsize=256)
def _direction_table(heading_max: float, slip_max: float, k_h: float, k_lat: float, ref_max: float,
                     offset_max: float, length_m: float, from_steering: bool = False) -> np.ndarray:
    """``motion_direction_max_rad`` on ``_SPEED_GRID`` (non-increasing in the speed).
    ``from_steering``: ``heading_max`` is the heading *now*; the heading later is bounded by
    ``max(heading now, psi_ref(v))`` (``steering_control`` moves it toward the reference without
    overshoot, and the reference at the lowest speed so far is the largest)."""
    if slip_max <= 0.0:
        out = np.full_like(_SPEED_GRID, heading_max)
    else:
        ref, over = _reference_and_overshoot(slip_max, k_h, k_lat, ref_max, offset_max, length_m)
        H = np.maximum(heading_max, ref) if from_steering else np.full_like(_SPEED_GRID, heading_max)
        out = np.minimum(H + slip_max, np.maximum(H, ref + over))
    # the grid point's value holds for every speed above it (up to the next grid point):
    # make it non-increasing from the left (the value at v covers [v, v + 0.05))
    return np.minimum(np.maximum.accumulate(out[::-1])[::-1], math.pi / 2)


def motion_direction_max_rad(
    speed_mps: Any, bounds: OtherVehicleBounds, heading_now_rad: float | None = None
) -> np.ndarray:
    """A bound on ``|heading + beta|``, the direction in which highway-env moves the vehicle,
    at each speed: ``min(h + slip_max, max(h, psi_ref(v) + overshoot(v)))`` with
    ``psi_ref(v) = min(ref_max, arcsin(k_lat * offset_max / v))`` and the overshoot of the
    slip ``beta = arcsin(L k_h (psi_ref - psi) / (2 v))`` (clipped to ``slip_max``) over the
    reference. Over-approximation (sound for every speed >= 0; the value of the grid point
    below the speed is used, and the table is non-increasing). With
    ``bounds.heading_from_steering`` and ``heading_now_rad``, ``h`` is ``max(|heading now|,
    psi_ref(v))`` and ``v`` must be the lowest speed since now."""
    b = bounds
    tab = _direction_table(
        *_direction_key(b, b.heading_max_rad, None if heading_now_rad is None else abs(heading_now_rad))
    )
    v = np.clip(np.asarray(speed_mps, dtype=float), 0.0, _SPEED_GRID[-1])
    idx = np.clip(np.searchsorted(_SPEED_GRID, v, side="right") - 1, 0, len(_SPEED_GRID) - 1)
    return tab[idx]


def _direction_key(b: OtherVehicleBounds, heading_bound: float, heading_now: float | None = None) -> tuple[Any, ...]:
    """The arguments of :func:`_direction_table` for a vehicle: with ``heading_from_steering``,
    the heading now rounded up to 0.01 rad (a sound key shared by nearby headings), else the
    heading bound."""
    if b.heading_from_steering and heading_now is not None:
        h = min(math.ceil(heading_now / 0.01 - 1e-12) * 0.01, math.pi / 2 - 1e-9)
        return (h, b.slip_max_rad, b.heading_gain_per_s, b.lateral_gain_per_s, b.heading_ref_max_rad,
                b.lateral_offset_max_m, b.length_m, True)
    return (float(min(heading_bound, math.pi / 2 - 1e-9)), b.slip_max_rad, b.heading_gain_per_s, b.lateral_gain_per_s,
            b.heading_ref_max_rad, b.lateral_offset_max_m, b.length_m, False)


def _x_lower_with_slip(
    v0: float, b: OtherVehicleBounds, t: np.ndarray, key: tuple[Any, ...] | None = None
) -> np.ndarray:
    """A lower bound on the x displacement over [0, t] when the vehicle moves along a direction
    within :func:`motion_direction_max_rad` of the road: ``int_0^t g(v_lo(tau)) dtau`` with
    ``g(v) = v cos(theta_max(v))`` (non-decreasing in v) and ``v_lo`` the slowest speed
    profile (``v0 + a_min tau``, at least ``speed_min``). A lower Riemann sum on a 0.01 s grid
    (``v_lo`` is non-increasing, so the sub-interval's right end is its minimum). Sound."""
    t = np.asarray(t, dtype=float)
    t_end = float(t.max()) if t.size else 0.0
    if t_end <= 0.0:
        return np.zeros_like(t)
    n = int(math.ceil(t_end / 0.01 - 1e-9))
    tau = np.linspace(0.0, n * 0.01, n + 1)
    vmin = min(b.speed_min_mps, v0)
    v_lo = np.maximum(v0 + b.accel_min_mps2 * tau, vmin)
    tab = _direction_table(*(key if key is not None else _direction_key(b, b.heading_max_rad)))
    vi = np.clip(np.searchsorted(_SPEED_GRID, np.clip(v_lo, 0.0, _SPEED_GRID[-1]), side="right") - 1, 0,
                 len(_SPEED_GRID) - 1)
    g = v_lo * np.cos(tab[vi])
    D = np.concatenate([[0.0], np.cumsum(g[1:] * 0.01)])
    idx = np.clip(np.floor(t / 0.01 + 1e-9).astype(int), 0, n)  # the grid time at or before t
    return D[idx]


def _travel_bounds(v0: float, b: OtherVehicleBounds, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact min / max path length over [0, t] under the speed and acceleration bounds."""
    t = np.asarray(t, dtype=float)
    hi = np.empty_like(t)
    lo = np.empty_like(t)
    vmax = max(b.speed_max_mps, v0)
    vmin = min(b.speed_min_mps, v0)
    # fastest: accelerate at a_max until vmax
    if b.accel_max_mps2 > 0:
        ts = (vmax - v0) / b.accel_max_mps2
        s_at = v0 * ts + 0.5 * b.accel_max_mps2 * ts * ts
        hi = np.where(t <= ts, v0 * t + 0.5 * b.accel_max_mps2 * t * t, s_at + vmax * (t - ts))
    else:
        hi = v0 * t
    if b.accel_min_mps2 < 0:
        ts = (v0 - vmin) / (-b.accel_min_mps2)
        s_at = v0 * ts + 0.5 * b.accel_min_mps2 * ts * ts
        lo = np.where(t <= ts, v0 * t + 0.5 * b.accel_min_mps2 * t * t, s_at + vmin * (t - ts))
    else:
        lo = v0 * t
    return lo, hi


def other_vehicle_reach_bounds(
    state: Any,
    bounds: OtherVehicleBounds,
    times_s: Any,
    *,
    position_error_m: float = 0.0,
    speed_error_mps: float = 0.0,
    x_lower_alt_m: Any = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Arrays ``(lower, upper)``, shape ``(T, 2)``: boxes over (x_m, y_m) containing the
    *centre* of another vehicle at each time (see :func:`other_vehicle_reach`).

    ``x_lower_alt_m`` (shape ``(T,)``, optional): another lower bound of the centre's x at each
    time, taken when lower — the chain bound of a vehicle that may run into, or back away from,
    the vehicles ahead of it (built by the caller from their bounds)."""
    where = "other_vehicle_reach"
    s = as_vector(state, where=where, name="state", dim=4)
    t = as_vector(times_s, where=where, name="times_s")
    if np.any(t < 0) or np.any(np.diff(t) < 0):
        raise InvalidInputError(f"{where}: expected increasing times >= 0, got {t.tolist()}")
    if not isinstance(bounds, OtherVehicleBounds):
        raise InvalidInputError(f"{where}: expected bounds an OtherVehicleBounds, got {type(bounds).__name__}")
    pe = check_positive_float(position_error_m, where=where, name="position_error_m", allow_zero=True)
    ve = check_positive_float(speed_error_mps, where=where, name="speed_error_mps", allow_zero=True)
    lower = np.empty((t.shape[0], 2))
    upper = np.empty((t.shape[0], 2))
    if bounds.crashed:
        # a = -v from the measured speed: the speed decays to 0 (x0.9 per 0.1 s sub-step) without
        # changing sign, the heading is constant (steering 0): the path length lies between 0 and
        # v0 * min(t, 1 s) in the direction of the speed's sign
        v_hi = float(s[3]) + ve
        v_lo = float(s[3]) - ve
        fwd = max(v_hi, 0.0) * np.minimum(t, 1.0)
        back = min(v_lo, 0.0) * np.minimum(t, 1.0)
        c, sn = math.cos(float(s[2])), math.sin(float(s[2]))
        lower[:, 0] = s[0] + np.minimum(fwd * c, back * c) - pe
        upper[:, 0] = s[0] + np.maximum(fwd * c, back * c) + pe + bounds.impact_push_max_m
        lower[:, 1] = s[1] + np.minimum(fwd * sn, back * sn) - pe
        upper[:, 1] = s[1] + np.maximum(fwd * sn, back * sn) + pe
    else:
        h = min(max(bounds.heading_max_rad, abs(float(s[2]))), math.pi / 2)
        v_f, v_s = max(float(s[3]) - ve, 0.0), max(float(s[3]) + ve, 0.0)
        lo_f, hi_f = _travel_bounds(v_f, bounds, t)
        lo_s, hi_s = _travel_bounds(v_s, bounds, t)
        s_hi = np.maximum(hi_f, hi_s)
        if bounds.slip_max_rad > 0.0:
            key = _direction_key(bounds, h, abs(float(s[2])))
            x_lo = np.minimum(_x_lower_with_slip(v_f, bounds, t, key), _x_lower_with_slip(v_s, bounds, t, key))
            theta = float(_direction_table(*key)[0])
        else:
            s_lo = np.minimum(lo_f, lo_s)
            x_lo = np.minimum(s_lo * math.cos(h), s_lo)
            theta = h
        dy = np.maximum(s_hi, 0.0) * math.sin(min(theta, math.pi / 2))
        if math.isfinite(bounds.lateral_speed_max_mps):
            dy = np.minimum(dy, bounds.lateral_speed_max_mps * t)
        lower[:, 0] = s[0] + x_lo - pe
        upper[:, 0] = s[0] + s_hi + pe + bounds.impact_push_max_m
        lower[:, 1] = s[1] - dy - pe
        upper[:, 1] = s[1] + dy + pe
    if x_lower_alt_m is not None:
        alt = np.asarray(x_lower_alt_m, dtype=float).reshape(-1)
        if alt.shape[0] != t.shape[0]:
            raise ShapeError(f"{where}: expected x_lower_alt_m of length {t.shape[0]}, got {alt.shape[0]}")
        lower[:, 0] = np.minimum(lower[:, 0], alt)
    if bounds.y_min_m is not None and bounds.y_max_m is not None:
        lower[:, 1] = np.maximum(lower[:, 1], min(bounds.y_min_m, s[1] - pe))
        upper[:, 1] = np.minimum(upper[:, 1], max(bounds.y_max_m, s[1] + pe))
    return lower, upper


def other_vehicles_reach_bounds(
    states: Any, bounds: Sequence[OtherVehicleBounds], times_s: Any, *, position_error_m: float = 0.0,
    speed_error_mps: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`other_vehicle_reach_bounds` for many vehicles at once: arrays ``(lower, upper)`` of
    shape ``(n, T, 2)`` for ``states`` of shape ``(n, 4)``, one :class:`OtherVehicleBounds` per
    vehicle. The same bounds, vectorised over the vehicles (a test checks them equal); crashed
    vehicles go through the one-vehicle function. Compiled (:mod:`reach.solve.predict_kernels`,
    equal to the last bit to the vectorised Python reference) while ``reach.solve.kernels`` is
    enabled."""
    f = _other_vehicles_reach_bounds_compiled if _pk.active() else _other_vehicles_reach_bounds_reference
    return f(states, bounds, times_s, position_error_m=position_error_m, speed_error_mps=speed_error_mps)


def _many_inputs(states: Any, bounds: Sequence[OtherVehicleBounds], times_s: Any, position_error_m: float,
                 speed_error_mps: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The checked inputs of :func:`other_vehicles_reach_bounds`: ``(S, t, pe, ve)``."""
    where = "other_vehicles_reach_bounds"
    S = np.asarray(states, dtype=float).reshape(-1, 4)
    n = S.shape[0]
    if len(bounds) != n:
        raise ShapeError(f"{where}: expected {n} bounds, got {len(bounds)}")
    t = as_vector(times_s, where=where, name="times_s")
    if np.any(t < 0) or np.any(np.diff(t) < 0):
        raise InvalidInputError(f"{where}: expected increasing times >= 0, got {t.tolist()}")
    pe = check_positive_float(position_error_m, where=where, name="position_error_m", allow_zero=True)
    ve = check_positive_float(speed_error_mps, where=where, name="speed_error_mps", allow_zero=True)
    return S, t, pe, ve


def _checked_fast(states: Any, bounds: Sequence[OtherVehicleBounds], times_s: Any, position_error_m: Any,
                  speed_error_mps: Any) -> tuple[np.ndarray, np.ndarray, float, float]:
    """:func:`_many_inputs` of inputs it passes as they are (float64 arrays ``(n, 4)`` and
    ``(T,)``, finite increasing times >= 0, finite errors >= 0: the same arrays' values, the
    same floats) with a few array tests; anything else by :func:`_many_inputs` (its errors)."""
    if (type(states) is np.ndarray and type(times_s) is np.ndarray and states.dtype == np.float64
            and times_s.dtype == np.float64 and states.ndim == 2 and states.shape[1] == 4 and times_s.ndim == 1
            and len(bounds) == states.shape[0] and type(position_error_m) is float
            and type(speed_error_mps) is float and 0.0 <= position_error_m < math.inf
            and 0.0 <= speed_error_mps < math.inf):
        t = times_s
        # increasing (a NaN fails a comparison), from >= 0, to < inf: finite
        if t.shape[0] == 0 or (0.0 <= float(t[0]) and float(t[-1]) < math.inf and bool((t[1:] >= t[:-1]).all())):
            return states, t, position_error_m, speed_error_mps
    return _many_inputs(states, bounds, times_s, position_error_m, speed_error_mps)


def _steering_headings(psi: np.ndarray) -> list[float] | None:
    """``_direction_key``'s rounded heading ``min(ceil(|psi| / 0.01 - 1e-12) * 0.01, pi/2 - 1e-9)``
    of every heading at once (``np.ceil`` is ``math.ceil`` as a float; Python's ``min``), or
    None where one is not finite (``math.ceil`` raises there: the per-vehicle path)."""
    a = np.abs(psi)
    if not np.isfinite(a).all():
        return None
    q = (np.ceil(a / 0.01 - 1e-12) + 0.0) * 0.01  # + 0.0: math.ceil's int 0, never -0.0
    cap = math.pi / 2 - 1e-9
    return np.where(cap < q, cap, q).tolist()


def _np_h(heading_max: float, psi: float) -> float:
    """``np.minimum(np.maximum(heading_max, psi), pi / 2)`` of two floats (NaN propagates, a tie
    takes the second operand): the reference's ``h`` of one vehicle."""
    a = heading_max if (heading_max != heading_max or (psi == psi and heading_max > psi)) else psi
    b = math.pi / 2
    return a if (a != a or a < b) else b


class _TableBank:
    """The direction tables the kernel reads, one row per :func:`_direction_key` seen: ``cos``
    holds ``np.cos(_direction_table(*key))`` and ``theta0`` its value at speed 0 (rows assigned
    once per key; cleared when full, never during a call)."""

    MAX_ROWS = 1024

    def __init__(self) -> None:
        self.rows: dict[tuple[Any, ...], int] = {}
        self.cos = np.zeros((64, _SPEED_GRID.shape[0]))
        self.theta0 = np.zeros(64)

    def reserve(self, k: int) -> None:
        """Room for ``k`` new keys (growing, or starting over when past :attr:`MAX_ROWS`)."""
        need = len(self.rows) + k
        if need <= self.cos.shape[0]:
            return
        if need > self.MAX_ROWS:
            self.rows.clear()
            need = k
        cap = max(64, 1 << (need - 1).bit_length())
        cos, th = np.zeros((cap, self.cos.shape[1])), np.zeros(cap)
        m = min(self.cos.shape[0], cap)
        cos[:m], th[:m] = self.cos[:m], self.theta0[:m]
        self.cos, self.theta0 = cos, th

    def row(self, key: tuple[Any, ...]) -> int:
        r = self.rows.get(key)
        if r is None:
            tab = _direction_table(*key)
            r = self.rows[key] = len(self.rows)
            self.cos[r] = np.cos(tab)
            self.theta0[r] = tab[0]
        return r


_TABLES = _TableBank()


def _other_vehicles_reach_bounds_compiled(
    states: Any, bounds: Sequence[OtherVehicleBounds], times_s: Any, *, position_error_m: float = 0.0,
    speed_error_mps: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`other_vehicles_reach_bounds` by the kernel ``predict_kernels.reach_live`` (crashed
    vehicles by the one-vehicle reference, as in the reference; the direction tables by
    :func:`_direction_table`, shared by equal keys)."""
    S, t, pe, ve = _checked_fast(states, bounds, times_s, position_error_m, speed_error_mps)
    S = np.array(S, dtype=np.float64, order="C")
    t = np.array(t, dtype=np.float64)
    n, T = S.shape[0], t.shape[0]
    lower = np.empty((n, T, 2))
    upper = np.empty((n, T, 2))
    live: list[int] = []
    rows: list[tuple[float, ...]] = []
    gidx: list[int] = []
    bank = _TABLES
    bank.reserve(n)
    hs = _steering_headings(S[:, 2]) if T else None
    got = bank.rows.get
    for i, b in enumerate(bounds):
        if b.crashed:
            lower[i], upper[i] = other_vehicle_reach_bounds(S[i], b, t, position_error_m=pe, speed_error_mps=ve)
            continue
        live.append(i)
        rows.append(b._kernel_row)
        if b.slip_max_rad > 0.0 and T:
            if hs is not None and b.heading_from_steering:
                key = (hs[i], *b._steering_key)  # _direction_key(b, ., psi), its heading rounded up at once
                r = got(key)
                gidx.append(bank.row(key) if r is None else r)
            else:
                psi = abs(float(S[i, 2]))
                gidx.append(bank.row(_direction_key(b, _np_h(b.heading_max_rad, psi), psi)))
        else:
            gidx.append(0)
    if not live:
        return lower, upper
    _pk.reach_live(S, np.array(live, dtype=np.int64), np.array(rows, dtype=np.float64), bank.cos, bank.theta0,
                   np.array(gidx, dtype=np.int64), t, pe, ve, _SPEED_GRID, lower, upper)
    return lower, upper


def _other_vehicles_reach_bounds_reference(
    states: Any, bounds: Sequence[OtherVehicleBounds], times_s: Any, *, position_error_m: float = 0.0,
    speed_error_mps: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`other_vehicles_reach_bounds` vectorised in numpy: the reference of the compiled
    kernel."""
    S, t, pe, ve = _many_inputs(states, bounds, times_s, position_error_m, speed_error_mps)
    n = S.shape[0]
    T = t.shape[0]
    lower = np.empty((n, T, 2))
    upper = np.empty((n, T, 2))
    live = [i for i in range(n) if not bounds[i].crashed]
    for i in range(n):
        if bounds[i].crashed:
            lower[i], upper[i] = other_vehicle_reach_bounds(S[i], bounds[i], t, position_error_m=pe, speed_error_mps=ve)
    if not live:
        return lower, upper
    L = np.array(live)
    B = [bounds[i] for i in live]
    a_lo = np.array([b.accel_min_mps2 for b in B])[:, None]
    a_hi = np.array([b.accel_max_mps2 for b in B])[:, None]
    s_min = np.array([b.speed_min_mps for b in B])[:, None]
    s_max = np.array([b.speed_max_mps for b in B])[:, None]
    h = np.minimum(np.maximum(np.array([b.heading_max_rad for b in B]), np.abs(S[L, 2])), math.pi / 2)
    tt = t[None, :]

    def travel(v0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v0 = v0[:, None]
        vmax, vmin = np.maximum(s_max, v0), np.minimum(s_min, v0)
        with np.errstate(divide="ignore", invalid="ignore"):
            ts = np.where(a_hi > 0, (vmax - v0) / np.where(a_hi > 0, a_hi, 1.0), np.inf)
            hi = np.where(tt <= ts, v0 * tt + 0.5 * a_hi * tt * tt,
                          v0 * ts + 0.5 * a_hi * ts * ts + vmax * (tt - ts))
            ts = np.where(a_lo < 0, (v0 - vmin) / np.where(a_lo < 0, -a_lo, 1.0), np.inf)
            lo = np.where(tt <= ts, v0 * tt + 0.5 * a_lo * tt * tt,
                          v0 * ts + 0.5 * a_lo * ts * ts + vmin * (tt - ts))
        return lo, hi

    v_f = np.maximum(S[L, 3] - ve, 0.0)
    v_s = np.maximum(S[L, 3] + ve, 0.0)
    lo_f, hi_f = travel(v_f)
    lo_s, hi_s = travel(v_s)
    s_hi = np.maximum(hi_f, hi_s)
    x_lo = np.minimum(np.minimum(lo_f, lo_s) * np.cos(h)[:, None], np.minimum(lo_f, lo_s))
    theta = h.copy()
    slip = np.array([b.slip_max_rad > 0.0 for b in B])
    if slip.any() and T:
        t_end = float(t.max())
        M = int(math.ceil(t_end / 0.01 - 1e-9))
        tau = np.linspace(0.0, M * 0.01, M + 1)[None, :]
        idx_t = np.clip(np.floor(t / 0.01 + 1e-9).astype(int), 0, M)
        # every slipping vehicle at once: its direction table (shared by equal keys) gathered
        # per grid point; the integrand is constant once a vehicle's speed bound has reached its
        # floor, so the grid is summed up to there (a horizon of 70 s costs what a few seconds
        # do) and extended linearly
        K = np.nonzero(slip)[0]
        uniq: dict[tuple[Any, ...], int] = {}
        gidx = np.array([uniq.setdefault(_direction_key(B[k], float(h[k]), abs(float(S[L[k], 2]))), len(uniq))
                         for k in K.tolist()])
        tabs = np.stack([_direction_table(*key) for key in uniq])
        out = np.full((len(K), T), np.inf)
        for v0 in (v_f[K], v_s[K]):
            vmin_k = np.minimum(s_min[K], v0[:, None])
            falls = a_lo[K, 0] < 0.0
            ts = np.where(falls, (v0 - vmin_k[:, 0]) / np.where(falls, -a_lo[K, 0], 1.0), np.inf)
            Mv = np.where(np.isfinite(ts), np.minimum(M, np.ceil(np.where(np.isfinite(ts), ts, 0.0) / 0.01) + 2), M)
            Mv = Mv.astype(int)
            tau_k = tau[:, : int(Mv.max()) + 1]
            v_lo = np.maximum(v0[:, None] + a_lo[K] * tau_k, vmin_k)
            vi = np.clip(np.searchsorted(_SPEED_GRID, np.clip(v_lo, 0.0, _SPEED_GRID[-1]), side="right") - 1, 0,
                         len(_SPEED_GRID) - 1)
            g = v_lo * np.cos(tabs[gidx[:, None], vi])
            D = np.concatenate([np.zeros((len(K), 1)), np.cumsum(g[:, 1:] * 0.01, axis=1)], axis=1)
            j = np.minimum(idx_t[None, :], Mv[:, None])
            base = np.take_along_axis(D, j, axis=1)
            g_floor = np.take_along_axis(g, Mv[:, None], axis=1) * 0.01
            val = np.where(idx_t[None, :] > Mv[:, None], base + g_floor * (idx_t[None, :] - Mv[:, None]), base)
            out = np.minimum(out, val)
        x_lo[K] = out
        theta[K] = tabs[gidx, 0]
    dy = np.maximum(s_hi, 0.0) * np.sin(np.minimum(theta, math.pi / 2))[:, None]
    lat = np.array([b.lateral_speed_max_mps for b in B])[:, None]
    dy = np.where(np.isfinite(lat), np.minimum(dy, np.where(np.isfinite(lat), lat, 0.0) * tt), dy)
    push = np.array([b.impact_push_max_m for b in B])[:, None]
    lower[L, :, 0] = S[L, 0][:, None] + x_lo - pe
    upper[L, :, 0] = S[L, 0][:, None] + s_hi + pe + push
    lower[L, :, 1] = S[L, 1][:, None] - dy - pe
    upper[L, :, 1] = S[L, 1][:, None] + dy + pe
    for k, i in enumerate(live):
        b = B[k]
        if b.y_min_m is not None and b.y_max_m is not None:
            lower[i, :, 1] = np.maximum(lower[i, :, 1], min(b.y_min_m, S[i, 1] - pe))
            upper[i, :, 1] = np.minimum(upper[i, :, 1], max(b.y_max_m, S[i, 1] + pe))
    return lower, upper


def other_vehicle_reach(
    state: Any, bounds: OtherVehicleBounds, times_s: Any, *, position_error_m: float = 0.0, speed_error_mps: float = 0.0
) -> list[Interval]:
    """Boxes over (x_m, y_m) containing the *centre* of another vehicle at each time.

    Args:
        state: (x_m, y_m, heading_rad, speed_mps) now (speed >= 0).
        bounds: the assumption model.
        times_s: increasing times >= 0.
        position_error_m, speed_error_mps: measurement error bounds on the state.

    Sound under the assumption model: the displacement along the path lies in
    ``[s_lo(t), s_hi(t)]`` (exact extremes of the speed/acceleration bounds), the heading
    stays in ``[-h, h]``, so ``dx in [s_lo cos h, s_hi]`` and
    ``|dy| <= min(s_hi sin h, lateral_speed_max t)``. A heading measured beyond ``h``
    widens ``h`` to it.
    """
    lo, hi = other_vehicle_reach_bounds(
        state, bounds, times_s, position_error_m=position_error_m, speed_error_mps=speed_error_mps
    )
    return [Interval._trusted_bounds(lo[i], hi[i]) for i in range(lo.shape[0])]


def other_vehicle_occupancy_bounds(
    state: Any,
    bounds: OtherVehicleBounds,
    times_s: Any,
    *,
    over_intervals: bool = False,
    position_error_m: float = 0.0,
    speed_error_mps: float = 0.0,
    x_lower_alt_m: Any = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Arrays ``(lower, upper)`` of :func:`other_vehicle_occupancy` (no objects built)."""
    lo, hi = other_vehicle_reach_bounds(state, bounds, times_s, position_error_m=position_error_m,
                                        speed_error_mps=speed_error_mps, x_lower_alt_m=x_lower_alt_m)
    psi0 = abs(float(np.asarray(state, dtype=float)[2]))
    h = psi0 if bounds.crashed else max(bounds.heading_max_rad, psi0)
    h = min(h, math.pi / 2 - 1e-12)
    hx, hy = _rect_half_extents(bounds.length_m, bounds.width_m, h)
    pad = np.array([hx, hy])
    lo = lo - pad
    hi = hi + pad
    if over_intervals:
        return np.minimum(lo[:-1], lo[1:]), np.maximum(hi[:-1], hi[1:])
    return lo, hi


def other_vehicle_footprint_pad(bounds: OtherVehicleBounds, heading_rad: float) -> tuple[float, float]:
    """Half-extents (x, y) of the footprint rotated by any heading the bounds allow (a
    crashed vehicle keeps its heading): what :func:`other_vehicle_occupancy_bounds` adds to
    the centre boxes. Over-approximation."""
    psi0 = abs(float(heading_rad))
    h = psi0 if bounds.crashed else max(bounds.heading_max_rad, psi0)
    return _rect_half_extents(bounds.length_m, bounds.width_m, min(h, math.pi / 2 - 1e-12))


def other_vehicle_occupancy(
    state: Any,
    bounds: OtherVehicleBounds,
    times_s: Any,
    *,
    over_intervals: bool = False,
    position_error_m: float = 0.0,
    speed_error_mps: float = 0.0,
) -> list[Interval]:
    """Boxes over (x_m, y_m) containing the other vehicle's *footprint* at each time, or
    (``over_intervals=True``) over each interval between consecutive times.

    Over-approximation: the centre boxes of :func:`other_vehicle_reach` plus the footprint
    rotated by any heading in ``[-h, h]``.
    """
    lo, hi = other_vehicle_occupancy_bounds(state, bounds, times_s, over_intervals=over_intervals,
                                            position_error_m=position_error_m, speed_error_mps=speed_error_mps)
    return [Interval._trusted_bounds(lo[i], hi[i]) for i in range(lo.shape[0])]


@dataclass(frozen=True)
class Clearance:
    """The result of :func:`clearance`.

    Attributes:
        disjoint: the two sets do not intersect (decided exactly by the separating-axis
            theorem over every edge normal of both polygons).
        gap_lower_bound_m: a lower bound on the Euclidean distance between the sets
            (0 when they intersect).
        direction: the unit separating direction that gave the bound (from set 2 to set 1).
    """

    disjoint: bool
    gap_lower_bound_m: float
    direction: tuple[float, float]


def clearance(first: Zonotope, second: Zonotope) -> Clearance:
    """Disjointness and a gap lower bound between two 2-D zonotopes (or intervals).

    Algorithm: the set ``D = Z1 + (-Z2)`` has center ``c1 - c2`` and generators
    ``[G1 G2]``; for a unit ``n``, ``min_{d in D} n.d = n.(c1 - c2) - ||[G1 G2]^T n||_1`` is
    a lower bound on ``dist(Z1, Z2)``. The maximum over the edge normals of D (normals of
    every generator) and the centre direction is positive iff the sets are disjoint
    (separating-axis theorem for convex polygons). Sound.
    """
    for name, z in (("first", first), ("second", second)):
        if not isinstance(z, Zonotope) or z.dim != 2:
            raise InvalidInputError(
                f"clearance: expected {name} a 2-D reach.Zonotope, got "
                f"{type(z).__name__}{'' if not isinstance(z, Zonotope) else f' of dimension {z.dim}'}"
            )
    cd = first.center - second.center
    Gd = np.hstack([first.generators, second.generators])
    Gd = Gd[:, np.linalg.norm(Gd, axis=0) > 0]
    cands = [np.array([-Gd[1, j], Gd[0, j]]) for j in range(Gd.shape[1])]
    if np.linalg.norm(cd) > 0:
        cands.append(cd.copy())
    cands += [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
    N = np.array(cands)
    N = N / np.linalg.norm(N, axis=1, keepdims=True)
    N = np.vstack([N, -N])
    vals = N @ cd - np.abs(N @ Gd).sum(axis=1)
    i = int(np.argmax(vals))
    best = float(vals[i])
    return Clearance(disjoint=best > 0.0, gap_lower_bound_m=max(best, 0.0), direction=(float(N[i, 0]), float(N[i, 1])))

"""Sound reachability of highway-env's kinematic bicycle: ``reach_bicycle``.

Semantics (what a returned set must contain):

* ``integration="euler"``: every run of ``Vehicle.step(dt)`` with ``dt = policy_period_s /
  substeps``, the input held over each policy period and equal to *some* value of that
  period's input set (values of different periods independent), from *any* initial state in
  ``initial``. ``step_sets[j]`` contains the state after ``j`` sub-steps (``j = 0`` is the
  initial set). ``interval_sets[j]`` contains every point of the segment between the states
  after ``j`` and ``j + 1`` sub-steps (the discrete model's motion, interpolated linearly).
* ``integration="continuous"``: every solution of the ODE ``x' = v cos(psi + beta),
  y' = v sin(psi + beta), psi' = v sin(beta) / (L/2), v' = a`` with the input held over each
  period (no speed clamp: the clamp is the simulator's, not the vehicle's).
  ``interval_sets[j]`` contains the trajectory over the whole time interval
  ``[t_j, t_{j+1}]``.

Method (conservative linearization, CORA's 'lin' [1]): the state is augmented with the held
input, ``z = (x, y, psi, v, a, beta)`` with ``beta = arctan(tan(delta) / 2)`` (steering
saturated first). Each sub-step map ``F`` is linearized at the center of the zonotope and the
Lagrange remainder ``1/2 dz^T H(xi) dz`` is bounded by interval arithmetic on the closed-form
second derivatives over the set's interval hull (Taylor's theorem, Eq. 3.7 of [1]); the
remainder box is added as new generators. Generators are order-reduced (Girard [2]).

The speed saturation of ``Vehicle.clip_actions`` is discontinuous at the limit: where the
speed set straddles a limit, the correction term ``-dt max(0, a - (v_max - v))`` is enclosed
by its interval over the part of the set beyond the limit together with 0 (both branches);
where the whole set lies beyond a limit, the ReLU is enclosed by its DeepZ relaxation [3].

For ``continuous`` each sub-step of length ``h`` uses the midpoint-quadrature map (heading
and speed exactly, position by the midpoint rule) plus the quadrature error
``h^3 / 24 * sup |g''|`` bounded over the step; interval sets add the deviation of the curve
from its chord, ``h^2 / 8 * sup |z''|``.

References:
    [1] M. Althoff, O. Stursberg, M. Buss, "Reachability analysis of nonlinear systems with
        uncertain parameters using conservative linearization", CDC 2008.
    [2] A. Girard, "Reachability of uncertain linear systems using zonotopes", HSCC 2005.
    [3] G. Singh et al., "Fast and effective robustness certification" (DeepZ), NeurIPS 2018.
"""

from __future__ import annotations

import inspect
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np

from reach._validate import check_option, check_positive_float, check_positive_int
from reach.bicycle.params import BicycleParams
from reach.errors import InvalidInputError, ShapeError
from reach.sets.zonotope import Zonotope
from reach.solve.merge import _merge_template, _reduce_raw, _split_box
from reach.solve.substep import _augment, _chord_set, _continuous_substep, _euler_substep
from reach.solve import kernels as _kernels
from reach.solve.laws import BrakeHeadingLaw
from reach.solve import substep as _substep
from reach.solve.substep import _ABS_MARGIN, _BETA_DD_MAX, _REL_MARGIN

__all__ = ["reach_bicycle", "Flowpipe", "CorrelatedInputSet", "INTEGRATIONS"]

INTEGRATIONS = ("euler", "continuous")


@dataclass(frozen=True)
class CorrelatedInputSet:
    """An input set that shares generators with the state set it was computed from.

    A closed-loop ``inputs`` callable receives the 4-D state set (``p`` generators) at the
    start of a period and may return this wrapper: the first ``shared`` generator columns of
    ``set`` multiply the *same* factors as the state set's ``p`` generators (so ``shared``
    must equal ``p``), the remaining columns are the input's own. A plain set returned
    instead is taken as independent of the state.
    """

    set: Zonotope
    shared: int


InputSpec = Union[
    Zonotope,
    Sequence[Zonotope],
    Callable[[int, Zonotope], Union[Zonotope, CorrelatedInputSet]],
    Callable[[Zonotope], Union[Zonotope, CorrelatedInputSet]],
]


def _period_aware(f: Callable[..., Any]) -> Callable[[int, Zonotope], Any]:
    """``f`` as a ``(period, state_set)`` callable: a callable that takes two positional
    arguments gets the period index; a one-argument one (the older protocol) only the set."""
    try:
        params = list(inspect.signature(f).parameters.values())
    except (TypeError, ValueError):  # a builtin without a signature: the older protocol
        return lambda k, S: f(S)
    required = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty]
    if any(p.kind is p.VAR_POSITIONAL for p in params) or len(required) >= 2:
        return f
    return lambda k, S: f(S)


@dataclass(frozen=True)
class Flowpipe:
    """The result of :func:`reach_bicycle`.

    Attributes:
        step_sets: ``periods * substeps + 1`` zonotopes over (x_m, y_m, heading_rad,
            speed_mps): the state at every sub-step, the initial set first.
        interval_sets: ``periods * substeps`` zonotopes, each enclosing the motion between
            two consecutive sub-steps (see the module docstring for the semantics);
            computed (and order-reduced) on first access.
        times_s: the time of each step set, shape ``(periods * substeps + 1,)``.
        policy_period_s, substeps, integration, params: the problem it solves.
        pieces: how many input-split runs were merged into each set (1 without splitting).
        piece_sets: with input splitting, the step sets of every run before the merge
            (``piece_sets[j]`` the sets of sub-step ``j``, one per run): their union is a
            (non-convex) enclosure at least as tight as the merged ``step_sets[j]``.
    """

    step_sets: list[Zonotope]
    times_s: np.ndarray
    policy_period_s: float
    substeps: int
    integration: str
    params: BicycleParams
    pieces: int = 1
    piece_sets: list[list[Zonotope]] | None = field(default=None, repr=False, compare=False)
    _interval_builder: Callable[[], list[Zonotope]] | None = field(default=None, repr=False, compare=False)
    _interval_cache: list[list[Zonotope]] = field(default_factory=list, repr=False, compare=False)

    @property
    def interval_sets(self) -> list[Zonotope]:
        """Enclosures of the motion between consecutive sub-steps (lazily computed)."""
        if not self._interval_cache:
            built = self._interval_builder() if self._interval_builder is not None else []
            self._interval_cache.append(built)
        return self._interval_cache[0]

    @property
    def dt_s(self) -> float:
        """The simulation step ``policy_period_s / substeps``."""
        return self.policy_period_s / self.substeps

    @property
    def final_set(self) -> Zonotope:
        """The set at the last sub-step."""
        return self.step_sets[-1]

    def interval_support_upper(self, j: int, direction: Any) -> float:
        """A sound upper bound on ``direction . s`` over the motion between sub-steps ``j`` and
        ``j + 1`` (the support of ``interval_sets[j]``; the protocol shared with
        :class:`reach.TaylorFlowpipe`)."""
        if not (isinstance(j, (int, np.integer)) and 0 <= j < len(self.step_sets) - 1):
            raise InvalidInputError(
                f"Flowpipe.interval_support_upper: expected j in [0, {len(self.step_sets) - 2}], got {j!r}"
            )
        return float(self.interval_sets[j].support(direction))

    def interval_outer_polygon(self, j: int, dims: tuple[int, int] = (0, 1)) -> Any:
        """A convex polygon (shapely) containing the motion between sub-steps ``j`` and
        ``j + 1`` on ``dims``."""
        if not (isinstance(j, (int, np.integer)) and 0 <= j < len(self.step_sets) - 1):
            raise InvalidInputError(
                f"Flowpipe.interval_outer_polygon: expected j in [0, {len(self.step_sets) - 2}], got {j!r}"
            )
        return self.interval_sets[j].to_polygon(dims)


# ---------------------------------------------------------------------------------------
# steering -> slip angle

def _as_input_set(value: Any, where: str) -> Zonotope:
    if not isinstance(value, Zonotope):
        raise InvalidInputError(
            f"{where}: expected an input set (reach.Zonotope or reach.Interval over "
            f"(accel_mps2, steering_rad)), got {type(value).__name__}"
        )
    if value.dim != 2:
        raise ShapeError(f"{where}: expected a 2-D input set, got dimension {value.dim}")
    return value


def _law_flowpipe(c4: np.ndarray, G4: np.ndarray, law: BrakeHeadingLaw, n_periods: int, n_sub: int, dt: float,
                  prm: BicycleParams, order: float, kernel: Any = None,
                  chords: bool = False) -> tuple[list[Any], list[Any] | None] | None:
    """The step sets (and with ``chords`` the chord data) of a whole flowpipe under ``law`` in
    one compiled call (``reach.solve.kernels._flowpipe_kernel``: the Python loop's floats), or
    None where the compiled path is off or declines (the loop runs)."""
    k = kernel if kernel is not None else _kernels.flowpipe_kernel()
    if k is None:
        return None
    first = law.first
    if first is not None:
        first = _as_input_set(first, "reach_bicycle (inputs, period 0)")
        fc, fG = np.array(first.center, dtype=float), np.array(first.generators, dtype=float, order="C")  # writable: one compiled signature
    else:
        fc, fG = np.zeros(2), np.zeros((2, 0))
    res = k(c4, np.ascontiguousarray(G4, dtype=float), first is not None, fc, fG, n_periods, n_sub, dt, prm.lr_m,
            prm.min_speed_mps, prm.max_speed_mps, prm.steering_max_rad, _REL_MARGIN, _ABS_MARGIN,
            float(_substep._REMAINDER_SCALE), _BETA_DD_MAX, float(order), 8, float(law.brake_mps2),
            float(law.k_psi), float(law.period_s), chords)
    if not res[0]:
        return None
    _, cin, Gin, pin, cns, Gfull, Gout, pout, _G = res
    steps = [(cns[j, :4].copy(), np.ascontiguousarray(Gout[j, :4, : int(pout[j])])) for j in range(n_periods * n_sub)]
    if not chords:
        return steps, None
    ints = []
    for j in range(n_periods * n_sub):
        p0 = int(pin[j])
        ints.append((cin[j], Gin[j, :, :p0], cns[j], Gfull[j, :, : p0 + 5], None))
    return steps, ints


def reach_bicycle(
    initial: Zonotope,
    inputs: InputSpec,
    periods: int,
    *,
    policy_period_s: float = 0.5,
    substeps: int = 5,
    params: BicycleParams | None = None,
    integration: str = "euler",
    order: float = 8.0,
    input_splits: int | tuple[int, int] = 1,
    max_pieces: int = 4096,
) -> Flowpipe:
    """Over-approximate every state of the bicycle over ``periods`` policy periods.

    Args:
        initial: a 4-D set over (x_m, y_m, heading_rad, speed_mps).
        inputs: one 2-D set over (accel_mps2, steering_rad) used for every period; or a
            sequence of one such set per period; or a callable ``(period, state_set) -> input
            set`` (``period`` counts from 0; a one-argument ``(state_set)`` callable is accepted
            too) evaluated on the 4-D state set at the start of each period (closed loop), which
            may return a :class:`CorrelatedInputSet` to share generators with the state set.
            Within a period the input is one constant value of its set.
        periods: number of policy periods (>= 1).
        policy_period_s: the policy period Δt (> 0).
        substeps: simulation steps per period (>= 1); ``dt = policy_period_s / substeps``.
        params: the vehicle; default :meth:`BicycleParams.highway_env`.
        integration: ``"euler"`` (highway-env's ``Vehicle.step``) or ``"continuous"`` (the ODE).
        order: zonotope order kept after each sub-step (Girard reduction above it).
        input_splits: split every period's input box into ``n`` steering pieces, or
            ``(n_accel, n_steering)`` pieces, run each combination and enclose the union at
            every sub-step (tighter for large input sets; set inputs only).
        max_pieces: refuse a split whose number of runs (pieces per period ** periods)
            exceeds this.

    Returns:
        A :class:`Flowpipe`: sound over-approximations of the states at every sub-step
        (``step_sets``) and of the motion between sub-steps (``interval_sets``).

    Raises:
        InvalidInputError / ShapeError: bad sets, counts or periods.
        UnknownOptionError: an unknown ``integration``.
    """
    where = "reach_bicycle"
    if not isinstance(initial, Zonotope):
        raise InvalidInputError(
            f"{where}: expected initial to be a reach.Zonotope or reach.Interval over "
            f"(x_m, y_m, heading_rad, speed_mps), got {type(initial).__name__}"
        )
    if initial.dim != 4:
        raise ShapeError(f"{where}: expected a 4-D initial set, got dimension {initial.dim}")
    n_periods = check_positive_int(periods, where=where, name="periods")
    n_sub = check_positive_int(substeps, where=where, name="substeps")
    T = check_positive_float(policy_period_s, where=where, name="policy_period_s")
    check_option(integration, INTEGRATIONS, where=where, name="integration")
    if not np.isfinite(order) or order < 2:
        raise InvalidInputError(f"{where}: expected order >= 2, got {order!r}")
    prm = params if params is not None else BicycleParams.highway_env()
    if not isinstance(prm, BicycleParams):
        raise InvalidInputError(f"{where}: expected params a BicycleParams, got {type(prm).__name__}")
    if isinstance(input_splits, (int, np.integer)) and not isinstance(input_splits, bool):
        splits = (1, int(input_splits))
    elif isinstance(input_splits, tuple) and len(input_splits) == 2:
        splits = (int(input_splits[0]), int(input_splits[1]))
    else:
        raise InvalidInputError(
            f"{where}: expected input_splits an int or (n_accel, n_steering), got {input_splits!r}"
        )
    if min(splits) < 1:
        raise InvalidInputError(f"{where}: expected input_splits >= 1, got {input_splits!r}")

    if callable(inputs) and not isinstance(inputs, Zonotope):
        if splits != (1, 1):
            raise InvalidInputError(f"{where}: input_splits needs set inputs, got a callable")
        schedule: list[Any] | Callable[..., Any] = inputs if isinstance(inputs, BrakeHeadingLaw) else _period_aware(inputs)
    elif isinstance(inputs, Zonotope):
        schedule = [_as_input_set(inputs, f"{where} (inputs)")] * n_periods
    elif isinstance(inputs, Sequence) and not isinstance(inputs, (str, bytes)):
        if len(inputs) != n_periods:
            raise InvalidInputError(
                f"{where}: expected {n_periods} input sets (one per period), got {len(inputs)}"
            )
        schedule = [_as_input_set(u, f"{where} (inputs[{i}])") for i, u in enumerate(inputs)]
    else:
        raise InvalidInputError(
            f"{where}: expected inputs a 2-D set, a sequence of sets or a callable, "
            f"got {type(inputs).__name__}"
        )

    step = _euler_substep if integration == "euler" else _continuous_substep
    dt = T / n_sub
    times = np.arange(n_periods * n_sub + 1) * dt

    runs: list[Any]
    if callable(schedule):
        runs = [None]
    else:
        per_period = [_split_box(u, splits) for u in schedule]
        n_runs = math.prod(len(pp) for pp in per_period)
        if n_runs > max_pieces:
            raise InvalidInputError(
                f"{where}: input_splits={input_splits!r} over {n_periods} periods needs {n_runs} "
                f"runs, more than max_pieces={max_pieces}"
            )
        runs = list(itertools.product(*per_period)) if n_runs > 1 else [tuple(schedule)]

    all_steps: list[list[tuple[np.ndarray, np.ndarray]]] = []
    all_ints: list[list[tuple[Any, ...]]] = []
    for run in runs:
        c4 = np.array(initial.center)
        G4 = np.array(initial.generators)
        steps = [(c4, G4)]
        ints: list[tuple[Any, ...]] = []
        if run is None and integration == "euler" and isinstance(inputs, BrakeHeadingLaw):
            whole = _law_flowpipe(c4, G4, inputs, n_periods, n_sub, dt, prm, order)
            if whole is not None:
                steps += whole[0]
                all_steps.append(steps)
                # the chords only when the interval sets are asked for: the same call again
                c0, G0 = np.array(c4), np.array(G4)

                def chords_of(c0: np.ndarray = c0, G0: np.ndarray = G0, law: BrakeHeadingLaw = inputs) -> list[Any]:
                    again = _law_flowpipe(np.array(c0), np.array(G0), law, n_periods, n_sub, dt, prm, order, chords=True)
                    if again is not None and again[1] is not None:
                        return again[1]
                    # the compiled path was switched off since: the Python loop (the same floats)
                    fp = reach_bicycle(Zonotope._trusted(c0, G0), law, n_periods, policy_period_s=T, substeps=n_sub,
                                       params=prm, order=order)
                    return [("built", fp.interval_sets)]

                all_ints.append(chords_of)  # type: ignore[arg-type]
                continue
        for k in range(n_periods):
            if run is None:
                state_set = Zonotope._trusted(c4, G4)
                out = schedule(k, state_set)  # type: ignore[operator]
                if isinstance(out, CorrelatedInputSet):
                    u = _as_input_set(out.set, f"{where} (inputs callable, period {k})")
                    if out.shared != G4.shape[1] or u.num_generators < out.shared:
                        raise InvalidInputError(
                            f"{where}: expected the CorrelatedInputSet of period {k} to share "
                            f"{G4.shape[1]} generators (the state set's), got shared={out.shared} "
                            f"with {u.num_generators} generators"
                        )
                    shared = out.shared
                else:
                    u = _as_input_set(out, f"{where} (inputs callable, period {k})")
                    shared = 0
            else:
                u, shared = run[k], 0
            fast = _kernels.period_kernel() if integration == "euler" else None
            if fast is not None:
                # the period compiled (reach.solve.kernels._period_kernel: the same floats)
                res = fast(c4, np.ascontiguousarray(G4), np.ascontiguousarray(u.center, dtype=float),
                           np.ascontiguousarray(u.generators, dtype=float), shared, n_sub, dt, prm.lr_m,
                           prm.min_speed_mps, prm.max_speed_mps, prm.steering_max_rad, _REL_MARGIN, _ABS_MARGIN,
                           float(_substep._REMAINDER_SCALE), _BETA_DD_MAX, float(order), 8)
                if res[0]:
                    _, c, G, cin, Gin, pin, cns, Gfull, Gout, pout, _ = res
                    for j in range(n_sub):
                        p0 = int(pin[j])
                        ints.append((cin[j], Gin[j, :, :p0], cns[j], Gfull[j, :, : p0 + 5], None))
                        steps.append((cns[j, :4].copy(), np.ascontiguousarray(Gout[j, :4, : int(pout[j])])))
                    c4, G4 = c[:4].copy(), G[:4].copy()
                    G4 = G4[:, np.any(G4 != 0.0, axis=0)]
                    continue
            c, G = _augment(c4, G4, u, shared, prm)
            for _ in range(n_sub):
                cn, Gn, chord = step(c, G, dt, prm)
                Gn = _reduce_raw(cn, Gn, order, slack=8)
                ints.append(chord)
                c, G = cn, Gn
                steps.append((c[:4].copy(), G[:4].copy()))
            c4, G4 = c[:4].copy(), G[:4].copy()
            G4 = G4[:, np.any(G4 != 0.0, axis=0)]
        all_steps.append(steps)
        all_ints.append(ints)

    if len(runs) == 1:
        step_sets = [Zonotope._adopt(c_, G_) for c_, G_ in all_steps[0]]  # fresh copies, held by nothing else
        raw = all_ints[0]

        def build() -> list[Zonotope]:
            chords = raw() if callable(raw) else raw
            if chords and isinstance(chords[0][0], str):  # ("built", sets): the Python loop made them
                return list(chords[0][1])
            out = []
            for chord in chords:
                ci, Gi = _chord_set(chord)
                out.append(Zonotope._trusted(ci[:4], _reduce_raw(ci[:4], Gi[:4], order)))
            return out

    else:
        step_sets = []
        for j in range(len(times)):
            cj, Gj = _merge_template([s[j] for s in all_steps], order)
            step_sets.append(Zonotope._trusted(cj, Gj))

        def build() -> list[Zonotope]:
            out = []
            for j in range(len(times) - 1):
                cj, Gj = _merge_template([(lambda z: (z[0][:4], z[1][:4]))(_chord_set(s[j])) for s in all_ints], order)
                out.append(Zonotope._trusted(cj, Gj))
            return out

    return Flowpipe(
        step_sets=step_sets,
        times_s=times,
        policy_period_s=T,
        substeps=n_sub,
        integration=integration,
        params=prm,
        _interval_builder=build,
        pieces=len(runs),
        piece_sets=None
        if len(runs) == 1
        else [[Zonotope._trusted(*s[j]) for s in all_steps] for j in range(len(times))],
    )

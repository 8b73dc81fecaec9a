"""The prior of a certificate in force (:class:`Prior`): what its prediction still bounds of
each vehicle at a later decision, and its lookup of the later decision's times in its grid.
Made by :func:`rta.spec.premises.prior`."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

__all__ = ["Prior"]


@dataclass(frozen=True)
class Prior:
    """What the prediction of the certificate in force still bounds of each vehicle at a later
    decision, made ``offset_s`` after it, given that the premise check held for the vehicle at
    every observation since (:func:`~rta.spec.premises.prior`). A sound bound under the
    assumptions: the earlier prediction contains every run the model allows from then, and the
    later one every run from now, so a vehicle's occupancy lies in both (:meth:`clip`), and in
    the earlier standing-tail region too (:meth:`tail`). Only the sides the model bounds are
    kept: ``x`` on both, ``y`` except toward a lane the vehicle may enter
    (:func:`~rta.spec.premise_scene._may_enter`), where ``lo``/``hi`` are ``-inf``/``+inf``.
    This makes the prediction made at a later decision nest in the one the certificate rests on.

    Attributes:
        offset_s, dt_s: this decision's time after the prior's, and the sub-step.
        lo, hi: shape (n, T, 2): occupancy bounds at ``k dt_s`` after this decision (the earlier
            prediction, itself clipped by its own prior).
        tail_lo, tail_hi: shape (n, T, 2): the earlier standing-tail regions: the vehicle's
            occupancy at every time after ``k dt_s``
            (:attr:`~rta.spec.premise_types.Expectation.tail_lo`).
    """

    offset_s: float
    dt_s: float
    lo: np.ndarray = dataclasses.field(repr=False)
    hi: np.ndarray = dataclasses.field(repr=False)
    tail_lo: np.ndarray = dataclasses.field(repr=False)
    tail_hi: np.ndarray = dataclasses.field(repr=False)

    _memo: dict = dataclasses.field(default_factory=dict, init=False, repr=False, compare=False)

    def _index(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._lookup(times_s)[:2]

    def _lookup(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int, int] | None]:
        """``(k, ok, cols, run)`` of ``times_s``: each time's column and whether it is one, the
        columns of those that are, and ``run = (r0, r1, c0)`` when those are the times
        ``r0:r1`` and their columns run on from ``c0`` (slices: the same elements as the masks,
        read faster); memoised per grid (a decision asks for the same few)."""
        t = np.asarray(times_s, dtype=float)
        key = (t.shape, t.tobytes())
        got = self._memo.get(key)
        if got is None:
            k = np.rint(t / self.dt_s).astype(int)
            ok = (np.abs(k * self.dt_s - times_s) <= 1e-6) & (k >= 0) & (k < self.lo.shape[1])
            k = np.where(ok, k, 0)
            cols = k[ok]
            run = None
            if ok.ndim == 1 and cols.shape[0]:
                rows = np.flatnonzero(ok)
                n = rows.shape[0]
                if rows[-1] - rows[0] + 1 == n and np.array_equal(cols, cols[0] + np.arange(n)):
                    run = (int(rows[0]), int(rows[-1]) + 1, int(cols[0]))
            for arr in (k, ok, cols):
                arr.flags.writeable = False
            got = (k, ok, cols, run)
            self._memo[key] = got
        return got

    def clip(self, i: int, times_s: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vehicle ``i``'s occupancy boxes ``lo``/``hi`` (shape (T, 2) at ``times_s`` after this
        decision) intersected with the earlier prediction where it covers those times (new
        arrays; an empty intersection is kept as it comes: the model then excludes the vehicle
        there)."""
        if i >= self.lo.shape[0]:
            return lo, hi
        k, ok, cols, run = self._lookup(times_s)
        if run is not None:
            r0, r1, c0 = run
            a_lo, a_hi = self.lo[i, c0:c0 + r1 - r0], self.hi[i, c0:c0 + r1 - r0]
            if r0 == 0 and r1 == ok.shape[0] and lo.dtype == hi.dtype == a_lo.dtype == np.float64 \
                    and lo.shape == a_lo.shape and hi.shape == a_hi.shape:
                return np.maximum(lo, a_lo), np.minimum(hi, a_hi)  # (new arrays, the same values)
            lo = lo.copy()
            hi = hi.copy()
            lo[r0:r1] = np.maximum(lo[r0:r1], a_lo)
            hi[r0:r1] = np.minimum(hi[r0:r1], a_hi)
            return lo, hi
        lo = lo.copy()
        hi = hi.copy()
        lo[ok] = np.maximum(lo[ok], self.lo[i, cols])
        hi[ok] = np.minimum(hi[ok], self.hi[i, cols])
        return lo, hi

    def tail(self, i: int, t_stop_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The earlier certificate's standing-tail region of vehicle ``i`` for every time after
        ``t_stop_s`` (after this decision), as ``(lo, hi)`` over (x, y); ``None`` where it does
        not cover the time."""
        if i >= self.lo.shape[0]:
            return None
        k, ok = self._index(np.array([t_stop_s]))[:2]
        if not ok[0]:
            return None
        return self.tail_lo[i, int(k[0])], self.tail_hi[i, int(k[0])]


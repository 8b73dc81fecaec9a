"""The monitor's episode state about its premises: the prediction each certificate rests on,
the runtime premise check of every observation against it, the vehicles reported, and the
nesting of a decision's prediction in the certificate in force (:mod:`rta.spec.premises`).

A certificate rests on the prediction of the others made when it was made: every later
observation is checked against that prediction at the time elapsed (:meth:`PremiseWatch.observe`),
and every later decision's prediction is nested in it (:meth:`PremiseWatch.prior`), so that what
is certified at one decision stays certified at the next whenever the premises held — and is
reported whenever they did not.
"""

from __future__ import annotations

import collections

from rta.spec import SafetySpec, premises
from rta.world import WorldState

__all__ = ["PremiseWatch"]


class PremiseWatch:
    """The premise state of one episode (reset with the monitor).

    Attributes:
        expected: the last decision's prediction (its one-period lane-change freedom is the freshest).
        cert_expected: the prediction of the certificate in force.
        flood: the number of reports at each of the last ``flood_window`` decisions.
    """

    def __init__(self, flood_window: int) -> None:
        self.flood_window = flood_window
        self.reset()

    def reset(self) -> None:
        self.expected: premises.Expectation | None = None
        self.cert_expected: premises.Expectation | None = None
        self._observed: tuple[float, WorldState, tuple[premises.PremiseViolation, ...]] | None = None
        self.flood: collections.deque[int] = collections.deque(maxlen=self.flood_window)
        self._reported_ids: set[int] = set()
        self._since_cert: set[int] = set()  # identities reported since the certificate in force

    def observe(self, world: WorldState, spec: SafetySpec) -> tuple[premises.PremiseViolation, ...]:
        """The runtime premise check of ``world`` (:func:`rta.spec.premises.check`) against the
        prediction of the certificate in force at the time elapsed since, or, before any
        certificate, the last decision's; the same world checked twice gives the same answer."""
        if self._observed is not None and self._observed[1] is world:
            return self._observed[2]
        ref = self.cert_expected if self.cert_expected is not None else self.expected
        found = premises.check(ref, world, spec)
        if ref is not None and ref is not self.expected and self.expected is not None:
            # the last decision's own one-period prediction too (its lane-change freedom is
            # the freshest); each premise and vehicle reported once
            seen = {(v.vehicle, v.premise) for v in found}
            found = found + tuple(v for v in premises.check(self.expected, world, spec)
                                  if (v.vehicle, v.premise) not in seen)
        ids = {world.others[v.vehicle].vehicle_id for v in found if v.vehicle >= 0}
        self._reported_ids.update(ids)
        self._since_cert.update(ids)
        self._observed = (world.time_s, world, found)
        return found

    def reported(self, vehicle_id: int) -> bool:
        """Whether the premise check named the vehicle of this identity since the last reset."""
        return vehicle_id in self._reported_ids

    def prior(self, world: WorldState, spec: SafetySpec,
              violations: tuple[premises.PremiseViolation, ...]) -> premises.Prior | None:
        """What the certificate in force bounds of each vehicle whose premises held since
        (:func:`rta.spec.premises.prior`): the nesting of this decision's prediction."""
        return premises.prior(self.cert_expected, world, spec, self._since_cert, violations)

    def record(self, expected: premises.Expectation, certified_now: bool, reports: int) -> None:
        """A decision's prediction (the certificate's when ``certified_now``, or the first) and
        its number of reports (the flood's window)."""
        self.expected = expected
        if certified_now or self.cert_expected is None:
            self.cert_expected = expected
            self._since_cert = set()
        self.flood.append(reports)

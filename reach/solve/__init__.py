"""Reachability algorithms: :func:`reach_bicycle` and its :class:`Flowpipe`."""

from reach.solve.bicycle_reach import INTEGRATIONS, CorrelatedInputSet, Flowpipe, reach_bicycle

__all__ = ["reach_bicycle", "Flowpipe", "CorrelatedInputSet", "INTEGRATIONS"]

"""Reachability algorithms: :func:`reach_bicycle` and its :class:`Flowpipe`."""

from reach.solve.bicycle_reach import INTEGRATIONS, CorrelatedInputSet, Flowpipe, reach_bicycle
from reach.solve.taylor_reach import TaylorFlowpipe, reach_bicycle_taylor

__all__ = ["reach_bicycle", "Flowpipe", "CorrelatedInputSet", "INTEGRATIONS", "reach_bicycle_taylor", "TaylorFlowpipe"]

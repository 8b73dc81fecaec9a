"""Reachability: the problem (:class:`ReachProblem`), the algorithms (:class:`ZonotopeMethod`,
:class:`TaylorMethod`), :func:`solve`, and the functions behind them (:func:`reach_bicycle`,
:func:`reach_bicycle_taylor`) with their flowpipes (one protocol, :class:`FlowpipeLike`).

Modules: ``bicycle_reach`` (the zonotope method's driver and :class:`Flowpipe`), ``substep``
(one sub-step: linearisation and remainders), ``merge`` (order reduction, the merge of
input-split runs), ``taylor_reach`` (the Taylor-model method), ``problem`` (the problem /
algorithm / solve layer).
"""

from reach.solve.bicycle_reach import INTEGRATIONS, CorrelatedInputSet, Flowpipe, reach_bicycle
from reach.solve.problem import FlowpipeLike, ReachProblem, TaylorMethod, ZonotopeMethod, solve
from reach.solve.taylor_reach import TaylorFlowpipe, reach_bicycle_taylor

__all__ = ["reach_bicycle", "Flowpipe", "CorrelatedInputSet", "INTEGRATIONS", "reach_bicycle_taylor", "TaylorFlowpipe",
           "ReachProblem", "ZonotopeMethod", "TaylorMethod", "solve", "FlowpipeLike"]

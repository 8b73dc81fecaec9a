"""Set representations: :class:`Zonotope` and :class:`Interval` (a box is a zonotope)."""

from reach.sets.taylor import SupportBound, TaylorModel, TaylorModelSet
from reach.sets.zonotope import Interval, Zonotope

__all__ = ["Zonotope", "Interval", "TaylorModel", "TaylorModelSet", "SupportBound"]

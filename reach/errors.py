"""The project's error hierarchy.

Every error the toolkit raises on purpose derives from :class:`SimplexDriveError`, so a
caller can catch the project's errors in one clause. The subclasses also derive from the
matching built-in (``ValueError``, ``TypeError``) so that generic code keeps working.

Messages name the function that refused the input, what it expected and what it got.
"""

from __future__ import annotations

__all__ = [
    "SimplexDriveError",
    "InvalidInputError",
    "ShapeError",
    "NonFiniteError",
    "UnknownOptionError",
    "SolverError",
    "SetTooLargeError",
    "GuaranteeVoidError",
]


class SimplexDriveError(Exception):
    """Root of every error raised by simplex-drive (reach, rta, proofs)."""


class InvalidInputError(SimplexDriveError, ValueError):
    """An argument has the right type but a value the function cannot accept."""


class ShapeError(InvalidInputError):
    """An array argument has the wrong shape."""


class NonFiniteError(InvalidInputError):
    """An array argument holds NaN or infinite entries."""


class UnknownOptionError(InvalidInputError):
    """A named option (integration scheme, config key, method) is not one of the known ones."""


class SolverError(SimplexDriveError, RuntimeError):
    """A numerical solver (LP, QP) failed to return a usable answer."""


class SetTooLargeError(InvalidInputError):
    """A set leaves the domain a method covers (e.g. a speed set that reaches a saturation
    limit, which the Taylor-model reachability does not model)."""


class GuaranteeVoidError(SimplexDriveError, RuntimeError):
    """The runtime premise check reports so much that the declared model of the other vehicles
    is plainly wrong for this environment: the monitor's guarantee is void (raised only where
    the caller asked for it, ``RuntimeMonitor(on_flood="raise")``)."""


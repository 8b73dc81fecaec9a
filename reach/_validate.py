"""Validation helpers used at the public boundary of every package."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from reach.errors import InvalidInputError, NonFiniteError, ShapeError, UnknownOptionError

FloatArray = NDArray[np.float64]


def as_vector(value: Any, *, where: str, name: str, dim: int | None = None) -> FloatArray:
    """Return ``value`` as a read-only, finite float64 vector.

    Raises:
        ShapeError: if it is not 1-D, or not of length ``dim`` when given.
        NonFiniteError: if it contains NaN or an infinity.
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"{where}: expected {name} to be a numeric vector, got {type(value).__name__} ({exc})"
        ) from None
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ShapeError(f"{where}: expected {name} to be 1-D, got shape {arr.shape}")
    if dim is not None and arr.shape[0] != dim:
        raise ShapeError(f"{where}: expected {name} of length {dim}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{where}: expected {name} to be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def as_matrix(
    value: Any, *, where: str, name: str, rows: int | None = None
) -> FloatArray:
    """Return ``value`` as a read-only, finite float64 matrix with ``rows`` rows.

    A 1-D value is read as a single column. A matrix with zero columns is allowed.
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"{where}: expected {name} to be a numeric matrix, got {type(value).__name__} ({exc})"
        ) from None
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1) if arr.size else arr.reshape(rows or 0, 0)
    if arr.ndim != 2:
        raise ShapeError(f"{where}: expected {name} to be 2-D, got shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows:
        raise ShapeError(f"{where}: expected {name} with {rows} rows, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{where}: expected {name} to be finite, got non-finite entries")
    arr.setflags(write=False)
    return arr


def check_option(value: Any, allowed: Iterable[str], *, where: str, name: str) -> str:
    """Return ``value`` if it is one of ``allowed``; else raise :class:`UnknownOptionError`."""
    options = tuple(allowed)
    if not isinstance(value, str) or value not in options:
        raise UnknownOptionError(
            f"{where}: expected {name} to be one of {', '.join(map(repr, options))}, got {value!r}"
        )
    return value


def check_positive_int(value: Any, *, where: str, name: str, minimum: int = 1) -> int:
    """Return ``value`` if it is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidInputError(
            f"{where}: expected {name} to be an integer >= {minimum}, got {value!r}"
        )
    return int(value)


def check_positive_float(value: Any, *, where: str, name: str, allow_zero: bool = False) -> float:
    """Return ``value`` as a float if it is finite and > 0 (or >= 0 with ``allow_zero``)."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"{where}: expected {name} to be a number, got {type(value).__name__}"
        ) from None
    ok = np.isfinite(out) and (out >= 0 if allow_zero else out > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidInputError(f"{where}: expected {name} finite and {bound}, got {value!r}")
    return out

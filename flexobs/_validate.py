"""Boundary checks shared by the public constructors and functions."""

from __future__ import annotations

import math
from numbers import Real

import numpy as np

from .errors import ArgumentError, ArgumentTypeError, ShapeError

_FLOAT = np.dtype(float)


def as_vector(value, n: int, name: str, *, finite: bool = True) -> np.ndarray:
    """Return ``value`` as a float array of shape ``(n,)`` or raise :class:`ShapeError`."""
    if type(value) is np.ndarray and value.dtype == _FLOAT and value.shape == (n,):
        # Fast path for the common case. a @ a is finite exactly when every entry is, unless
        # it overflows, in which case the full check decides.
        if finite and not (math.isfinite(value @ value) or np.all(np.isfinite(value))):
            raise ArgumentError(f"{name} holds non-finite values: {value}")
        return value
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ArgumentTypeError(f"{name} must be an array of {n} numbers, got {value!r}") from exc
    if array.shape != (n,):
        raise ShapeError(f"{name} has shape {array.shape}, expected ({n},)")
    if finite and not np.all(np.isfinite(array)):
        raise ArgumentError(f"{name} holds non-finite values: {array}")
    return array


def as_matrix(value, n: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float array of shape ``(n, n)`` or raise :class:`ShapeError`."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ArgumentTypeError(f"{name} must be a {n}x{n} matrix, got {value!r}") from exc
    if array.shape != (n, n):
        raise ShapeError(f"{name} has shape {array.shape}, expected ({n}, {n})")
    if not np.all(np.isfinite(array)):
        raise ArgumentError(f"{name} holds non-finite values")
    return array


def is_symmetric(matrix: np.ndarray) -> bool:
    """Whether ``matrix`` is symmetric up to rounding (relative 1e-12 of its largest entry)."""
    scale = max(1.0, float(np.max(np.abs(matrix))))
    return bool(np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-12 * scale))


def check_spd(
    matrix: np.ndarray, label: str, error: type[Exception], symbol: str | None = None
) -> None:
    """Raise ``error`` naming ``label`` unless ``matrix`` is symmetric positive definite.

    ``symbol`` (default ``label``) is the matrix's letter in the asymmetry message.
    """
    symbol = symbol or label
    if not is_symmetric(matrix):
        raise error(
            f"{label} must be symmetric, got max |{symbol} - {symbol}^T| = "
            f"{np.max(np.abs(matrix - matrix.T)):.3g}"
        )
    smallest = min_eigenvalue(matrix)
    if smallest <= 0:
        raise error(f"{label} must be positive definite, its smallest eigenvalue is {smallest:.6g}")


def min_eigenvalue(matrix: np.ndarray) -> float:
    """Smallest eigenvalue of the symmetric part of ``matrix``."""
    return float(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))[0])


def as_number(
    value, name: str, unit: str = "", *, positive: bool = False, error: type = ArgumentError
) -> float:
    """Return ``value`` as a finite float; ``positive`` also asks for ``value > 0``.

    Raises :class:`ArgumentTypeError` for a value that is not a real number (a bool, a string,
    an array) and ``error`` (an :class:`ArgumentError` subclass, by default ArgumentError itself)
    for one that is not finite, or not positive when asked. ``unit`` (for instance ``" [s]"``)
    goes into the message.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ArgumentTypeError(f"{name} must be a number{unit}, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or (positive and not value > 0):
        what = "positive and finite" if positive else "finite"
        raise error(f"{name} must be {what}{unit}, got {value!r}")
    return value

"""Argument checks at the public boundary: real arrays of the right shape, named in the message."""

from __future__ import annotations

from typing import Any

import numpy as np

from quickgrasp.errors import InputError, InputTypeError

__all__ = ["real_array"]


def real_array(name: str, value: Any, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """``value`` as a float64 array, refusing what a cast would silently change.

    Args:
        name: how the message names the argument (``"points"``, ``"com"``).
        value: array-like of real numbers (ints or floats).
        shape: the wanted shape; ``None`` entries match any length.

    Raises:
        InputTypeError: not numeric (None, strings, objects), complex (the imaginary part
            would be dropped) or boolean.
        InputError: the wrong shape.
    """
    if value is None:
        raise InputTypeError(f"{name} must be an array of numbers, got None")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nesting and the like
        raise InputError(f"{name} must be a numeric array{_shape_text(shape)}: {exc}") from None
    if arr.dtype.kind == "c":
        raise InputTypeError(
            f"{name} holds complex numbers; give real coordinates "
            "(take .real only if the imaginary part is known to be 0)"
        )
    if arr.dtype.kind == "b":
        raise InputTypeError(f"{name} holds booleans; give real numbers")
    if arr.dtype.kind not in "iuf":
        raise InputTypeError(f"{name} must hold real numbers, got {_describe(value, arr)}")
    arr = arr.astype(np.float64, copy=False)
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape))
        if not ok:
            raise InputError(f"{name} must have shape {_shape_text(shape).strip()}, got {arr.shape}")
    return arr


def _shape_text(shape: tuple[int | None, ...] | None) -> str:
    if shape is None:
        return ""
    inner = ", ".join("N" if s is None else str(s) for s in shape)
    return f" ({inner}{',' if len(shape) == 1 else ''})"


def _describe(value: Any, arr: np.ndarray) -> str:
    if arr.dtype.kind in "US":
        return "strings"
    return f"{type(value).__name__} of dtype {arr.dtype}"

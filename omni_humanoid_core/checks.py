"""Input checks and the array type shared by the core: one implementation of each.

Every core function validates its arguments with these, so a bad shape or a NaN fails
where it enters, with the argument's name in the message, instead of as a NaN later.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

#: Float arrays of any shape; shapes and units are given in names and docstrings.
FloatArray = npt.NDArray[np.float64]


def all_finite(*values: npt.ArrayLike) -> bool:
    """True if every entry of every value is finite (False for any NaN or infinity).

    The same answer as ``np.isfinite(value).all()`` for each, several times faster on the
    few numbers of a message or a loop state, which is what the nodes check at 250 Hz.

    Example:
        >>> all_finite(1.0, [2.0, 3.0], np.zeros((2, 2)))
        True
        >>> all_finite(np.array([1.0, np.inf]))
        False
    """
    for value in values:
        if isinstance(value, np.ndarray):
            items = value.ravel().tolist()
        elif isinstance(value, float | int):
            items = [value]
        else:
            items = np.asarray(value, dtype=np.float64).ravel().tolist()
        if not all(map(math.isfinite, items)):
            return False
    return True


def finite_array(value: npt.ArrayLike, name: str, shape: tuple[int, ...] | None = None
                 ) -> FloatArray:
    """``value`` as a float array, checked to be finite (and of ``shape`` if given).

    Example:
        >>> finite_array([1, 2], "x", (2,)).tolist()
        [1.0, 2.0]
        >>> finite_array([1.0, float("nan")], "x")
        Traceback (most recent call last):
        ...
        ValueError: x must be finite, got array([ 1., nan])

    Raises:
        ValueError: naming ``name``, for another shape or a NaN or infinite entry.
    """
    array = np.asarray(value, dtype=np.float64)
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not all_finite(array):
        raise ValueError(f"{name} must be finite, got {array!r}")
    return array


def finite_float(value: npt.ArrayLike, name: str) -> float:
    """``value`` as a float, checked to be finite; ValueError naming ``name`` otherwise.

    Example:
        >>> finite_float(2, "t")
        2.0
    """
    if isinstance(value, float | int) and math.isfinite(value):
        return float(value)
    return float(finite_array(value, name))


def finite_vector(value: npt.ArrayLike, size: int, name: str) -> FloatArray:
    """``value`` as a finite float (size,) array; ValueError naming ``name`` otherwise."""
    return finite_array(value, name, (size,))


def check_dt(dt: float) -> float:
    """Raise ValueError unless ``dt`` is a positive finite step in seconds."""
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt must be positive and finite, got {dt}")
    return dt


def check_positive(value: float, name: str) -> float:
    """``value`` if it is positive and finite; ValueError naming ``name`` otherwise."""
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value}")
    return value

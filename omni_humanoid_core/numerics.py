"""Numerical derivative and integral used by the observers (paper eqs 19 and 25).

Pure numpy. Every function takes its timestamps explicitly; nothing reads a clock.
Values may be scalars or arrays (for example the (4,) wheel angles); a scalar comes
back as a 0-d float64 array, so call ``float()`` on it when a Python float is wanted.

Errata followed here (see ``docs/equations.md``):

- Erratum 3: eq (19) divides by ``(t_k - t_{k-1})(t_{k-1} - t_{k-2})`` (units s^2).
  We use the exact three-point backward formula of the Lagrange polynomial instead,
  which reduces to ``(3 f2 - 4 f1 + f0) / (2 h)`` on uniform steps.
- Erratum 6: eq (25) is the composite trapezoid rule for uniform steps; the online
  integrator uses the incremental form, which also handles unequal steps.
"""

from __future__ import annotations

import numpy.typing as npt

from omni_humanoid_core.checks import FloatArray, finite_array, finite_float


def three_point_backward_derivative(
    times: npt.ArrayLike, values: npt.ArrayLike
) -> FloatArray:
    """Derivative at the newest of three samples, exact for quadratics (corrected eq 19).

    It differentiates the Lagrange polynomial through ``(t0, f0), (t1, f1), (t2, f2)``
    at ``t2``. With ``h1 = t1 - t0`` and ``h2 = t2 - t1``::

        f'(t2) = h2 / (h1 (h1 + h2)) f0 - (h1 + h2) / (h1 h2) f1
                 + (h1 + 2 h2) / (h2 (h1 + h2)) f2

    On uniform steps ``h`` this is ``(3 f2 - 4 f1 + f0) / (2 h)``. The error is O(h^2).

    Example:
        >>> float(three_point_backward_derivative([0.0, 1.0, 2.0], [0.0, 1.0, 4.0]))
        4.0

    Args:
        times: (3,) sample times in s, oldest first, strictly increasing.
        values: (3, ...) samples in any unit U; row i is sampled at ``times[i]``.

    Returns:
        The derivative at ``times[2]`` in U/s, shape ``values.shape[1:]``.

    Raises:
        ValueError: if the shapes are wrong, an input is not finite, or the times are
            not strictly increasing.
    """
    t = finite_array(times, "times")
    f = finite_array(values, "values")
    if t.shape != (3,) or f.ndim < 1 or f.shape[0] != 3:
        raise ValueError(f"need shapes times (3,), values (3, ...); got {t.shape}, {f.shape}")
    h1 = t[1] - t[0]
    h2 = t[2] - t[1]
    if h1 <= 0.0 or h2 <= 0.0:
        raise ValueError(f"times must be strictly increasing, got {t.tolist()}")
    return lagrange_backward_derivative(float(t[0]), float(t[1]), float(t[2]), f[0], f[1], f[2])


def lagrange_backward_derivative(t0: float, t1: float, t2: float, f0: FloatArray,
                                 f1: FloatArray, f2: FloatArray) -> FloatArray:
    """The formula of :func:`three_point_backward_derivative` on samples the caller has
    checked (finite, ``t0 < t1 < t2``, one shape), without checking them again: the
    observer takes three derivatives per 250 Hz sample."""
    h1 = t1 - t0
    h2 = t2 - t1
    # eq. (19), corrected: docs/equations.md erratum 3 (Lagrange three-point backward)
    result: FloatArray = (
        h2 / (h1 * (h1 + h2)) * f0
        - (h1 + h2) / (h1 * h2) * f1
        + (h1 + 2.0 * h2) / (h2 * (h1 + h2)) * f2
    )
    return result


class BackwardDerivative:
    """Online backward derivative of a sampled signal (corrected eq 19).

    Keeps the last three samples ``(t, value)``. :meth:`update` returns ``None`` for the
    first sample after construction or :meth:`reset`, the two-point backward difference
    ``(f1 - f0) / (t1 - t0)`` (first order) for the second, and the three-point formula
    of :func:`three_point_backward_derivative` (second order) from the third on.

    Every sample must have the shape of the first one.
    """

    def __init__(self) -> None:
        self._times: list[float] = []
        self._values: list[FloatArray] = []

    def reset(self) -> None:
        """Forget all samples; the next update returns ``None`` again."""
        self._times.clear()
        self._values.clear()

    def update(self, t: float, value: npt.ArrayLike) -> FloatArray | None:
        """Add a sample and return the derivative at ``t``.

        Args:
            t: sample time in s, later than the previous sample.
            value: sample in any unit U, scalar or array.

        Returns:
            The derivative in U/s (shape of ``value``), or ``None`` for the first sample.

        Raises:
            ValueError: if ``t`` or ``value`` is not finite, ``t`` is not later than the
                previous sample, or the shape of ``value`` changed. The state is then
                unchanged.
        """
        t_s = finite_float(t, "t")
        f = finite_array(value, "value")
        if self._times:
            if t_s <= self._times[-1]:
                raise ValueError(f"t must increase: {t_s} after {self._times[-1]}")
            if f.shape != self._values[-1].shape:
                raise ValueError(f"value shape changed: {f.shape} after {self._values[-1].shape}")
        self._times = [*self._times[-2:], t_s]
        self._values = [*self._values[-2:], f]
        if len(self._times) == 1:
            return None
        if len(self._times) == 2:
            slope: FloatArray = (self._values[1] - self._values[0]) / (
                self._times[1] - self._times[0]
            )
            return slope
        (t0, t1, t2), (f0, f1, f2) = self._times, self._values
        return lagrange_backward_derivative(t0, t1, t2, f0, f1, f2)


class TrapezoidIntegrator:
    """Online trapezoid integral of a sampled signal (Def. 3, eq 25, incremental form).

    Each sample after the first adds ``(t_k - t_{k-1}) (f_k + f_{k-1}) / 2``
    (erratum 6), so unequal steps are handled. The first sample after construction
    or :meth:`reset` only starts the integral at its time.

    Args:
        initial: the integral's starting value (unit U*s), scalar or array. Its shape
            is the shape every integrand sample must have.
    """

    def __init__(self, initial: npt.ArrayLike = 0.0) -> None:
        self._value = finite_array(initial, "initial").copy()
        self._last: tuple[float, FloatArray] | None = None

    @property
    def value(self) -> FloatArray:
        """The current integral, in U*s (a copy)."""
        return self._value.copy()

    def reset(self, value: npt.ArrayLike = 0.0) -> None:
        """Restart the integral at ``value`` (which sets the shape again).

        The next sample starts a new segment.

        Raises:
            ValueError: if ``value`` is not finite.
        """
        self._value = finite_array(value, "value").copy()
        self._last = None

    def update(self, t: float, f: npt.ArrayLike) -> FloatArray:
        """Add a sample of the integrand and return the integral up to ``t``.

        Args:
            t: sample time in s, later than the previous sample.
            f: the integrand in unit U, with the shape of the integral.

        Returns:
            The integral in U*s (a copy).

        Raises:
            ValueError: if ``t`` or ``f`` is not finite, ``t - t_previous <= 0``, or the
                shape of ``f`` is not the integral's. The state is then
                unchanged.
        """
        t_s = finite_float(t, "t")
        f_k = finite_array(f, "f")
        if f_k.shape != self._value.shape:
            raise ValueError(f"f shape {f_k.shape} does not match integral {self._value.shape}")
        if self._last is not None:
            t_prev, f_prev = self._last
            dt = t_s - t_prev
            if dt <= 0.0:
                raise ValueError(f"dt must be positive, got {dt} (t={t_s} after {t_prev})")
            self._value = self._value + dt * (f_k + f_prev) / 2.0  # eq. (25), erratum 6
        self._last = (t_s, f_k)
        return self.value


def composite_trapezoid(samples: npt.ArrayLike, t_start: float, t_end: float) -> FloatArray:
    """Composite trapezoid rule on uniform samples, in the paper's form (eq 25).

    ``(t_N - t_0) / (2 N) * (f_0 + 2 sum_{k=1}^{N-1} f_k + f_N)``, where ``N`` is the
    number of intervals, so ``samples`` holds ``N + 1`` values.

    Example:
        >>> float(composite_trapezoid([0.0, 1.0, 2.0], 0.0, 2.0))
        2.0

    Args:
        samples: (N + 1, ...) integrand values in unit U at uniform times from
            ``t_start`` to ``t_end``.
        t_start: t_0 in s.
        t_end: t_N in s, greater than ``t_start``.

    Returns:
        The integral in U*s, shape ``samples.shape[1:]``.

    Raises:
        ValueError: if fewer than two samples are given, an input is not finite, or
            ``t_end <= t_start``.
    """
    f = finite_array(samples, "samples")
    t0 = finite_float(t_start, "t_start")
    t_n = finite_float(t_end, "t_end")
    if f.ndim < 1 or f.shape[0] < 2:
        raise ValueError(f"need at least two samples, got shape {f.shape}")
    if t_n <= t0:
        raise ValueError(f"t_end must exceed t_start, got {t0} and {t_n}")
    n = f.shape[0] - 1
    # eq. (25), Def. 3
    result: FloatArray = (t_n - t0) / (2.0 * n) * (f[0] + 2.0 * f[1:-1].sum(axis=0) + f[-1])
    return result

"""Tests of the corrected eq 19 derivative and the eq 25 trapezoid integrals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from omni_humanoid_core.numerics import (
    BackwardDerivative,
    TrapezoidIntegrator,
    composite_trapezoid,
    three_point_backward_derivative,
)

coef = st.floats(-10.0, 10.0)
step = st.floats(1e-2, 1.0)
start = st.floats(-10.0, 10.0)


def _times(t0: float, h1: float, h2: float) -> np.ndarray:
    return np.array([t0, t0 + h1, t0 + h1 + h2])


@settings(max_examples=50, deadline=None)
@given(a=coef, b=coef, c=coef, t0=start, h1=step, h2=step)
def test_derivative_exact_on_quadratics_with_unequal_steps(
    a: float, b: float, c: float, t0: float, h1: float, h2: float
) -> None:
    t = _times(t0, h1, h2)
    d = three_point_backward_derivative(t, a + b * t + c * t**2)
    assert_allclose(d, b + 2.0 * c * t[2], rtol=1e-8, atol=1e-6)


@settings(max_examples=50, deadline=None)
@given(a=coef, b=coef, t0=start, h1=step, h2=step)
def test_derivative_exact_on_linear_arrays(
    a: float, b: float, t0: float, h1: float, h2: float
) -> None:
    t = _times(t0, h1, h2)
    slopes = np.array([b, -b, 2.0 * b, 0.5])
    values = a + np.outer(t, slopes)  # (3, 4), e.g. four wheel angles
    d = three_point_backward_derivative(t, values)
    assert d.shape == (4,)
    assert_allclose(d, slopes, rtol=1e-8, atol=1e-6)


def test_derivative_reduces_to_uniform_formula() -> None:
    h = 0.01
    f = np.array([0.3, 0.7, 1.6])
    d = three_point_backward_derivative([1.0, 1.0 + h, 1.0 + 2 * h], f)
    assert d.shape == ()
    assert_allclose(d, (3 * f[2] - 4 * f[1] + f[0]) / (2 * h), rtol=1e-12)


def _max_derivative_error(steps: np.ndarray) -> float:
    """Largest error of BackwardDerivative on sin(t), after its warm-up samples."""
    times = np.concatenate([[0.0], np.cumsum(steps)])
    derivative = BackwardDerivative()
    errors = []
    for k, t in enumerate(times):
        d = derivative.update(float(t), math.sin(t))
        if k >= 2:
            assert d is not None
            errors.append(abs(float(d) - math.cos(t)))
    return max(errors)


@pytest.mark.parametrize(
    "pattern",
    [np.array([1.0]), np.array([1.0, 1.5])],
    ids=["uniform", "alternating_h_1.5h"],
)
def test_derivative_error_drops_4x_when_step_halves(pattern: np.ndarray) -> None:
    h = 0.05
    span = 3.0
    coarse = np.resize(pattern * h, int(span / (h * pattern.mean())))
    fine = np.resize(pattern * h / 2, 2 * coarse.size)
    ratio = _max_derivative_error(coarse) / _max_derivative_error(fine)
    assert 3.0 < ratio < 5.0


def test_backward_derivative_warm_up_and_reset() -> None:
    derivative = BackwardDerivative()
    assert derivative.update(0.0, 1.0) is None
    two_point = derivative.update(0.5, 2.0)
    assert two_point is not None
    assert_allclose(two_point, 2.0)  # (2 - 1) / 0.5
    three_point = derivative.update(1.0, 4.0)  # the samples lie on f = 1 + t + 2 t^2
    assert three_point is not None
    assert_allclose(three_point, 5.0)  # f'(1) = 1 + 4 t
    derivative.reset()
    assert derivative.update(0.0, 5.0) is None


@pytest.mark.parametrize(
    ("t", "value"),
    [(1.0, 0.0), (0.5, 0.0), (math.nan, 0.0), (2.0, math.nan), (2.0, math.inf)],
    ids=["equal_t", "earlier_t", "nan_t", "nan_value", "inf_value"],
)
def test_backward_derivative_rejects_bad_samples(t: float, value: float) -> None:
    derivative = BackwardDerivative()
    derivative.update(0.0, 0.0)
    derivative.update(1.0, 1.0)
    with pytest.raises(ValueError):
        derivative.update(t, value)
    good = derivative.update(2.0, 2.0)  # the rejected sample left the state unchanged
    assert good is not None
    assert_allclose(good, 1.0)


def test_backward_derivative_rejects_shape_change() -> None:
    derivative = BackwardDerivative()
    derivative.update(0.0, np.zeros(4))
    with pytest.raises(ValueError, match="shape"):
        derivative.update(1.0, np.zeros(3))


def test_three_point_rejects_bad_inputs() -> None:
    with pytest.raises(ValueError, match="increasing"):
        three_point_backward_derivative([0.0, 1.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="shape"):
        three_point_backward_derivative([0.0, 1.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="finite"):
        three_point_backward_derivative([0.0, 1.0, 2.0], [0.0, math.nan, 2.0])


@settings(max_examples=50, deadline=None)
@given(
    a=coef,
    b=coef,
    t0=start,
    steps=st.lists(step, min_size=1, max_size=20),
    initial=coef,
)
def test_trapezoid_exact_on_linear_signals(
    a: float, b: float, t0: float, steps: list[float], initial: float
) -> None:
    times = t0 + np.concatenate([[0.0], np.cumsum(steps)])
    integrator = TrapezoidIntegrator(initial)
    for t in times:
        result = integrator.update(float(t), a + b * t)
    t_n = times[-1]
    exact = initial + a * (t_n - t0) + b * (t_n**2 - t0**2) / 2.0
    assert_allclose(result, exact, rtol=1e-9, atol=1e-8)


def _trapezoid_error_on_sin(h: float) -> float:
    integrator = TrapezoidIntegrator()
    times = np.arange(0.0, 3.0 + h / 2, h)
    for t in times:
        result = integrator.update(float(t), math.sin(t))
    return abs(float(result) - (1.0 - math.cos(times[-1])))


def test_trapezoid_error_drops_4x_when_step_halves() -> None:
    ratio = _trapezoid_error_on_sin(0.1) / _trapezoid_error_on_sin(0.05)
    assert 3.0 < ratio < 5.0


def test_trapezoid_arrays_and_reset() -> None:
    integrator = TrapezoidIntegrator(np.zeros(2))
    integrator.update(0.0, [1.0, 2.0])
    assert_allclose(integrator.update(2.0, [1.0, 2.0]), [2.0, 4.0])
    integrator.reset(np.array([10.0, 20.0]))
    assert_allclose(integrator.update(5.0, [3.0, 3.0]), [10.0, 20.0])  # new segment starts
    assert_allclose(integrator.update(6.0, [3.0, 3.0]), [13.0, 23.0])
    assert_allclose(integrator.value, [13.0, 23.0])


@pytest.mark.parametrize(
    ("t", "f"),
    [(1.0, 0.0), (0.5, 0.0), (math.inf, 0.0), (2.0, math.nan), (2.0, -math.inf)],
    ids=["dt_zero", "dt_negative", "inf_t", "nan_f", "inf_f"],
)
def test_trapezoid_rejects_bad_samples(t: float, f: float) -> None:
    integrator = TrapezoidIntegrator()
    integrator.update(1.0, 1.0)
    with pytest.raises(ValueError):
        integrator.update(t, f)
    assert_allclose(integrator.update(2.0, 1.0), 1.0)  # state unchanged by the rejection


def test_trapezoid_rejects_shape_mismatch_and_bad_reset() -> None:
    integrator = TrapezoidIntegrator(np.zeros(4))
    with pytest.raises(ValueError, match="shape"):
        integrator.update(0.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        integrator.reset(math.nan)


@settings(max_examples=50, deadline=None)
@given(
    samples=st.lists(coef, min_size=2, max_size=30),
    t0=start,
    h=step,
)
def test_composite_rule_equals_online_form(samples: list[float], t0: float, h: float) -> None:
    t_n = t0 + h * (len(samples) - 1)
    integrator = TrapezoidIntegrator()
    for k, f in enumerate(samples):
        online = integrator.update(t0 + k * h, f)
    assert_allclose(composite_trapezoid(samples, t0, t_n), online, rtol=1e-9, atol=1e-9)


def test_composite_rule_value_and_errors() -> None:
    t = np.linspace(0.0, math.pi, 201)
    assert_allclose(composite_trapezoid(np.sin(t), 0.0, math.pi), 2.0, atol=1e-4)
    with pytest.raises(ValueError, match="two samples"):
        composite_trapezoid([1.0], 0.0, 1.0)
    with pytest.raises(ValueError, match="exceed"):
        composite_trapezoid([1.0, 2.0], 1.0, 1.0)

"""The chirp source reproduces paper Eq 23 and its derivatives."""

import math

import numpy as np
import pytest

from quadload_drake.systems.chirp import ChirpSource, chirp_reference

A, F_MAX, T_MAX, T0, Y0 = -0.2, 0.7, 20.0, 2.0, 0.5


def source_output(t):
    source = ChirpSource(Y0, A, F_MAX, T_MAX, T0)
    context = source.CreateDefaultContext()
    context.SetTime(t)
    return source.get_output_port().Eval(context)


@pytest.mark.parametrize("t", [2.0, 3.3, 9.1, 15.0, 21.99])
def test_values_follow_eq_23(t):
    lam = 2 * math.pi * F_MAX / T_MAX
    assert lam == pytest.approx(0.2199, abs=1e-4)  # the paper's λ
    tau = t - T0
    assert source_output(t)[0] == pytest.approx(Y0 + A * math.sin(0.5 * lam * tau**2), abs=1e-14)


@pytest.mark.parametrize("t", [2.5, 7.0, 13.7, 21.0])
def test_derivatives_match_finite_differences(t):
    h = 1e-5
    y = lambda s: chirp_reference(s, Y0, A, F_MAX, T_MAX, T0)  # noqa: E731
    _, yd, ydd = y(t)
    assert yd == pytest.approx((y(t + h)[0] - y(t - h)[0]) / (2 * h), rel=1e-6, abs=1e-9)
    assert ydd == pytest.approx((y(t + h)[1] - y(t - h)[1]) / (2 * h), rel=1e-6, abs=1e-8)


def test_frequency_sweeps_linearly_to_f_max():
    """Zero crossings sit where the phase ½λτ² = kπ; the last period is 1/f_max."""
    lam = 2 * math.pi * F_MAX / T_MAX
    t = np.linspace(T0, T0 + T_MAX, 400001)
    y = np.array([chirp_reference(s, 0.0, 1.0, F_MAX, T_MAX, T0)[0] for s in t])
    sign_change = np.flatnonzero(np.diff(np.sign(y[1:-1])) != 0) + 1
    crossings = t[sign_change]
    k = np.arange(1, crossings.size + 1)
    np.testing.assert_allclose(crossings, T0 + np.sqrt(2 * k * math.pi / lam), atol=1e-4)
    assert lam * T_MAX / (2 * math.pi) == pytest.approx(F_MAX)


def test_holds_outside_the_chirp():
    before, after = source_output(0.5), source_output(T0 + T_MAX + 1.0)
    np.testing.assert_allclose(before, [Y0, 0.0, 0.0])
    end = chirp_reference(T0 + T_MAX, Y0, A, F_MAX, T_MAX, T0)[0]
    np.testing.assert_allclose(after, [end, 0.0, 0.0])

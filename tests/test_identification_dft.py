"""Paper Eq 13–15: the band and the DFT, direct and recursive."""

import numpy as np
import pytest

from quadload_drake.common.errors import InputError
from quadload_drake.identification.dft import (
    band,
    dft,
    dft_direct,
    recursive_dft,
    recursive_dft_block,
    recursive_dft_step,
    rotation_powers,
)


def test_band_is_eq15_in_rad_per_second():
    k, omega = band(2500, 100.0, 0.7)  # Δf = 0.04 Hz, m = ⌊0.7/0.04⌋ = 17
    np.testing.assert_array_equal(k, np.arange(1, 18))
    np.testing.assert_allclose(omega, 2 * np.pi * 0.04 * k, rtol=1e-15)


def test_band_keeps_a_bin_exactly_at_f_max():
    k, _ = band(2500, 100.0, 2.0)  # 2.0/0.04 = 50 exactly, despite rounding
    assert k[-1] == 50


def test_band_shorter_than_one_period_is_an_input_error():
    with pytest.raises(InputError, match="one period"):
        band(50, 100.0, 1.0)


def test_recursive_dft_equals_direct_sum_eq13():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((2, 2500))
    k = np.arange(1, 60)
    direct = dft_direct(x, k)
    np.testing.assert_allclose(recursive_dft(x, k), direct, rtol=0, atol=1e-9)
    assert np.max(np.abs(recursive_dft(x, k) - direct)) / np.max(np.abs(direct)) < 1e-12


def test_fft_equals_direct_sum_eq13():
    rng = np.random.default_rng(4)
    x = rng.standard_normal(777)
    k = np.arange(1, 40)
    np.testing.assert_allclose(dft(x, k), dft_direct(x, k), rtol=0, atol=1e-9)


def test_a_block_of_eq14_steps_equals_the_steps_one_by_one():
    rng = np.random.default_rng(5)
    k, n = np.arange(1, 18), 2459
    powers = rotation_powers(k, n, 50)
    np.testing.assert_allclose(powers[1], np.exp(2j * np.pi * k / n), rtol=1e-15)
    one_by_one = block = rng.standard_normal((2, k.size)) + 1j * rng.standard_normal((2, k.size))
    x = rng.standard_normal((2, 73))
    for sample in x.T:
        one_by_one = recursive_dft_step(one_by_one, sample, powers[1])
    for start, stop in ((0, 50), (50, 51), (51, 73)):
        block = recursive_dft_block(block, x[:, start:stop], powers)
    scale = np.abs(one_by_one).max()
    assert np.abs(block - one_by_one).max() < 1e-13 * scale

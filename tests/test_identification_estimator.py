"""Paper Eq 11–12, 16–17 on logs generated exactly by a known LOES (Eq 9 simulated in Drake)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadload_drake.identification.estimator import identify
from quadload_drake.identification.loes import PAPER_LOES, Loes
from quadload_drake.identification.synthetic import synthetic_log

# The paper's identification flight (Eq 23: chirp to 0.7 Hz over 20 s), logged 2 s past the chirp.
SWINGING = dict(f_max=0.7, chirp=20.0, settle=2.0)


def relative_errors(estimate, truth):
    return (
        abs(estimate.K / truth.K - 1),
        abs(estimate.wn / truth.wn - 1),
        abs(estimate.zeta / truth.zeta - 1),
    )


@pytest.fixture(scope="module")
def swinging_log():
    """Paper Eq 24 LOES, 100 Hz, 1 mm noise on every position, the load still swinging at the
    end."""
    return synthetic_log(PAPER_LOES, noise=0.001, seed=7, **SWINGING)


def test_the_log_ends_with_the_load_still_swinging(swinging_log):
    y_e = swinging_log.y_e
    assert np.max(np.abs(y_e[-100:])) > 0.4 * np.max(np.abs(y_e))


def test_transient_estimator_recovers_the_loes(swinging_log):
    e = identify(swinging_log)
    dK, dwn, dzeta = relative_errors(e, PAPER_LOES)
    assert dK < 0.01 and dwn < 0.01 and dzeta < 0.10
    assert e.method == "transient" and e.warnings == ()


def test_paper_estimator_is_biased_on_the_same_log(swinging_log):
    e = identify(swinging_log, method="paper")
    dK, _, dzeta = relative_errors(e, PAPER_LOES)
    assert dK > 0.03 and dzeta > 0.15
    assert any("still swinging" in w or "swings at the end" in w for w in e.warnings)


def test_transient_term_is_exact_on_noise_free_data():
    # T(jω) = e^{jωh/2}(c0 + c1 jω) leaves only the differentiator's 0.1 % in-band error, far below
    # it.
    e = identify(synthetic_log(PAPER_LOES, noise=0.0, **SWINGING))
    assert max(relative_errors(e, PAPER_LOES)) < 5e-4


def test_the_identified_loes_predicts_the_swing(swinging_log):
    assert identify(swinging_log).fit_percent > 95.0


def test_numerator_zero_recovers_b1():
    truth = Loes(K=-1.2, wn=4.0, zeta=0.08, b1=-0.05)
    e = identify(synthetic_log(truth, noise=0.0005, seed=2, **SWINGING), numerator="zero")
    assert abs(e.b1 - truth.b1) < 0.01 and abs(e.K / truth.K - 1) < 0.01


def test_the_estimate_is_the_planning_model(swinging_log):
    e = identify(swinging_log)
    system = e.loes.linear_system()
    np.testing.assert_allclose(system.A()[3, 2:], [-(e.wn**2), -2 * e.zeta * e.wn])
    np.testing.assert_allclose(system.B()[3, 0], e.K)


def test_band_and_sizes_follow_eq15(swinging_log):
    e = identify(swinging_log, f_max=1.0)
    assert e.n_samples == swinging_log.n and e.N < e.n_samples
    assert e.band_hz[0] == pytest.approx(e.rate_hz / e.N)
    assert e.band_hz[1] <= 1.0 < e.band_hz[1] + e.rate_hz / e.N


@given(
    K=st.floats(-2.0, -0.5),
    wn=st.floats(2.5, 6.5),
    zeta=st.floats(0.02, 0.3),
    seed=st.integers(0, 2**16),
)
def test_any_small_angle_loes_is_recovered(K, wn, zeta, seed):
    truth = Loes(K, wn, zeta)
    log = synthetic_log(truth, noise=0.001, seed=seed, f_max=1.2, chirp=20.0, settle=2.0)
    dK, dwn, dzeta = relative_errors(identify(log), truth)
    assert dK < 0.01 and dwn < 0.01 and dzeta < 0.10

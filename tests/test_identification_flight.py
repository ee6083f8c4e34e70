"""The chirp identification flight (paper §IV-A, Fig 3) on the hybrid plant."""

import math

import numpy as np
import pytest

from quadload_drake.cli import main
from quadload_drake.flights.identification_flight import fly_identification
from quadload_drake.identification.logs import read_log
from quadload_drake.world import Load, World


@pytest.fixture(scope="module")
def flight():
    return fly_identification(World())


@pytest.fixture(scope="module")
def light_flight():
    return fly_identification(World(load=Load(mass=0.005)))


def tracking_gain(record, f):
    """|y_Q|/|y_r| at the chirp's instantaneous frequency f (local least-squares sinusoid fit)."""
    c = World().chirp
    lam = 2 * math.pi * c.f_max / c.duration
    t = record.t
    centre = c.start + 2 * math.pi * f / lam
    near = np.abs(t - centre) < 0.5 / f
    phase = 0.5 * lam * (t[near] - c.start) ** 2
    basis = np.column_stack([np.sin(phase), np.cos(phase), np.ones(near.sum())])
    amplitude = [
        np.hypot(*np.linalg.lstsq(basis, s[near], rcond=None)[0][:2])
        for s in (record.state[:, 0], record.reference[:, 0])
    ]
    return amplitude[0] / amplitude[1]


def test_flight_is_finite_taut_and_within_the_small_angle_range(flight):
    assert np.all(np.isfinite(flight.state)) and np.all(np.isfinite(flight.markers))
    assert np.all(flight.taut) and flight.min_tension_n > 0.3
    assert math.degrees(flight.peak_swing_rad) <= 25.0


def test_load_swing_peaks_near_the_pendulum_frequency(flight):
    """|Y_e/Ÿ_Q| over the chirp band peaks at √(g/L) (paper Eq 8's ω_n for the real cable)."""
    t, x = flight.t, flight.state
    y_e = x[:, 4] * np.sin(x[:, 3])
    ydd = np.gradient(x[:, 5], t)
    n = 16 * t.size  # zero-padded: bins of 2.5 mHz instead of 1/25 s
    freqs = np.fft.rfftfreq(n, t[1] - t[0])
    ratio = np.abs(np.fft.rfft(y_e, n) / np.fft.rfft(ydd, n))
    band = (freqs > 0.2) & (freqs < 0.7)
    peak = freqs[band][np.argmax(ratio[band])]
    assert 2 * math.pi * peak == pytest.approx(math.sqrt(9.81 / 1.0), rel=0.03)


def test_quad_tracks_the_chirp_at_low_frequency(flight):
    assert tracking_gain(flight, 0.15) == pytest.approx(1.0, abs=0.08)


def test_load_pull_lowers_the_quad_amplitude_above_resonance(flight, light_flight):
    """Above ω_n the load swings against the quad and its pull shrinks the quad's amplitude
    (the decline of paper Fig 3a); a 5 g load does not."""
    assert tracking_gain(flight, 0.6) < 0.7 * tracking_gain(light_flight, 0.6)


def test_csv_log_round_trips(flight, tmp_path):
    log = flight.flight_log()
    path = tmp_path / "id.csv"
    from quadload_drake.identification.logs import write_log

    write_log(path, log)
    back = read_log(path)
    for name in ("t", "y_Q", "z_Q", "y_P", "z_P", "y_r"):
        np.testing.assert_allclose(getattr(back, name), getattr(log, name), rtol=0, atol=1e-12)


def test_idflight_command_writes_the_mocap_log(tmp_path, capsys):
    path = tmp_path / "log.csv"
    assert main(["idflight", "--csv", str(path)]) == 0
    assert path.read_text().splitlines()[0].startswith("t,y_Q,z_Q,y_P,z_P")
    log = read_log(path)
    assert log.rate_hz == pytest.approx(100.0) and log.t[-1] == pytest.approx(25.0)
    assert "peak swing" in capsys.readouterr().out


def test_identified_loes_matches_the_pendulum_it_flew(flight):
    """On the hummingbird world: ω_n within 2 % of √(g/L)·(1 − θ_p²/16) — the small-angle
    pendulum frequency lowered by the amplitude dependence of a pendulum at the flight's peak
    swing θ_p (the resonance, where the estimate is made, is where the swing peaks); K within
    5 % of the small-angle model's −1 (ÿ_e = −ÿ_Q − (g/L) y_e); fit ≥ 90 %."""
    from quadload_drake.identification import identify

    world = World()
    estimate = identify(flight.flight_log(), f_max=world.chirp.f_max)
    theta_p = flight.peak_swing_rad
    expected_wn = math.sqrt(world.gravity / world.cable.length) * (1 - theta_p**2 / 16)
    assert estimate.wn == pytest.approx(expected_wn, rel=0.02)
    assert estimate.K == pytest.approx(-1.0, rel=0.05)
    assert estimate.fit_percent >= 90.0
    assert not estimate.warnings


def test_online_identifier_ends_on_the_batch_estimate(flight):
    """The recursive DFT running in the flight (Eq 14 at the mocap rate) ends where the batch
    estimate on the same logged samples does."""
    from quadload_drake.identification import identify

    batch = identify(flight.flight_log(), f_max=World().chirp.f_max)
    np.testing.assert_allclose(flight.online_estimate, [batch.K, batch.wn, batch.zeta], rtol=1e-9)

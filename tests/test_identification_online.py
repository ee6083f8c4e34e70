"""The online identifier (Eq 14 at the mocap rate) in a Drake diagram equals the batch estimate."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from quadload_drake.identification.estimator import identify
from quadload_drake.identification.loes import PAPER_LOES
from quadload_drake.identification.online import OnlineLoesIdentifier
from quadload_drake.identification.synthetic import synthetic_log


@pytest.fixture(scope="module")
def log():
    return synthetic_log(PAPER_LOES, noise=0.001, seed=11, f_max=0.7, chirp=20.0, settle=2.0)


def fly(log, extra=0, running_at=None, **options):
    """Replay ``log`` (plus ``extra`` repeated samples) into the identifier; return it and its
    context at the end, and its estimate at ``running_at`` s (None without).

    The replay is a zero-order hold read half a period after each sample time, so sample i is the
    i-th value the identifier sees.
    """
    h = 1.0 / log.rate_hz
    t = np.append(log.t, log.t[-1] + h * np.arange(1, extra + 2))
    positions = np.hstack([log.positions, np.repeat(log.positions[:, -1:], extra + 1, axis=1)])
    builder = DiagramBuilder()
    replay = builder.AddNamedSystem(
        "mocap", TrajectorySource(PiecewisePolynomial.ZeroOrderHold(t, positions))
    )
    identifier = builder.AddNamedSystem(
        "online_id", OnlineLoesIdentifier(log.rate_hz, log.n, offset=h / 2, **options)
    )
    builder.Connect(replay.get_output_port(), identifier.GetInputPort("positions"))
    simulator = Simulator(builder.Build())
    context = identifier.GetMyContextFromRoot(simulator.get_context())
    running = None
    if running_at is not None:
        simulator.AdvanceTo(running_at)
        running = identifier.GetOutputPort("estimate").Eval(context).copy()
    simulator.AdvanceTo(t[-1])
    return identifier, context, running


@pytest.mark.parametrize(
    "numerator,method", [("k", "transient"), ("zero", "transient"), ("k", "paper")]
)
def test_online_estimate_equals_batch_at_the_end(log, numerator, method):
    identifier, context, _ = fly(log, numerator=numerator, method=method)
    batch = identify(log, numerator=numerator, method=method)
    np.testing.assert_allclose(
        identifier.GetOutputPort("estimate").Eval(context),
        [batch.K, batch.wn, batch.zeta],
        rtol=1e-9,
    )


def test_online_dft_holds_the_batch_samples_and_ignores_later_ones(log):
    identifier, context, _ = fly(log, extra=30)
    assert identifier.GetOutputPort("samples").Eval(context)[0] == identifier.N == identify(log).N


def test_running_estimate_is_usable_before_the_end(log):
    # Partial spectra, the transient term at the current end; the flight started at rest.
    _, _, (K, wn, zeta) = fly(log, running_at=0.8 * log.t[-1])
    assert abs(K / PAPER_LOES.K - 1) < 0.03 and abs(wn / PAPER_LOES.wn - 1) < 0.01
    assert abs(zeta / PAPER_LOES.zeta - 1) < 0.10

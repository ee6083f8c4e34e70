"""The LOES of Eq 8–9: its state space, and the one rule for reading one from text."""

import pytest

from quadload_drake.common.errors import InputError
from quadload_drake.identification.loes import PAPER_LOES, Loes


def test_text_reads_as_the_loes_it_names():
    assert Loes.parse("-1.3477,4.1268,0.0634") == PAPER_LOES


@pytest.mark.parametrize("text", ["-1,3", "-1,3,x", "-1,3,0.1,2"])
def test_text_that_is_not_three_numbers_is_bad_input(text):
    with pytest.raises(InputError, match="three numbers"):
        Loes.parse(text)


@pytest.mark.parametrize(
    "text", ["0,3,0.1", "-1,0,0.1", "-1,-3,0.1", "-1,3,-0.1", "-1,nan,0.1", "inf,3,0.1"]
)
def test_a_loes_that_is_no_pendulum_is_bad_input(text):
    with pytest.raises(InputError, match="K != 0, wn > 0 and zeta >= 0"):
        Loes.parse(text)


def test_the_state_space_is_eq_9():
    A, B = PAPER_LOES.A, PAPER_LOES.B
    assert A[3, 2] == -(PAPER_LOES.wn**2) and A[3, 3] == -2 * PAPER_LOES.zeta * PAPER_LOES.wn
    assert B[1, 0] == 1.0 and B[3, 0] == PAPER_LOES.K

"""The low order equivalent system (LOES) of paper Eq 8–9, shared by identification and planning.

    y_e(s) / ÿ_Q(s) = (b1·s + K) / (s² + 2ζω_n s + ω_n²)          (Eq 8; b1 = 0 is the paper's form)

with the state x = (y_Q, ẏ_Q, y_e, ẏ_e) and the input u = ÿ_Q of Eq 9. "LOES state" means this
vector wherever it is read: a plan's at time τ (``plan.loes_state(τ)``), the pendulum's in these
coordinates (``planning.pendulum.to_loes_state``), the flight's as estimated
(``systems.motion_capture.estimated_loes_state``). A numerator zero b1 (the
fourth column of the paper's restated X̃) is carried for identification; with b1 ≠ 0 the fourth
state is ẏ_e − b1·u, so that the state-space form stays proper.
"""

import dataclasses
import math

import numpy as np
from pydrake.systems.primitives import LinearSystem

from quadload_drake.common.errors import InputError
from quadload_drake.world import GRAVITY

__all__ = ["Loes", "PAPER_LOES", "positive_gain"]


@dataclasses.dataclass(frozen=True)
class Loes:
    """Identified LOES parameters: gain K (numerator constant, 1), ω_n (rad/s), ζ (-), zero b1
    (s)."""

    K: float
    wn: float
    zeta: float
    b1: float = 0.0

    @classmethod
    def parse(cls, text, where="--loes"):
        """The LOES of "K,wn,zeta" (three numbers, as on the command line), validated; bad text
        is an :class:`InputError` naming ``where``."""
        try:
            K, wn, zeta = (float(v) for v in str(text).split(","))
        except ValueError:
            raise InputError(f"{where} wants K,wn,zeta (three numbers), got {text!r}") from None
        return cls(K, wn, zeta).validated(where)

    def validated(self, where="LOES"):
        """This LOES if it is one of a suspended load (finite K < 0, ω_n > 0, ζ ≥ 0, b1), else
        an :class:`InputError` naming ``where``."""
        values = (self.K, self.wn, self.zeta, self.b1)
        if not (all(map(math.isfinite, values)) and self.K != 0 and self.wn > 0 and self.zeta >= 0):
            raise InputError(
                f"{where}: need finite K != 0, wn > 0 and zeta >= 0, got "
                f"K = {self.K:g}, wn = {self.wn:g}, zeta = {self.zeta:g}, b1 = {self.b1:g}"
            )
        if self.K > 0:
            raise InputError(f"{where}: {positive_gain(self.K, self.wn)}")
        return self

    @property
    def A(self) -> np.ndarray:
        """State matrix of Eq 9."""
        return np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [0.0, 0.0, -(self.wn**2), -2.0 * self.zeta * self.wn],
            ]
        )

    @property
    def B(self) -> np.ndarray:
        """Input matrix of Eq 9 (column); with a zero b1 it enters both load rows."""
        return np.array([[0.0], [1.0], [self.b1], [self.K - 2.0 * self.zeta * self.wn * self.b1]])

    def linear_system(self) -> LinearSystem:
        """Eq 9 as a Drake ``LinearSystem`` whose output is the whole state."""
        system = LinearSystem(self.A, self.B, np.eye(4), np.zeros((4, 1)))
        system.set_name("loes")
        return system

    @property
    def pendulum_length(self) -> float:
        """Equivalent cable length g/ω_n² (paper Eq 7 linearised) in m."""
        return GRAVITY / self.wn**2


def positive_gain(K, wn):
    """Why K > 0 is no suspended load (paper Eq 8): the load lags the quad's acceleration, so
    K < 0 (about −1) in the sign convention of ``systems/plant.py``, ω_n near √(g/L)."""
    return (
        f"K = {K:+.3g} > 0 (with ω_n = {wn:.3g} rad/s, a pendulum of "
        f"{GRAVITY / wn**2:.3g} m) is no load hanging under the quad, which has K < 0: the "
        "quad and the load are likely swapped (the log's y_Q/y_P columns, "
        "--quad-body/--load-body, --quad-topic/--load-topic)"
    )


PAPER_LOES = Loes(K=-1.3477, wn=4.1268, zeta=0.0634)  # paper Eq 24

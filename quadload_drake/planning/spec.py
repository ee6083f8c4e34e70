"""The swing-up problem of paper §III–IV-B: boundary states, bounds and final time (Eq 25–29).

A spec is a ``SwingSpec`` dataclass; ``SwingSpec()`` is the paper's (0 m, 5 s) case and
``paper_cases()`` gives all nine (y_0, t_F) cases of Fig 7. A spec file is YAML with an optional
``loes:`` section (K, wn, zeta, b1 of Eq 8) and an optional ``swing:`` section overriding any
field of ``SwingSpec``; unknown keys are an :class:`InputError` naming them.

Design notes: docs/planning.md#the-swing-the-plan-may-ask-for.
"""

import dataclasses
import math
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from quadload_drake.common.config import check_keys, read_yaml
from quadload_drake.common.errors import InputError, read_problem
from quadload_drake.identification.loes import PAPER_LOES, Loes
from quadload_drake.world import TF_MAX_S

__all__ = ["SwingSpec", "PAPER_Y0", "PAPER_TF", "paper_cases", "load_spec"]

PAPER_Y0 = (1.0, 0.0, -1.0)  # m: the three start points of Eq 25 (Fig 7: red, green, blue)
PAPER_TF = (3.0, 5.0, 7.0)  # s: the three final times of Eq 29 (Fig 7: dotted, dashed, solid)


def _vec(*values):
    return dataclasses.field(default_factory=lambda: list(values))


@dataclasses.dataclass
class SwingSpec:
    """Eq 25–29 for the state x = (y_Q, ẏ_Q, y_e, ẏ_e) and input u = ÿ_Q; defaults are the paper's.

    Bounds hold over the whole of [0, t_F] (Eq 27–28). ``tf_min == tf_max`` fixes t_F (Eq 29);
    otherwise t_F is free in the range and ``time_cost`` (m²/s⁴ per s) prices it, J = ∫u² + w·t_F
    (the paper's J_B = 0 of Eq 22; with w = 0 and a hover start J never rises with t_F, so the
    search ends at tf_max). ``cable_length`` is the pendulum's L for Eq 7 and the load path
    (None: L_eff = g/ω_n² of the LOES).
    """

    x0: list[float] = _vec(0.0, 0.0, 0.0, 0.0)  # Eq 25: hover at y_0
    xf: list[float] = _vec(1.2, 2.0, 0.6, 0.0)  # Eq 26
    x_min: list[float] = _vec(-2.0, -4.0, -0.7, -4.0)  # Eq 27
    x_max: list[float] = _vec(2.0, 4.0, 0.7, 4.0)  # Eq 27
    u_min: float = -6.0  # Eq 28, m/s²
    u_max: float = 6.0  # Eq 28, m/s²
    tf_min: float = 5.0  # Eq 29, s (the flown case, §IV-C)
    tf_max: float = 5.0  # Eq 29, s
    time_cost: float = 0.0
    load_min: float | None = None  # m: bounds on the load's y_P = y_Q + y_e over [0, t_F]
    load_max: float | None = None  # (not in the paper: a stop beyond a wall keeps its load off it)
    cable_length: float | None = 1.0  # m: L of Eq 7, not given by the paper; its x_F and
    # |y_e| <= 0.7 m need L > 0.7 m, beyond L_eff = g/ω_n² = 0.58 m of Eq 24 (the world's 1 m)

    @property
    def y0(self) -> float:
        return self.x0[0]

    @property
    def load_range(self) -> tuple[float, float]:
        """(lowest, highest) y_P allowed, ±inf where unbounded."""
        return (
            -math.inf if self.load_min is None else self.load_min,
            math.inf if self.load_max is None else self.load_max,
        )

    @property
    def free_tf(self) -> bool:
        return self.tf_max > self.tf_min

    def with_y0(self, y0: float) -> "SwingSpec":
        """The same problem from hover at y_Q = y0 (Eq 25)."""
        return dataclasses.replace(self, x0=[float(y0), 0.0, 0.0, 0.0])

    def with_tf(self, tf_min: float, tf_max: float | None = None) -> "SwingSpec":
        """The same problem with t_F fixed (one value) or free in [tf_min, tf_max] (Eq 29)."""
        return dataclasses.replace(
            self, tf_min=float(tf_min), tf_max=float(tf_min if tf_max is None else tf_max)
        )

    def validate(self) -> "SwingSpec":
        """Reject malformed specs (wrong sizes, empty ranges) with an error naming the field.

        Feasibility (e.g. x_F outside the bounds) is left to the solver, which reports it.
        """
        for name in ("x0", "xf", "x_min", "x_max"):
            v = getattr(self, name)
            if len(v) != 4 or not all(math.isfinite(a) for a in v):
                raise InputError(
                    f"spec '{name}' must be 4 finite numbers (y_Q, ẏ_Q, y_e, ẏ_e), got {v}"
                )
        for i, (lo, hi) in enumerate(zip(self.x_min, self.x_max)):
            if not lo < hi:
                raise InputError(f"spec 'x_min[{i}]' = {lo} must be below 'x_max[{i}]' = {hi}")
        if not self.u_min < self.u_max:
            raise InputError(f"spec 'u_min' = {self.u_min} must be below 'u_max' = {self.u_max}")
        if not (0 < self.tf_min <= self.tf_max and math.isfinite(self.tf_max)):
            raise InputError(
                f"spec t_F range [{self.tf_min}, {self.tf_max}] s must satisfy 0 < tf_min <= tf_max"
            )
        if self.tf_max > TF_MAX_S:
            raise InputError(
                f"spec t_F = {self.tf_max:g} s is beyond the longest swing-up planned, "
                f"{TF_MAX_S:g} s"
            )
        if not (math.isfinite(self.time_cost) and self.time_cost >= 0):
            raise InputError(f"spec 'time_cost' must be non-negative, got {self.time_cost}")
        for name in ("load_min", "load_max"):
            if getattr(self, name) is not None and not math.isfinite(getattr(self, name)):
                raise InputError(
                    f"spec '{name}' must be a finite number or absent, got {getattr(self, name)}"
                )
        if None not in (self.load_min, self.load_max) and not self.load_min < self.load_max:
            raise InputError(
                f"spec 'load_min' = {self.load_min} must be below 'load_max' = {self.load_max}"
            )
        if self.cable_length is not None and not (
            math.isfinite(self.cable_length) and self.cable_length > 0
        ):
            raise InputError(
                f"spec 'cable_length' must be a finite positive length, got {self.cable_length}"
            )
        return self


def paper_cases(spec: SwingSpec = None):
    """The nine (y_0, t_F) cases of Fig 7 as ((y0, tf), SwingSpec), y_0 outer, t_F inner."""
    spec = SwingSpec() if spec is None else spec
    return [((y0, tf), spec.with_y0(y0).with_tf(tf)) for y0 in PAPER_Y0 for tf in PAPER_TF]


@dataclasses.dataclass
class _SpecFile:
    """The sections of a spec file (for its key check)."""

    loes: Loes = PAPER_LOES
    swing: SwingSpec = dataclasses.field(default_factory=SwingSpec)


def load_spec(path) -> tuple[Loes, SwingSpec]:
    """Read a spec file: (the LOES, default the paper's Eq 24; the swing spec, default paper)."""
    path = Path(path)
    try:
        text = path.read_text()
        data = read_yaml(text)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise InputError(f"cannot read spec file {path}: {read_problem(e)}") from None
    data = {} if data is None else data
    try:
        check_keys(data, _SpecFile, document="the document")
    except InputError as e:
        raise InputError(f"spec file {path}: {e}") from None
    try:
        loes = Loes(
            **{
                **dataclasses.asdict(PAPER_LOES),
                **{k: float(v) for k, v in data.get("loes", {}).items()},
            }
        )
        spec = SwingSpec()
        if "swing" in data:
            spec = yaml_load_typed(
                schema=SwingSpec,
                data=text,
                child_name="swing",
                defaults=spec,
                allow_schema_with_no_yaml=True,
            )
    except (RuntimeError, ValueError, TypeError) as e:
        raise InputError(f"spec file {path}: {str(e).splitlines()[0]}") from None
    return loes.validated(f"spec file {path}: 'loes'"), spec.validate()

"""The lab's beliefs checked against its own identification before take-off.

    cable  the identified pendulum's length L_id = g·(1 + |K|)/(2ω_n²) (the Eq 7 pendulum matched
           to the LOES, corrected for the chirp's finite swing), standard error
           σ_L = 2·L_id·σ(ω_n)/ω_n, against the lab's cable;
    mass   the lifted mass m_id = m_lab·(1 + k_p,z·sag/g) from the hover's sag below hover.z (the
           outer PD of Eq 19–20 has no integral action), against the weighed quad and load.

A disagreement beyond CABLE_TOLERANCE (plus three standard errors) or MASS_TOLERANCE refuses the
flight (``verdict.preflight``), naming both numbers; a sag no plausible mass explains
(MASS_IMPLAUSIBLE) is named an altitude or frame mismatch. A LOES given as numbers has no
standard error and no hover: its cable is checked with the tolerance alone, its mass not at all.

Design notes: docs/mission-file.md#the-belief-checks.
"""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import json_number
from quadload_drake.identification.loes import Loes

__all__ = [
    "Evidence",
    "evidence_of",
    "read_loes",
    "identified_length",
    "belief_checks",
    "CABLE_TOLERANCE",
    "MASS_TOLERANCE",
    "MASS_IMPLAUSIBLE",
    "HOVER_SETTLE_S",
]

CABLE_TOLERANCE = 0.04  # of the identified length: the sweep's lab (±1 cm of 0.95–1.05 m) and
# the correction's own error (under 0.6 % on 0.5–1.2 m cables) are inside
MASS_TOLERANCE = 0.04  # of the weighed quad and load: the sweep's ±3 g each (±1 %) is inside
MASS_IMPLAUSIBLE = 0.3  # of the weighed quad and load: a sag implying more is not the mass
# (twice the load forgotten on the default vehicle, 0.07 of 0.57 kg)
HOVER_SETTLE_S = 1.0  # s: the start of a log left out of its hover level (the sag's transient)


@dataclasses.dataclass(frozen=True)
class Evidence:
    """What the identification says beyond its LOES: ω_n's standard error (rad/s), and the log's
    hover, its median z_Q from HOVER_SETTLE_S to the chirp's end (m) and the hover.z of the world
    ``identify`` was given (m; the check compares with the planned world's). NaN: not known (a
    LOES given as numbers)."""

    wn_std: float = math.nan
    hover_z_m: float = math.nan
    hover_reference_z_m: float = math.nan

    def summary(self) -> dict:
        """The fields by name (NaN where not known; JSON writers make it null)."""
        return dataclasses.asdict(self)


def evidence_of(estimate, log, world) -> Evidence:
    """The evidence of an identification ``estimate`` of ``log``, flown with ``world``'s chirp:
    the log's hover from HOVER_SETTLE_S to the chirp's end (module docstring)."""
    t = log.t - log.t[0]
    hover = log.z_Q[(t >= HOVER_SETTLE_S) & (t < world.chirp.start + world.chirp.duration)]
    return Evidence(
        estimate.wn_std, float(np.median(hover)) if hover.size else math.nan, world.hover.z
    )


def _number(data, key, where):
    return json_number(data.get(key), f"{where}: '{key}'")


def read_loes(text, where="--loes"):
    """(LOES, evidence) of ``text``: "K,wn,zeta", or the path of the JSON file ``identify
    --json`` wrote (its K, wn, zeta, b1, wn_std and hover). Bad input is an :class:`InputError`
    naming ``where``."""
    path = Path(str(text))
    if "," in str(text) and not path.is_file():
        return Loes.parse(text, where), Evidence()
    if not path.is_file():
        raise InputError(
            f"{where} wants K,wn,zeta or the JSON file identify --json wrote; "
            f"{text!r} is neither (no such file)"
        )
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"{where} {path}: cannot read it as JSON ({e})") from None
    if not isinstance(data, dict) or not all(key in data for key in ("K", "wn", "zeta")):
        raise InputError(
            f"{where} {path}: not an identification (identify --json writes K, wn and zeta)"
        )
    where = f"{where} {path}"
    values = [_number(data, key, where) for key in ("K", "wn", "zeta")]
    loes = Loes(*values, b1=0.0 if data.get("b1") is None else _number(data, "b1", where))
    evidence = Evidence(
        *(_number(data, key, where) for key in ("wn_std", "hover_z_m", "hover_reference_z_m"))
    )
    return loes.validated(where), evidence


def identified_length(loes, gravity):
    """The cable length (m) of the identified pendulum, g·(1 + |K|)/(2ω_n²) (module docstring)."""
    return gravity * (1.0 + abs(loes.K)) / (2.0 * loes.wn**2)


def belief_checks(lab, loes, evidence=None) -> dict:
    """The lab's beliefs against the identification: {check: (value, limit, ok, reason)}, the
    value the disagreement and the limit its tolerance (m for ``cable``, kg for ``mass``); a
    check the evidence cannot make is left out."""
    evidence = evidence or Evidence()
    g = lab.gravity
    checks = {}
    length = identified_length(loes, g)
    sigma = 2.0 * length * evidence.wn_std / loes.wn
    sigma = 0.0 if math.isnan(sigma) else sigma
    off, tolerance = abs(lab.cable.length - length), CABLE_TOLERANCE * length + 3.0 * sigma
    spread = f" ± {sigma * 100:.1f} cm" if sigma else " (its uncertainty unknown)"
    checks["cable"] = (
        off,
        tolerance,
        off <= tolerance,
        (
            f"the lab's cable is {lab.cable.length:.3f} m but the identified pendulum is "
            f"{length:.3f} m{spread} (g(1 + |K|)/(2 wn^2), wn = {loes.wn:.3f} rad/s, K = "
            f"{loes.K:.3f}): {off * 100:.1f} cm apart, beyond the {tolerance * 100:.1f} cm "
            "tolerance; re-measure the cable (quad centre to load centre), or identify again"
        ),
    )
    reference = lab.hover.z
    sag = reference - evidence.hover_z_m
    if not math.isnan(sag):
        weighed = lab.total_mass
        lifted = weighed * (1.0 + lab.gains.kp_z * sag / g)
        off, tolerance = abs(lifted - weighed), MASS_TOLERANCE * weighed
        where = "below" if sag >= 0 else "above"
        hovered = (
            f"the identification flight hovered {abs(sag) * 100:.1f} cm {where} the "
            f"planned world's {reference:g} m hover.z"
        )
        told = evidence.hover_reference_z_m
        if not (math.isnan(told) or told == reference):
            hovered += f" (identify was given a world whose hover.z is {told:g} m)"
        if lifted < lab.quadrotor.mass - tolerance or off > MASS_IMPLAUSIBLE * weighed:
            checks["mass"] = (
                off,
                tolerance,
                False,
                (
                    f"{hovered}, which no plausible mass explains (it would lift {lifted:.3f} kg, "
                    f"the lab weighed {weighed:.3f} kg): an altitude or frame mismatch; check the "
                    "hover.z of the world the log flew and the one planned on, and the capture "
                    "frame's origin (z up from the ground)"
                ),
            )
            return checks
        checks["mass"] = (
            off,
            tolerance,
            off <= tolerance,
            (
                f"{hovered}, so the vehicle lifts {lifted:.3f} kg "
                f"(the outer PD has no integral action: sag = g(m/m_lab - 1)/kp_z), but the lab's "
                f"weighed quad and load are {weighed:.3f} kg: {off * 1e3:.0f} g apart, beyond the "
                f"{tolerance * 1e3:.0f} g tolerance; re-weigh the load and the quad"
            ),
        )
    return checks

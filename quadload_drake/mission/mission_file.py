"""The mission file (``mission.json``): the mission a lab takes out of the tool, as judged.

``plan --mission DIR`` writes it (with the plan's setpoints and figure:
:mod:`quadload_drake.report.mission_folder`); ``fly --mission FILE`` and the desktop controller
read it. It holds the lab's world and every choice the mission made on it (the LOES, the swing
spec of Eq 25–29, the altitude, the dive, the tracker, the plan's knots, the verdict) and its
``digest``, the SHA-256 of the canonical JSON of all else but ``timing``. Derived numbers (gains,
the re-solve's matrices, the stop plan) are rebuilt at flight time, deterministically. Another
schema or a digest that does not match is an :class:`InputError`.

The schema: docs/mission-file.md.
"""

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np

from quadload_drake import __version__
from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import json_number, jsonable
from quadload_drake.flights import trackers
from quadload_drake.identification.loes import Loes
from quadload_drake.mission.beliefs import Evidence, belief_checks
from quadload_drake.mission.planning_step import MissionPlan
from quadload_drake.mission.rehearsal import Rehearsal
from quadload_drake.mission.verdict import Verdict, fit_check
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.planning.swing_plan import SwingPlan, knot_trajectories
from quadload_drake.planning.terminal import Passage, plan_stop, stop_accel
from quadload_drake.world import scenario_from_yaml, world_to_yaml

__all__ = [
    "MISSION_NAME",
    "SCHEMA",
    "MissionFile",
    "digest",
    "mission_data",
    "read_mission",
    "tracker_parameters",
]

SCHEMA = 1
MISSION_NAME = "mission.json"
# the plan's numbers kept as they are (the rest of a SwingPlan is its trajectories and knots)
PLAN_FIELDS = (
    "model",
    "tf",
    "knots",
    "solver",
    "status",
    "program_type",
    "cost",
    "objective",
    "pendulum_length",
    "cuts",
    "method",
    "iterations",
    "converged",
    "max_bound_violation",
)
TIMING_FIELDS = ("solve_time_s", "build_time_s")  # the plan's wall times: not digested
UNDIGESTED = ("digest", "timing")


def digest(data) -> str:
    """The SHA-256 (hex) of ``data``'s canonical JSON (sorted keys, compact separators), its
    ``digest`` and ``timing`` fields left out."""
    body = {key: value for key, value in data.items() if key not in UNDIGESTED}
    text = json.dumps(jsonable(body), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def tracker_parameters(lab, tracker):
    """What configures ``tracker`` on the lab's world beyond its plan and LOES: the outer PD's
    gains (Eq 18–19) and the mode switcher's abort thresholds, the LQR weights of ``tvlqr`` and
    ``replan``, the re-solve's commit time, failures and bound margins (``trackers.py``)."""
    m = lab.mission
    parameters = {
        "gains": dataclasses.asdict(lab.gains),
        "abort": {
            "tracking_m": m.abort_tracking_m,
            "terminal_m": m.abort_terminal_m,
            "commit_s": m.abort_commit_s,
            "stop_m": m.abort_stop_m,
        },
    }
    tracker = trackers.tracker_named(tracker)
    if tracker.lqr:
        parameters["lqr"] = {
            "Q": np.diag(trackers.LQR_Q).tolist(),
            "Qf": np.diag(trackers.LQR_QF).tolist(),
            "R": trackers.LQR_R.ravel().tolist(),
        }
    if tracker.replans:
        parameters["replan"] = {
            "commit_s": trackers.REPLAN_COMMIT_S,
            "failures": trackers.REPLAN_FAILURES,
            "bound_margin": trackers.BOUND_MARGIN.tolist(),
        }
    return jsonable(parameters)


def _plan_data(plan):
    times, states, derivatives, inputs = plan.knot_points
    data = {name: getattr(plan, name) for name in PLAN_FIELDS}
    data.update(
        spec=dataclasses.asdict(plan.spec),
        tf_sweep=[list(p) for p in plan.tf_sweep],
        terminal_error=None if plan.terminal_error is None else list(plan.terminal_error),
        knot_times=list(times),
        knot_states=np.asarray(states).tolist(),
        knot_derivatives=np.asarray(derivatives).tolist(),
        knot_inputs=list(inputs),
    )
    return data


def _binding(lab, mission_plan, beliefs):
    """The check that refused the mission (the verdict's first failed one; before planning a
    belief or the fit): its name, value and limit (None where it has none)."""
    checks = (
        mission_plan.verdict.checks
        if mission_plan.verdict is not None
        else {
            **{name: check[:3] for name, check in beliefs.items()},
            "fit": tuple(fit_check(lab)[:3]),
        }
    )
    failed = [name for name, (_, _, ok) in checks.items() if not ok]
    if not failed:
        return {"check": "search", "value": None, "limit": None}
    value, limit, _ = checks[failed[0]]
    return {"check": failed[0], "value": value, "limit": limit}


def mission_data(lab, loes, mission_plan, *, tracker=None, evidence=None, source=None) -> dict:
    """The mission file's content (with its digest) for ``mission_plan`` planned on ``loes`` and
    the lab's world ``lab`` for ``tracker`` (default the lab's); ``evidence`` is what the
    identification said beyond the LOES (``beliefs.Evidence``), ``source`` where the LOES came
    from (text)."""
    tracker = tracker or lab.mission.tracker
    beliefs = belief_checks(lab, loes, evidence)
    identification = {
        **(evidence or Evidence()).summary(),
        "source": source,
        "checks": {
            name: {"value": value, "limit": limit, "ok": ok}
            for name, (value, limit, ok, _) in beliefs.items()
        },
    }
    plan, verdict = mission_plan.plan, mission_plan.verdict
    passage = None if verdict is None else verdict.passage
    m = lab.mission
    data = {
        "schema": SCHEMA,
        "package_version": __version__,
        "world": world_to_yaml(lab),
        "loes": dataclasses.asdict(loes),
        "identification": identification,
        "terminal": mission_plan.terminal,
        "spec": None if mission_plan.spec is None else dataclasses.asdict(mission_plan.spec),
        "x_F": None if mission_plan.spec is None else list(mission_plan.spec.xf),
        "t_F": None if plan is None else plan.tf,
        "z_cruise": mission_plan.z_cruise,
        "dive_m": mission_plan.dive_m,
        "slack": {"planned": mission_plan.slack, "phase_s": m.slack_phase_s},
        "tracker": {"name": tracker, "parameters": tracker_parameters(lab, tracker)},
        "stop": {
            "target_y": lab.window.wall_y + m.hover_beyond_m,
            "room_m": m.stop_room_m,
            "accel_m_s2": stop_accel(lab),
            "entry": None if passage is None or passage.entry is None else list(passage.entry),
        },
        "plan": None if plan is None else _plan_data(plan),
        "search_clearance_m": mission_plan.predicted_clearance_m,
        "predicted_body": None if passage is None else passage.body,
        "verdict": None if verdict is None else verdict.summary(),
        "refused": mission_plan.refused,
        "refusal": mission_plan.refusal,
        "binding": _binding(lab, mission_plan, beliefs) if mission_plan.refused else None,
    }
    data = jsonable(data)
    data["digest"] = digest(data)
    data["timing"] = jsonable(
        {"plan": None if plan is None else {name: getattr(plan, name) for name in TIMING_FIELDS}}
    )
    return data


@dataclasses.dataclass(frozen=True)
class MissionFile:
    """A mission file read back: the lab's world ``lab``, the ``loes``, the ``mission_plan`` (a
    :class:`~quadload_drake.mission.MissionPlan` whose plan is rebuilt from its knots and whose
    numbers are the recorded ones), the ``tracker`` it was judged with, ``refused`` and the
    ``refusal``, and the raw ``data`` (the stop's target, the slack phase and the evidence are
    recorded there; the flight rebuilds them from the lab's world)."""

    path: Path
    lab: object
    loes: Loes
    mission_plan: object
    tracker: str
    data: dict = dataclasses.field(repr=False)

    @property
    def plan(self):
        return self.mission_plan.plan

    @property
    def refused(self) -> bool:
        return self.mission_plan.refused

    @property
    def refusal(self):
        return self.mission_plan.refusal


def _plan(data, timing, loes, where):
    """The SwingPlan of the recorded plan: its trajectories rebuilt from its knots."""
    knots = (data["knot_times"], data["knot_states"], data["knot_derivatives"], data["knot_inputs"])
    state, u = knot_trajectories(*knots)
    fields = {name: data[name] for name in PLAN_FIELDS}
    fields.update(
        {
            name: json_number((timing or {}).get(name), f"{where} timing '{name}'")
            for name in TIMING_FIELDS
        }
    )
    times, states, derivatives, inputs = (np.asarray(v, float) for v in knots)
    return SwingPlan(
        loes=loes,
        spec=SwingSpec(**data["spec"]),
        state_trajectory=state,
        input_trajectory=u,
        tf_sweep=[tuple(p) for p in data["tf_sweep"]],
        terminal_error=(
            None if data["terminal_error"] is None else np.array(data["terminal_error"], float)
        ),
        knot_points=(times, states, derivatives, inputs),
        **fields,
    )


def _verdict(data, lab, loes, where):
    """The recorded verdict: its checks' numbers, its rehearsal, and the search's prediction
    (the stop from the recorded entry planned again: a derived number)."""
    summary = data["verdict"]
    if summary is None:
        return None
    checks = {
        name: (
            json_number(c["value"], f"{where} check '{name}'"),
            json_number(c["limit"], f"{where} check '{name}'"),
            c["ok"],
        )
        for name, c in summary["checks"].items()
    }
    rehearsal = summary["rehearsal"]
    if rehearsal is not None:  # (an edge no body came near: inf, null in JSON)
        by_edge = {k: math.inf if v is None else v for k, v in rehearsal["by_edge_m"].items()}
        rehearsal = Rehearsal(**{**rehearsal, "by_edge_m": by_edge})
    entry = data["stop"]["entry"]
    entry = None if entry is None else tuple(entry)
    passage = Passage(
        json_number(summary["predicted_clearance_m"], f"{where} verdict"),
        data["predicted_body"],
        entry,
        plan_stop(lab, loes, entry),
    )
    return Verdict(summary["go"], summary["reason"], checks, passage, rehearsal)


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(
            f"cannot read mission file {path}: {getattr(e, 'strerror', None) or e}"
        ) from None
    except json.JSONDecodeError as e:
        raise InputError(
            f"mission file {path}: not JSON (line {e.lineno}, column {e.colno}: {e.msg})"
        ) from None


def read_mission(path) -> MissionFile:
    """Read a mission file, checked: its schema, its digest, its world and its tracker's
    parameters against this package's (a mission planned with other parameters would not fly
    as it was judged). Errors are :class:`InputError` naming the file."""
    path = Path(path)
    data = _read_json(path)
    if (
        not isinstance(data, dict)
        or type(data.get("schema")) is not int
        or data["schema"] != SCHEMA
    ):
        schema = data.get("schema") if isinstance(data, dict) else None
        raise InputError(
            f"mission file {path}: schema {schema!r}, this package reads schema {SCHEMA}"
        )
    if data.get("digest") != digest(data):
        raise InputError(
            f"mission file {path}: its digest does not match its content (edited "
            "or damaged); plan the mission again"
        )
    where = f"mission file {path}:"
    try:
        lab = scenario_from_yaml(data["world"], f"embedded in mission file {path}").truth
        loes = Loes(**data["loes"]).validated(f"mission file {path}: 'loes'")
        tracker = data["tracker"]["name"]
        if data["tracker"]["parameters"] != tracker_parameters(lab, tracker):
            raise InputError(
                f"mission file {path}: the tracker '{tracker}' was judged with "
                "parameters this package does not fly (another version); plan "
                "the mission again"
            )
        plan = (
            None
            if data["plan"] is None
            else _plan(data["plan"], (data.get("timing") or {}).get("plan"), loes, where)
        )
        spec = None if data["spec"] is None else SwingSpec(**data["spec"])
        z_cruise = json_number(data["z_cruise"], f"{where} 'z_cruise'")
        mission_plan = MissionPlan(
            spec,
            plan,
            z_cruise,
            data["terminal"],
            json_number(data["search_clearance_m"], f"{where} 'search_clearance_m'"),
            math.nan,
            _verdict(data, lab, loes, where),
            data["refusal"],
            dive=data["dive_m"],
        )
        return MissionFile(path, lab, loes, mission_plan, tracker, data)
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"mission file {path}: malformed ({type(e).__name__}: {e})") from None

"""The simulated world and what the lab believes of it: typed configurations, strict YAML loading.

Every number of the default world (``World()``, named ``hummingbird``) is documented where it is
defined, with its source or reasoning. A world file is YAML that overrides any part of it; an
unknown key, a wrong type or an unphysical value is an :class:`InputError` naming the field.
Units are SI (m, kg, s, N, rad); the sign convention is ``systems/plant.py``'s. Worlds are
frozen: a changed world is a new one (``replace_field``, ``dataclasses.replace``).

A world file describes the **truth**, what is simulated; its optional ``lab:`` mapping (the same
keys, any subset) holds what the lab **believes** where that differs. A :class:`Scenario` carries
the two: the plant, the sensors and the link read ``truth``; the desktop side (planner,
trackers, estimator, verdict) reads ``lab`` only.

Design notes: docs/world.md.
"""

import dataclasses
import functools
import math
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from quadload_drake.common.config import check_keys, read_yaml
from quadload_drake.common.errors import InputError, read_problem

__all__ = [
    "Quadrotor",
    "Load",
    "Cable",
    "AttitudeLoop",
    "MotionCapture",
    "CommandLink",
    "Hover",
    "Chirp",
    "PositionGains",
    "Gust",
    "Window",
    "Mission",
    "Simulation",
    "World",
    "Scenario",
    "as_scenario",
    "load_scenario",
    "scenario_from_yaml",
    "load_world",
    "world_to_yaml",
    "scenario_to_yaml",
    "lab_differences",
    "get_field",
    "replace_field",
    "whole_multiple",
    "GRAVITY",
    "TF_MAX_S",
    "TRACKERS",
    "PLANNING_MODELS",
    "TERMINALS",
    "INTEGRATORS",
]

GRAVITY = 9.81  # m/s², standard gravity rounded as in the paper's Eq 20 use.
TF_MAX_S = 30.0  # s: the longest swing-up planned (the paper's are 3–7 s; ~15 pendulum periods)
# The choices of a world's named options (``Mission``, ``Simulation``), where each is read:
TRACKERS = ("paper", "feedforward", "tvlqr", "replan")  # stage II (trackers.Tracker)
PLANNING_MODELS = ("loes", "pendulum")  # Eq 9 or Eq 7 (planning/collocation.py)
TERMINALS = ("paper", "window")  # x_F: Eq 26, or from the gap (planning/terminal.py)
INTEGRATORS = ("runge_kutta2", "runge_kutta3", "runge_kutta5", "radau3", "implicit_euler")


@dataclasses.dataclass(frozen=True)
class Quadrotor:
    """AscTec Hummingbird class vehicle, planar (roll) model."""

    mass: float = 0.5  # kg: Hummingbird take-off mass with a small battery (the project's vehicle).
    roll_inertia: float = (
        2.6e-3  # kg·m²: Hummingbird I_xx order (published identifications 2.5–3.6e-3).
    )
    arm_length: float = 0.17  # m: rotor axis to centre (Hummingbird frame, 0.34 m between rotors).
    body_height: float = 0.10  # m: frame + battery + props, for the collision box.
    rotor_thrust_max: float = (
        3.5  # N per rotor: 4 rotors give 14 N, thrust/weight ≈ 2.5 with the load.
    )
    tilt_max: float = 0.70  # rad (40°): the onboard loop's roll command limit.
    linear_drag: float = 0.05  # N/(m/s): small translational drag of the frame and rotors.


@dataclasses.dataclass(frozen=True)
class Load:
    """Point-mass payload (paper assumption 2) with quadratic air drag."""

    mass: float = 0.07  # kg: ≪ the quad (paper assumption 3); the loads flown, 0.05–0.09 kg.
    radius: float = 0.03  # m: collision sphere of the payload core.
    drag_coefficient: float = 0.47  # -: a sphere at Re ~ 1e4 (the load is the collision sphere).
    drag_area: float = 2.83e-3  # m²: its silhouette, π·(0.03 m)².
    air_density: float = 1.2  # kg/m³: indoor air at ~20 °C.


@dataclasses.dataclass(frozen=True)
class Cable:
    """Inextensible massless cable attached at the quad's centre (paper assumption 2)."""

    length: float = 1.0  # m: consistent with the paper's y_e(t_F) = 0.6 m and a system
    # taller than the 1.0 m gap (its ω_n = 4.13 rad/s would mean 0.58 m).
    restitution: float = 0.0  # -: radial bounce when the cable jerks taut (0 = inelastic).


@dataclasses.dataclass(frozen=True)
class AttitudeLoop:
    """The Hummingbird's onboard roll loop (PD at its own rate) and rotor lag."""

    rate_hz: float = 200.0  # Hz: onboard attitude controller rate (the Hummingbird's runs at
    # 1 kHz; at 20 rad/s bandwidth 200 Hz gives the same closed loop,
    # ω·h = 0.1, and a five times cheaper simulation).
    natural_frequency: float = 20.0  # rad/s: closed-loop roll bandwidth of the onboard loop.
    damping_ratio: float = 0.8  # -: onboard loop damping.
    motor_time_constant: float = 0.02  # s: rotor spin-up lag of small brushless motors.


@dataclasses.dataclass(frozen=True)
class MotionCapture:
    """Vicon-like position measurement of quad and load (paper §IV: 100 Hz)."""

    rate_hz: float = 100.0  # Hz: the paper's VICON rate.
    noise_std: float = 0.001  # m: per-axis Gaussian marker noise.
    latency_s: float = 0.01  # s: capture-to-controller latency (one frame).
    seed: int = 1  # the noise generator's seed (explicit, so flights repeat).


@dataclasses.dataclass(frozen=True)
class CommandLink:
    """Desktop-to-vehicle radio (paper §IV: Zigbee, a command every 0.02 s)."""

    rate_hz: float = 50.0  # Hz: the paper's 0.02 s command period.
    delay_s: float = 0.02  # s: transport delay of the link (paper §IV-C mentions it).


@dataclasses.dataclass(frozen=True)
class Hover:
    """Where the vehicle hovers before a manoeuvre."""

    y: float = 0.0  # m: start point y_0 (paper Eq 25 uses −1, 0, 1 m).
    z: float = 1.5  # m: cruise altitude; the load hangs 0.5 m above the ground.


@dataclasses.dataclass(frozen=True)
class Chirp:
    """The identification excitation, paper Eq 23."""

    amplitude: float = -0.04  # m: deviation from the paper's A = −0.2 m, which at the pendulum
    # resonance swings the load to 67° here (docs/world.md). −0.04 m
    # keeps the peak near 20°, where the LOES gain stays within ~3 %
    # of its small-angle value (K ∝ 1 − θ²/4).
    f_max: float = 0.7  # Hz: the paper's f_max.
    duration: float = 20.0  # s: the paper's t_max.
    start: float = 2.0  # s: hover before the chirp.
    settle: float = 3.0  # s: hover after the chirp (the load is still swinging).


@dataclasses.dataclass(frozen=True)
class PositionGains:
    """Outer-loop PD gains of Eq 18–19 (per axis: K_p in 1/s², K_d in 1/s)."""

    kp_y: float = 9.0  # ω = 3 rad/s, ζ = 0.7: well inside the delayed inner loop.
    kd_y: float = 4.2
    kp_z: float = 16.0  # ω = 4 rad/s, ζ = 1.0: altitude held firmly (paper: ż_Q small).
    kd_z: float = 8.0


@dataclasses.dataclass(frozen=True)
class Gust:
    """A horizontal 1−cos wind gust acting on quad and load; zero peak means still air."""

    start: float = 0.0  # s
    duration: float = 1.0  # s
    peak_speed: float = 0.0  # m/s along +y


@dataclasses.dataclass(frozen=True)
class Window:
    """A wall at y = wall_y, its face of thickness ``thickness``, with a gap (paper Fig 6)."""

    wall_y: float = 2.0  # m: the paper's window position.
    thickness: float = 0.05  # m: wall thickness along y.
    gap_bottom: float = 0.9  # m: lower edge of the gap.
    gap_height: float = 1.0  # m: the paper's gap height.


@dataclasses.dataclass(frozen=True)
class Mission:
    """The window pass (paper §IV-B/C): schedule, tracker, terminal-state choice and safety."""

    start: float = 3.0  # s: stage I hover before the swing-up (the paper waited 25 s).
    tf: float = 5.0  # s: swing-up duration t_F (the paper's flown case, Eq 29).
    planning_model: str = (
        "pendulum"  # "loes" (paper Eq 9) or "pendulum" (Eq 7, exact at 35° swing).
    )
    terminal: str = "window"  # "paper": x_F = (1.2, 2.0, 0.6, 0); "window": chosen from the gap.
    tracker: str = "replan"  # "paper" (Eq 18–20), "feedforward" (+ cable pull), "tvlqr"
    # (+ swing feedback), "replan" (re-solved each tick). The
    # default, chosen by the sweeps:
    # docs/results/2026-12-15-robustness.md.
    abort_tracking_m: float = 0.3  # m: stage II aborts when |y_Q − y_r| exceeds this …
    abort_terminal_m: float = 0.12  # m: … or the predicted y_e(t_F) misses the plan by this …
    abort_commit_s: float = 1.0  # s: … checked up to this long before t_F (then committed).
    abort_stop_m: float = 0.7  # m: an abort hovers at least this far before the wall.
    pass_margin_m: float = 0.05  # m: stage III ends when quad and load are this far past the
    # wall's far face (their near edges); then the stop begins …
    hover_beyond_m: float = 0.8  # m: … to rest this far beyond the wall (its centre plane) …
    stop_room_m: float = 1.5  # m: … never more than this beyond its far face.
    settle_time_s: float = 5.0  # s: the load's swing must be under settle_swing_deg this long
    settle_swing_deg: float = 10.0  # deg: after the quad passed the wall (and stay so).
    settle: float = 6.0  # s: flown after t_F + 2 s (the pass, the stop, the settle).
    clearance_allowance_m: float = 0.03  # m: the rehearsal before take-off must clear by the pass
    # margin plus this: what the lab's own model cannot know (the
    # true delays, masses, drag and noise; ``rehearsal.py``).
    slack_phase_s: float = 0.0  # s: > 0 lets a stage III begin with a planned slack cable
    # this long, the paper's projectile phase
    # (``planning/slack.py``), where no taut dive clears
    # (``rehearsal.py``); 0: never (why:
    # docs/results/2026-12-16-slack-phase.md).
    balancing_shift_max_m: float = 1.0  # m: the rehearsal moves the cruise altitude by at most
    # this to balance the gap's edges (the flight there is flown
    # and judged, not extrapolated; a cable length: no cap on the
    # swept gaps: docs/results/2026-12-16-narrow-windows.md).


@dataclasses.dataclass(frozen=True)
class Simulation:
    """Integrator settings (Drake's SimulatorConfig)."""

    integrator: str = "runge_kutta2"  # fixed 5 ms explicit midpoint; witness functions still
    # isolate the cable events (its error against RK3:
    # docs/results/2026-12-20-docstrings.md).
    accuracy: float = 1e-4  # relative: error control (RK3) and witness isolation tolerance.
    max_step: float = 0.005  # s: the onboard loop period; steps never span two updates.


@dataclasses.dataclass(frozen=True)
class World:
    """Everything the simulator needs; ``World()`` is the ``hummingbird`` world."""

    gravity: float = GRAVITY
    quadrotor: Quadrotor = dataclasses.field(default_factory=Quadrotor)
    load: Load = dataclasses.field(default_factory=Load)
    cable: Cable = dataclasses.field(default_factory=Cable)
    attitude_loop: AttitudeLoop = dataclasses.field(default_factory=AttitudeLoop)
    motion_capture: MotionCapture = dataclasses.field(default_factory=MotionCapture)
    command_link: CommandLink = dataclasses.field(default_factory=CommandLink)
    hover: Hover = dataclasses.field(default_factory=Hover)
    chirp: Chirp = dataclasses.field(default_factory=Chirp)
    gains: PositionGains = dataclasses.field(default_factory=PositionGains)
    gust: Gust = dataclasses.field(default_factory=Gust)
    window: Window = dataclasses.field(default_factory=Window)
    mission: Mission = dataclasses.field(default_factory=Mission)
    simulation: Simulation = dataclasses.field(default_factory=Simulation)

    @property
    def total_mass(self) -> float:
        return self.quadrotor.mass + self.load.mass


@dataclasses.dataclass(frozen=True)
class Scenario:
    """The simulated ``truth`` and the ``lab``'s belief of it (a world each).

    Builders take a scenario and hand each system only its side: the plant, the onboard loop,
    the motion capture's noise and latency, the command link and the gust read ``truth``; the
    desktop (planner, trackers, state estimator, verdict) reads ``lab``.
    """

    truth: World
    lab: World


def whole_multiple(duration, period):
    """Whether ``duration`` is a whole number of ``period`` (to rounding)."""
    return abs(duration / period - round(duration / period)) < 1e-9


def as_scenario(world_or_scenario) -> Scenario:
    """A scenario as it is, or a world that the lab knows exactly (truth and belief the same)."""
    if isinstance(world_or_scenario, Scenario):
        return world_or_scenario
    return Scenario(world_or_scenario, world_or_scenario)


_POSITIVE = {
    "gravity",
    "quadrotor.mass",
    "quadrotor.roll_inertia",
    "quadrotor.arm_length",
    "quadrotor.body_height",
    "quadrotor.rotor_thrust_max",
    "quadrotor.tilt_max",
    "load.mass",
    "load.radius",
    "cable.length",
    "attitude_loop.rate_hz",
    "attitude_loop.natural_frequency",
    "attitude_loop.damping_ratio",
    "attitude_loop.motor_time_constant",
    "motion_capture.rate_hz",
    "command_link.rate_hz",
    "chirp.f_max",
    "chirp.duration",
    "gains.kp_y",
    "gains.kd_y",
    "gains.kp_z",
    "gains.kd_z",
    "gust.duration",
    "window.thickness",
    "window.gap_height",
    "simulation.accuracy",
    "simulation.max_step",
    "mission.tf",
    "mission.abort_tracking_m",
    "mission.abort_terminal_m",
    "mission.abort_stop_m",
    "mission.pass_margin_m",
    "mission.hover_beyond_m",
    "mission.stop_room_m",
    "mission.settle_time_s",
    "mission.settle_swing_deg",
    "mission.balancing_shift_max_m",
}
_NON_NEGATIVE = {
    "quadrotor.linear_drag",
    "load.drag_coefficient",
    "load.drag_area",
    "load.air_density",
    "cable.restitution",
    "motion_capture.noise_std",
    "motion_capture.latency_s",
    "command_link.delay_s",
    "chirp.start",
    "chirp.settle",
    "gust.start",
    "mission.start",
    "mission.abort_commit_s",
    "mission.settle",
    "mission.clearance_allowance_m",
    "mission.slack_phase_s",
}
_FINITE = {
    "hover.y",
    "hover.z",
    "chirp.amplitude",
    "gust.peak_speed",
    "window.wall_y",
    "window.gap_bottom",
}
SEED_MAX = 2**32 - 1  # the noise generator's seeds: 0 … 2³² − 1
_CHOICES = {
    "simulation.integrator": INTEGRATORS,
    "mission.planning_model": PLANNING_MODELS,
    "mission.terminal": TERMINALS,
    "mission.tracker": TRACKERS,
}


def get_field(world, path):
    """The value of the dotted field ``path`` (e.g. ``"cable.length"``) of ``world``."""
    obj = world
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def replace_field(world, path, value):
    """``world`` with the dotted field ``path`` set to ``value`` (the dataclasses are copied)."""
    head, _, rest = path.partition(".")
    inner = getattr(world, head)
    return dataclasses.replace(
        world, **{head: replace_field(inner, rest, value) if rest else value}
    )


def validate(world: World) -> World:
    """Reject unphysical worlds with an error naming the field; return the world unchanged."""
    for paths, holds, what in (
        (_POSITIVE, lambda v: v > 0, "positive "),
        (_NON_NEGATIVE, lambda v: v >= 0, "non-negative "),
        (_FINITE, lambda v: True, ""),
    ):
        for path in sorted(paths):
            v = get_field(world, path)
            if not (math.isfinite(v) and holds(v)):
                raise InputError(f"'{path}' must be a finite {what}number, got {v}")
    seed = world.motion_capture.seed  # (its type is checked with the file's keys)
    if not 0 <= seed <= SEED_MAX:
        raise InputError(
            f"'motion_capture.seed' must be a whole number from 0 to {SEED_MAX}, got {seed!r}"
        )
    for path, choices in _CHOICES.items():
        if get_field(world, path) not in choices:
            raise InputError(
                f"'{path}' must be one of {', '.join(choices)}, got {get_field(world, path)!r}"
            )
    m = world.mission
    period = 1.0 / world.command_link.rate_hz
    if not whole_multiple(m.start, period):
        raise InputError(
            f"'mission.start' = {m.start} s must be a whole number of command periods "
            f"({period:g} s): the swing-up starts on a command tick"
        )
    if not m.hover_beyond_m < m.stop_room_m + 0.5 * world.window.thickness:
        raise InputError(
            f"'mission.hover_beyond_m' = {m.hover_beyond_m} m must rest inside the stop room "
            f"(mission.stop_room_m = {m.stop_room_m} m beyond the wall's far face)"
        )
    if m.tf > TF_MAX_S:
        raise InputError(
            f"'mission.tf' = {m.tf} s is beyond the longest swing-up planned, {TF_MAX_S:g} s"
        )
    if world.cable.restitution > 1:
        raise InputError(f"'cable.restitution' must be at most 1, got {world.cable.restitution}")
    if world.quadrotor.tilt_max >= math.pi / 2:
        raise InputError(f"'quadrotor.tilt_max' must be below pi/2, got {world.quadrotor.tilt_max}")
    if world.cable.length <= world.load.radius:
        raise InputError(
            f"'cable.length' = {world.cable.length} m is not longer than the load's "
            f"radius ({world.load.radius} m)"
        )
    if world.window.gap_bottom < 0:
        raise InputError(
            f"'window.gap_bottom' = {world.window.gap_bottom} m is below the ground (z = 0)"
        )
    near = world.window.wall_y - 0.5 * world.window.thickness
    reach = world.hover.y + max(world.quadrotor.arm_length, world.load.radius)
    if not reach < near:
        raise InputError(
            f"'window.wall_y' = {world.window.wall_y} m puts the wall's near face "
            f"({near:g} m) at or behind the start (hover.y {world.hover.y} m, the quad "
            f"reaching {reach:g} m): the window must lie ahead, along +y"
        )
    hang = world.hover.z - world.cable.length - world.load.radius
    if hang <= 0:
        raise InputError(
            f"'hover.z' = {world.hover.z} m puts the load below the ground at hover "
            f"(cable.length {world.cable.length} m + load.radius {world.load.radius} m)"
        )
    weight = world.total_mass * world.gravity
    if 4 * world.quadrotor.rotor_thrust_max <= weight:
        raise InputError(
            f"'quadrotor.rotor_thrust_max' = {world.quadrotor.rotor_thrust_max} N: "
            f"four rotors cannot lift the {weight:.2f} N vehicle and load"
        )
    return world


@functools.cache
def _loadable(schema):
    """A mutable twin of the frozen dataclass ``schema`` (its nested ones too: same names, fields
    and types), for Drake's YAML reader, which sets a loaded world's fields one by one."""
    return dataclasses.make_dataclass(
        schema.__name__,
        [
            (f.name, _loadable(f.type) if dataclasses.is_dataclass(f.type) else f.type)
            for f in dataclasses.fields(schema)
        ],
    )


def _as(schema, value):
    """The dataclass ``value`` as an instance of ``schema``, a dataclass of the same fields
    (nested ones too); any other value as it is."""
    if not dataclasses.is_dataclass(value):
        return value
    return schema(
        **{f.name: _as(f.type, getattr(value, f.name)) for f in dataclasses.fields(schema)}
    )


def _typed(data, defaults, path, where):
    """``data`` (a checked mapping) over ``defaults`` as a World (read by Drake into the
    world's mutable twin, then frozen)."""
    schema = _loadable(World)
    try:
        loaded = yaml_load_typed(
            schema=schema,
            data=yaml.safe_dump(data),
            defaults=_as(schema, defaults),
            allow_schema_with_no_yaml=True,
        )
    except (RuntimeError, ValueError, TypeError) as e:
        raise InputError(f"world file {path}{where}: {str(e).splitlines()[0]}") from None
    return _as(World, loaded)


# What a lab can believe differently from the truth: its vehicle, the cables and bodies, the
# cameras and the link as it measured or read them, the window as it measured it. The flight plan
# (hover, chirp, gains, mission) is the lab's own choice and the world's; the gust and the
# integrator are the truth's alone.
LAB_SECTIONS = (
    "gravity",
    "quadrotor",
    "load",
    "cable",
    "attitude_loop",
    "motion_capture",
    "command_link",
    "window",
)


def load_scenario(source=None) -> Scenario:
    """Load a world file as the truth and the lab's belief: ``None`` or ``"hummingbird"`` is the
    default world (known exactly); otherwise a YAML file path.

    The file overrides any subset of the default world; its ``lab:`` mapping overrides any
    subset of that for the lab. Errors are :class:`InputError` naming the field.
    """
    if source is None or str(source) == "hummingbird":
        return as_scenario(validate(World()))
    path = Path(source)
    if not path.is_file():
        raise InputError(f"world file not found: {path}")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read world file {path}: {read_problem(e)}") from None
    return scenario_from_yaml(text, path)


def scenario_from_yaml(text, path) -> Scenario:
    """The scenario of a world file's YAML ``text`` (see :func:`load_scenario`); ``path`` names
    it in errors (a file, or where the text is embedded)."""
    try:
        data = read_yaml(text)
    except yaml.YAMLError as e:
        raise InputError(f"cannot read world file {path}: {read_problem(e)}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InputError(f"'world' must be a mapping, got {type(data).__name__}")
    data = dict(data)
    lab = data.pop("lab", None)
    lab = {} if lab is None else lab  # (lab: 0, false or [] is no mapping: check_keys says so)
    check_keys(data, World, "")
    check_keys(lab, World, "lab.")
    for key in lab:
        if key not in LAB_SECTIONS:
            raise InputError(
                f"'lab.{key}' is not a belief: the lab's flight plan ({key}) is the world's "
                f"own; 'lab:' holds {', '.join(LAB_SECTIONS)}"
            )
    if "seed" in lab.get("motion_capture", {}):
        raise InputError(
            "'lab.motion_capture.seed' is not a belief: the noise's seed is the truth's"
        )
    truth = validate(_typed(data, World(), path, ""))
    try:
        belief = validate(_typed(lab, truth, path, " (lab)"))
    except InputError as e:
        raise InputError(f"lab: {e}") from None
    return Scenario(truth, belief)


def load_world(source=None) -> World:
    """The truth of a world file (see :func:`load_scenario`; a ``lab:`` mapping is allowed)."""
    return load_scenario(source).truth


def world_to_yaml(world: World) -> str:
    """The whole world as YAML (a starting point for a lab's own world file)."""
    return yaml_dump_typed(world)


def lab_differences(scenario: Scenario) -> dict:
    """The lab's beliefs that differ from the truth, as a nested mapping (empty: known exactly)."""

    def diff(truth, lab):
        out = {}
        for key, value in lab.items():
            if isinstance(value, dict):
                inner = diff(truth[key], value)
                if inner:
                    out[key] = inner
            elif value != truth[key]:
                out[key] = value
        return out

    return diff(dataclasses.asdict(scenario.truth), dataclasses.asdict(scenario.lab))


def scenario_to_yaml(scenario: Scenario) -> str:
    """The truth as YAML, then the ``lab:`` mapping of what the lab believes differently: a world
    file that loads back to the same scenario."""
    text = world_to_yaml(scenario.truth)
    differences = lab_differences(scenario)
    if differences:
        text += yaml.safe_dump({"lab": differences}, sort_keys=False)
    return text

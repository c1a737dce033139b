"""The accelerometer node's parameters, in one table, and what they build: the FA101 model and the
simulated rig's configuration.

Declared by ``params.declare_table`` with the defaults of ``config/accelerometer.yaml`` (and the robot
of ``config/orthoglide.yaml``); the README's accelerometer table lists the same.
"""

from __future__ import annotations

from ...core import checks
from ...core.beam import CantileverBeam
from ...core.sensor import SensorModel
from ...core.simulation import RigConfig
from ...io import fa101
from .. import params
from ..params import Spec

SOURCES = ("simulated", "udp", "csv")
FOLLOW = ("joint_trajectory", "planned_trajectory")
SIM_PARAMS = (
    "sim.natural_frequency",
    "sim.tip_mass",
    "sim.beam.length",
    "sim.beam.width",
    "sim.beam.thickness",
    "sim.beam.youngs_modulus",
    "sim.beam.density",
    "sim.beam.tip_inertia",
    "sim.modes",
    "sim.large_deflection",
    "sim.damping_ratio",
    "sim.direction",
    "sim.noise_std",
    "sim.bias",
    "sim.quantize",
    "sim.seed",
    "sim.servo_bandwidth_hz",
    "sim.feed_forward",
)
SENSOR_PARAMS = ("sensitivity_v_per_g", "offset_v", "range_g")
CHECKED = SIM_PARAMS + SENSOR_PARAMS + ("axis", "udp.allowed_sender")  # what refusal() reads
RO = {"read_only": True}

TABLE = (
    Spec("source", str, "simulated | udp | csv", **RO),
    Spec("frame_id", str, "frame of the Imu messages"),
    Spec("axis", str, "the sensor's measuring axis in the Imu message: x | y | z"),
    Spec("rate_hz", float, "sample rate of the simulated source (Hz)", 1.0, 100000.0, **RO),
    Spec("stale_after_s", float, "time without samples before a stale-data error (s)", 0.001, 3600.0),
    Spec("diagnostics_period", float, "period of /diagnostics (s)", 0.05, 60.0, **RO),
    Spec("sensitivity_v_per_g", float, "FA101 sensitivity (V/g), calibration sheet"),
    Spec("offset_v", float, "FA101 output at 0 g (V)"),
    Spec("range_g", float, "FA101 measuring range (+-g)", 1e-3, 1e4),
    Spec("udp.bind_address", str, "address the UDP source binds to", **RO),
    Spec("udp.port", int, "UDP port", 0, 65535, **RO),
    Spec("udp.allowed_sender", str, "only datagrams from this sender: ADDRESS or ADDRESS:PORT ('' = any)"),
    Spec("csv.path", str, "CSV file to replay", **RO),
    Spec("csv.loop", bool, "replay the CSV file over and over", **RO),
    Spec(
        "sim.follow",
        str,
        "what the simulated robot obeys: joint_trajectory (the setpoint stream) | "
        "planned_trajectory (whole moves, for a machine that cannot stream)",
        **RO,
    ),
    Spec(
        "sim.servo_bandwidth_hz", float, "-3 dB bandwidth of each simulated actuator's position loop (Hz)", 0.1, 5000.0
    ),
    Spec("sim.feed_forward", bool, "the setpoints' velocities and accelerations feed the simulated servo loops too"),
    Spec("sim.joint_names", list, "the simulated actuators x, y, z in the setpoints", **RO),
    Spec("sim.home", "floats", "platform position (m) of the simulated robot when the node starts", **RO),
    Spec(
        "sim.joint_states_rate_hz",
        float,
        "rate of the simulated drive's joint_states (Hz), its actuators' actual positions; 0 = none",
        0.0,
        1000.0,
        **RO,
    ),
    Spec(
        "sim.natural_frequency",
        float,
        "true k of the simulated object (rad/s), one linear mode of tip participation 1; "
        "0 = the beam's modes (sim.modes, sim.large_deflection)",
        0.0,
        1e4,
    ),
    Spec("sim.modes", int, "bending modes of the beam simulated (with sim.natural_frequency 0)", 1, 6),
    Spec(
        "sim.large_deflection",
        bool,
        "the beam's first three modes at large deflection (elastica; with sim.natural_frequency 0)",
    ),
    Spec("sim.tip_mass", float, "tip mass (kg)", 0.0, 1e3),
    *params.beam_specs("sim.beam."),
    Spec("sim.damping_ratio", float, "damping ratio of the object", *checks.DAMPING_RATIO),
    Spec("sim.direction", "floats", "flexible axis of the beam (unit 3-vector)"),
    Spec("sim.noise_std", float, "white sensor noise (m/s^2)", 0.0, 1e3),
    Spec("sim.bias", float, "sensor bias (m/s^2)", -1e3, 1e3),
    Spec("sim.quantize", bool, "pass the signal through the 16-bit +-10 V ADC"),
    Spec("sim.seed", int, "noise seed", 0, 2**31 - 1),
)


def rig_config(p: dict) -> RigConfig:
    """The simulated rig of the ``sim.*`` values: one linear mode of k = sim.natural_frequency, or, when
    that is 0, the beam model's first sim.modes modes (the first three at large deflection with
    sim.large_deflection)."""
    k = float(p["sim.natural_frequency"])
    beam = None
    if k == 0.0:
        beam = CantileverBeam(*params.beam_values(p, "sim.beam.", p["sim.tip_mass"]))
        k = beam.natural_frequency
    return RigConfig(
        natural_frequency=k,
        damping_ratio=float(p["sim.damping_ratio"]),
        direction=tuple(float(x) for x in p["sim.direction"]),
        noise_std=float(p["sim.noise_std"]),
        bias=float(p["sim.bias"]),
        quantize=bool(p["sim.quantize"]),
        seed=int(p["sim.seed"]),
        servo_bandwidth_hz=float(p["sim.servo_bandwidth_hz"]),
        feed_forward=bool(p["sim.feed_forward"]),
        beam=beam,
        modes=int(p["sim.modes"]),
        large_deflection=bool(p["sim.large_deflection"]),
    )


def sensor(p: dict) -> SensorModel:
    """The FA101 of the sensor values."""
    return SensorModel(
        sensitivity_v_per_g=float(p["sensitivity_v_per_g"]), offset_v=float(p["offset_v"]), range_g=float(p["range_g"])
    )


def refusal(new: dict) -> str | None:
    """Why the merged values ``new`` (of CHECKED) are refused, or None; the rig itself is checked by
    the node, which knows the robot."""
    if why := checks.why_not(checks.axis, new["axis"]):
        return why
    try:
        fa101.sender_rule(new["udp.allowed_sender"])
    except ValueError as exc:
        return str(exc)
    try:
        sensor(new)
    except (ValueError, TypeError) as exc:
        return str(exc)
    return None

"""Message contents of every topic, as plain values (pure), and what a step publishes.

Both the nodes (filling rclpy messages) and the direct executor (encoding CDR itself) take a
topic's contents from these functions, so the two cannot drift apart. :data:`STEP_QUANTITIES`
lists the quantities of one step in the order the step schedule computes them, each with the
topics that carry it and the function that gives each topic's contents from it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from ck_contract import topics as t


class JointFields(NamedTuple):
    """sensor_msgs/JointState contents."""

    names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


class WrenchFields(NamedTuple):
    """geometry_msgs/WrenchStamped contents: frame id and force along x (N); other axes zero."""

    frame_id: str
    force_x_N: float


class TemperatureFields(NamedTuple):
    """sensor_msgs/Temperature contents: frame id, reading (°C) and its variance (K²; 0 is
    "unknown" in the message's definition)."""

    frame_id: str
    temperature_C: float
    variance_K2: float


Fields = JointFields | WrenchFields | TemperatureFields
"""The contents of one message of any of the contract's types but Clock."""


def plant_state(out: Any) -> JointFields:
    """Plant joints: motors (rad, rad/s, air-gap Nm), carriage (true m, m/s, friction N), scale (m)."""
    return JointFields(
        t.PLANT_JOINTS,
        (out.master_angle_rad, out.slave_angle_rad, out.carriage_position_m, out.scale_position_m),
        (out.master_speed_rad_s, out.slave_speed_rad_s, out.carriage_velocity_m_s, out.carriage_velocity_m_s),
        (out.master_torque_Nm, out.slave_torque_Nm, out.friction_force_N, 0.0),
    )


def error_sources(out: Any) -> JointFields:
    """Error components at the carriage (m), in the order of :data:`topics.ERROR_SOURCES`."""
    return JointFields(
        t.ERROR_SOURCES,
        (out.thermal_error_m, out.geometric_error_m, out.elastic_error_m, out.scale_quantisation_m,
         out.scale_grade_m, out.scale_interpolation_m, out.scale_noise_m),
        (),
        (),
    )


def bed_temperature(out: Any) -> TemperatureFields:
    """The bed thermometer's reading (°C) and the variance of its error (K²: noise and rounding),
    in the thermometer's frame."""
    return TemperatureFields(t.BED_THERMOMETER, out.bed_temperature_C, out.bed_temperature_variance_K2)


def master_mesh(out: Any) -> WrenchFields:
    """Master rack contact force on the carriage (N, +x)."""
    return WrenchFields(t.FRAME_MASTER_PINION, out.master_mesh_force_N)


def slave_mesh(out: Any) -> WrenchFields:
    """Slave rack contact force on the carriage (N, +x)."""
    return WrenchFields(t.FRAME_SLAVE_PINION, out.slave_mesh_force_N)


def torque_command(joint: str, torque_Nm: float) -> JointFields:
    """A motor torque command (Nm) in ``effort``."""
    return JointFields((joint,), (), (), (torque_Nm,))


def reference(ref: Any) -> JointFields:
    """Carriage reference: position (m), velocity (m/s), acceleration (m/s², in ``effort``)."""
    return JointFields((t.CARRIAGE_REFERENCE,), (ref.position_m,), (ref.velocity_m_s,), (ref.accel_m_s2,))


def carriage_force(force_N: float) -> WrenchFields:
    """A force on the carriage along +x (cutting force, DOB estimate)."""
    return WrenchFields(t.FRAME_CARRIAGE, force_N)


def preload(preload_N: float) -> WrenchFields:
    """Commanded preload magnitude (N, >= 0) at the slave pinion."""
    return WrenchFields(t.FRAME_SLAVE_PINION, preload_N)


def master_torque(torque_Nm: float) -> JointFields:
    """The master motor's torque command (Nm)."""
    return torque_command(t.MASTER_MOTOR, torque_Nm)


def slave_torque(torque_Nm: float) -> JointFields:
    """The slave motor's torque command (Nm)."""
    return torque_command(t.SLAVE_MOTOR, torque_Nm)


Contents = Callable[[Any], Fields]


class Quantity(NamedTuple):
    """A quantity one step computes and the topics that carry it.

    ``compound``: the quantity is an object whose attributes the contents read (the plant's
    outputs, the reference sample); otherwise it is one float. ``topics``: each topic with the
    function giving its contents from the quantity (``None`` for /clock, which carries only the
    step's stamp).
    """

    name: str
    compound: bool
    topics: tuple[tuple[str, Contents | None], ...]


STEP_QUANTITIES: tuple[Quantity, ...] = (
    Quantity("outputs", True, (
        (t.CLOCK, None), (t.PLANT_STATE, plant_state), (t.MASTER_MESH_FORCE, master_mesh),
        (t.SLAVE_MESH_FORCE, slave_mesh), (t.ERROR_SOURCES_TOPIC, error_sources),
        (t.BED_TEMPERATURE, bed_temperature),
    )),
    Quantity("cutting_force_N", False, ((t.CUTTING_FORCE, carriage_force),)),
    Quantity("dob_estimate_N", False, ((t.DOB_ESTIMATE, carriage_force),)),
    Quantity("reference", True, ((t.MASTER_REFERENCE, reference),)),
    Quantity("master_torque_Nm", False, ((t.MASTER_TORQUE, master_torque),)),
    Quantity("preload_N", False, ((t.PRELOAD_COMMAND, preload),)),
    Quantity("slave_torque_Nm", False, ((t.SLAVE_TORQUE, slave_torque),)),
)
"""What one step publishes, quantity by quantity, in the order the step schedule computes and
publishes it (``ck_drive.schedule``, docs/architecture.md)."""
PLANT_OUTPUTS = STEP_QUANTITIES[0]
"""The plant's outputs and the topics that carry them, in publish order."""


class _Zeros:
    """Stands for a compound quantity whose every attribute reads 0.0."""

    def __getattr__(self, _name: str) -> float:
        return 0.0


_ZEROS = _Zeros()
ZERO_CONTENTS: dict[str, Fields | None] = {
    topic: None if contents is None else contents(_ZEROS if quantity.compound else 0.0)
    for quantity in STEP_QUANTITIES
    for topic, contents in quantity.topics
}
"""Contents of every topic with the shape the models give it (names, array lengths, frame) and
every value zero, in publish order."""

PLANT_INDEX = {name: i for i, name in enumerate(t.PLANT_JOINTS)}

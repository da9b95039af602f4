"""Message contents of every topic, as plain values (pure).

Both the nodes (filling rclpy messages) and the direct executor (encoding CDR itself) take a
topic's contents from these functions, so the two cannot drift apart.
"""

from __future__ import annotations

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
        (out.thermal_error_m, out.geometric_error_m, out.elastic_error_m, out.scale_quantisation_m),
        (),
        (),
    )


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


PLANT_INDEX = {name: i for i, name in enumerate(t.PLANT_JOINTS)}

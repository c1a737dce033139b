"""The QoS profiles the nodes and tools share, defined once."""

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


def latched(depth: int = 1) -> QoSProfile:
    """Reliable and transient-local: a late subscriber still gets the last ``depth`` messages."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


KHZ = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # accel, joint_trajectory: ~0.7 s at 1.5 kHz
TRAJECTORY = latched(1)  # planned_trajectory: the last whole move
RECORDS = latched(100)  # planned_move and residual_oscillation: one record per move, the last 100
# services keep a deep request queue: a burst of requests is answered (one accepted, the rest refused as
# busy without planning), not dropped by a full queue of rmw's default depth 10
SERVICES = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

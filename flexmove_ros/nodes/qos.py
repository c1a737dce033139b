"""The QoS profiles the nodes and tools share, defined once."""

import os

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

FASTDDS_PROFILES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fastdds.xml")


def deep_queues() -> None:
    """Let this process's (and its children's) Fast DDS readers and writers hold KHZ_DEPTH samples:
    Fast DDS caps every history at 5000 samples unless a profile says otherwise
    (``fastdds.xml``).  Call before ``rclpy.init``; a profiles file the user has set is kept."""
    os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", FASTDDS_PROFILES)


def latched(depth: int = 1) -> QoSProfile:
    """Reliable and transient-local: a late subscriber still gets the last ``depth`` messages."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


KHZ_DEPTH = 15000  # 10 s at 1.5 kHz: a reader whose process is stopped or starved that long loses nothing
# accel, joint_trajectory, accel_filtered: reliable, and deep on both sides (a reliable writer's history
# holds what a slow reader has not acknowledged yet; beyond its depth the oldest would be lost)
KHZ = QoSProfile(depth=KHZ_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
TRAJECTORY = latched(1)  # planned_trajectory: the last whole move
RECORDS = latched(100)  # planned_move and residual_oscillation: one record per move, the last 100
# services keep a deep request queue: a burst of requests is answered (one accepted, the rest refused as
# busy without planning), not dropped by a full queue of rmw's default depth 10
SERVICES = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

"""Sampled trajectories <-> ROS messages."""

from __future__ import annotations

from array import array

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from nav_msgs.msg import Path
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..core.units import NS, stamp_ns, stamps_ns


def stamp(ns: int) -> Time:
    ns = int(ns)
    return Time(sec=ns // NS, nanosec=ns % NS)


to_ns = stamp_ns  # nanoseconds of a builtin_interfaces Time or Duration


def _fast(cls):
    """A constructor for ``cls`` that fills its slots directly.

    Generated message constructors and setters type-check every field, which costs about 10 us per
    pose; the plan's path and whole trajectory have thousands of them.  The values here come from
    float arrays of known shape, so the checks are redundant.  ``test_convert`` keeps this honest by
    comparing serialized bytes with normally built messages.
    """
    check = cls()._check_fields
    new = object.__new__

    def make(**fields):
        obj = new(cls)
        obj._check_fields = check
        for key, value in fields.items():
            setattr(obj, "_" + key, value)
        return obj

    return make


_point, _quat, _pose = _fast(Point), _fast(Quaternion), _fast(Pose)
_time, _header, _pose_stamped = _fast(Time), _fast(Header), _fast(PoseStamped)
_duration, _jt_point = _fast(Duration), _fast(JointTrajectoryPoint)


def path_message(frame_id: str, stamp_ns: int, stamps, positions) -> Path:
    """A ``nav_msgs/Path``: one PoseStamped per stamp (ns) and position (m), identity orientation (one
    object shared by every pose: a message is only read when it is sent)."""
    identity = _quat(x=0.0, y=0.0, z=0.0, w=1.0)
    poses = [
        _pose_stamped(
            header=_header(stamp=_time(sec=ns // NS, nanosec=ns % NS), frame_id=frame_id),
            pose=_pose(position=_point(x=x, y=y, z=z), orientation=identity),
        )
        for ns, (x, y, z) in zip(
            np.asarray(stamps, dtype=np.int64).tolist(), np.asarray(positions, dtype=float).reshape(-1, 3).tolist()
        )
    ]
    return Path(header=Header(frame_id=frame_id, stamp=stamp(stamp_ns)), poses=poses)


def joint_trajectory_message(joint_names, start_ns: int, t, positions, velocities, accelerations) -> JointTrajectory:
    """The whole move: one point per sample, ``time_from_start`` from the first sample."""
    offsets = stamps_ns(0, t, t[0]).tolist()
    empty = array("d")
    points = [
        _jt_point(
            positions=array("d", p),
            velocities=array("d", v),
            accelerations=array("d", a),
            effort=empty,
            time_from_start=_duration(sec=ns // NS, nanosec=ns % NS),
        )
        for ns, p, v, a in zip(
            offsets,
            np.asarray(positions, dtype=float).tolist(),
            np.asarray(velocities, dtype=float).tolist(),
            np.asarray(accelerations, dtype=float).tolist(),
        )
    ]
    return JointTrajectory(header=Header(stamp=stamp(start_ns)), joint_names=list(joint_names), points=points)


def trajectory_arrays(msg: JointTrajectory):
    """(t, positions, velocities, accelerations) of a JointTrajectory as numpy arrays."""
    t = np.array([to_ns(p.time_from_start) * 1e-9 for p in msg.points])
    pos = np.array([list(p.positions) for p in msg.points], dtype=float)
    vel = np.array([list(p.velocities) for p in msg.points], dtype=float)
    acc = np.array([list(p.accelerations) for p in msg.points], dtype=float)
    return t, pos, vel, acc


def plan_request_points(request, frame_id: str):
    """(goal, start or None) of a ``nav_msgs/GetPlan`` request in ``frame_id`` (m); ``ValueError``
    with the reason for a point that is not finite or in another frame.  The start is given when
    its header names a frame."""
    goal_msg = request.goal
    if goal_msg.header.frame_id not in ("", frame_id):
        raise ValueError(f"goal frame_id {goal_msg.header.frame_id!r} is not the planner's frame {frame_id!r}")
    p = goal_msg.pose.position
    goal = np.array([p.x, p.y, p.z], dtype=float)
    if not np.all(np.isfinite(goal)):
        raise ValueError(f"goal is not finite: {goal.tolist()}")
    if not np.isfinite(request.tolerance):
        raise ValueError("tolerance is not finite")
    start = None
    if request.start.header.frame_id:
        if request.start.header.frame_id != frame_id:
            raise ValueError(
                f"start frame_id {request.start.header.frame_id!r} is not the planner's frame {frame_id!r}"
            )
        p = request.start.pose.position
        start = np.array([p.x, p.y, p.z], dtype=float)
        if not np.all(np.isfinite(start)):
            raise ValueError(f"start is not finite: {start.tolist()}")
    return goal, start


def named_positions(msg, names):
    """The positions of the joints ``names`` in a ``JointState`` (an array), None when one is missing."""
    try:
        return np.array([msg.position[list(msg.name).index(n)] for n in names], dtype=float)
    except (ValueError, IndexError):
        return None

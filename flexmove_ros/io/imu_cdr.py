"""``sensor_msgs/Imu`` in its serialized (CDR) form, without ROS: what rmw sends and bags store."""

from __future__ import annotations

import struct

from ..core.units import NS


class ImuWire:
    """``sensor_msgs/Imu`` straight to and from its serialized form (CDR, as rmw sends it).

    The accelerometer and the monitor pass thousands of these a second, and building, converting
    and deserializing the Python message (with its three covariance arrays) costs far more than the
    work done on the one number that changes.  Only the stamp and ``linear_acceleration`` vary here;
    everything else comes from a template: orientation unknown (identity, covariance[0] = -1),
    angular velocity unknown (covariance[0] = -1).  ``test_convert`` checks both directions
    against rclpy's own serialization.
    """

    DOUBLES = 37  # orientation 4, its covariance 9, angular velocity 3 + 9, linear acceleration 3 + 9
    ACCEL = 4 + 9 + 3 + 9  # index of linear_acceleration.x among them

    def __init__(self, frame_id: str = ""):
        fid = frame_id.encode("utf-8") + b"\0"
        head = 12 + len(fid)  # stamp (8), string length (4), characters
        self._base = 4 + head + (-head) % 8  # doubles are 8-aligned in the payload
        buf = bytearray(self._base + 8 * self.DOUBLES)
        buf[0:4] = b"\x00\x01\x00\x00"  # CDR, little endian
        struct.pack_into("<I", buf, 12, len(fid))
        buf[16 : 16 + len(fid)] = fid
        doubles = [0.0] * self.DOUBLES
        doubles[3] = 1.0  # orientation w
        doubles[4] = -1.0  # orientation unknown
        doubles[4 + 9 + 3] = -1.0  # angular velocity unknown
        struct.pack_into(f"<{self.DOUBLES}d", buf, self._base, *doubles)
        self._template = bytes(buf)

    def encode(self, stamp_ns: int, accel_xyz) -> bytes:
        buf = bytearray(self._template)
        struct.pack_into("<iI", buf, 4, stamp_ns // NS, stamp_ns % NS)
        struct.pack_into("<3d", buf, self._base + 8 * self.ACCEL, *accel_xyz)
        return bytes(buf)

    @classmethod
    def decode(cls, data: bytes):
        """``(stamp_ns, (ax, ay, az), frame_id)`` of a serialized Imu."""
        order = "<" if data[1] == 1 else ">"
        sec, nanosec, n = struct.unpack_from(order + "iII", data, 4)
        head = 12 + n
        base = 4 + head + (-head) % 8
        accel = struct.unpack_from(order + "3d", data, base + 8 * cls.ACCEL)
        return sec * NS + nanosec, accel, data[16 : 16 + n - 1].decode("utf-8", "replace")

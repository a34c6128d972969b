"""CDR codecs of the per-step topics: standard message types as raw bytes, built with ``struct``.

rclpy builds a Python object tree for every message it delivers (an Odometry costs about 110 us to
deserialise, three times per step) and converts every published object field by field. The
per-step topics therefore travel as raw CDR bytes (``create_subscription(..., raw=True)`` and
``Publisher.publish(bytes)``), encoded and decoded here with ``struct``: the same bytes on the wire,
so any ROS tool still reads them as the standard types. Layout: XCDR1 little-endian (encapsulation
00 01 00 00), each primitive aligned to its size relative to the end of the 4-byte encapsulation.
Decoders accept any frame id / name lengths (a foreign publisher's message) and raise
``ValueError`` on truncated data; they never check values (that is ``timing.InputGuard``'s job).

The rclpy-message conversions are in ``conversions``; both are tested against rclpy's serializer
(test_graph_cdr.py).
"""
from __future__ import annotations

import struct as _struct

import numpy as np

from . import topics
from .quaternion import yaw_from_xyzw, yaw_quat_xyzw

__all__ = ["CdrError", "clock_cdr", "odom_cdr", "odom_from_cdr", "rotor_cdr", "rotor_from_cdr",
            "wrench_cdr", "wrench4_from_cdr", "pose4_cdr", "pose4_from_cdr", "accel3_cdr",
            "accel3_from_cdr", "twist4_cdr", "accel4_cdr", "LabelledCdr", "stamp_from_cdr", "NS"]

NS = 1_000_000_000  # ns per s

_ENCAP = b"\x00\x01\x00\x00"
_S_STAMP = _struct.Struct("<iI")
_S_U32 = _struct.Struct("<I")
_S3, _S4, _S6, _S7 = (_struct.Struct(f"<{n}d") for n in (3, 4, 6, 7))


class CdrError(ValueError):
    """A raw message that cannot be decoded as the expected type (truncated or malformed)."""


def _pad(off: int, n: int) -> int:
    """Padding bytes so that data offset ``off`` becomes a multiple of ``n``."""
    return (-off) % n


def _cdr_string(s: str, off: int) -> bytes:
    """CDR string at data offset ``off`` (uint32 length incl. NUL, aligned to 4, then the bytes)."""
    raw = s.encode() + b"\0"
    return b"\0" * _pad(off, 4) + _S_U32.pack(len(raw)) + raw


def _header_prefix(frame: str, extra_strings=(), align_to: int = 8) -> bytes:
    """Bytes after the stamp of a Header (frame id) and ``extra_strings``, padded to ``align_to``."""
    out = b""
    off = 8
    for s in (frame, *extra_strings):
        chunk = _cdr_string(s, off)
        out += chunk
        off += len(chunk)
    return out + b"\0" * _pad(off, align_to)


def _stamp_bytes(t_ns: int) -> bytes:
    sec, nsec = divmod(int(t_ns), NS)
    return _S_STAMP.pack(sec, nsec)


def _skip_string(b: bytes, off: int) -> int:
    """Data offset ``off`` (relative to byte 4) past one CDR string."""
    off += _pad(off, 4)
    (n,) = _S_U32.unpack_from(b, 4 + off)
    return off + 4 + n


def _after_header(b: bytes) -> tuple[int, int]:
    """(t_ns, data offset after the Header's frame id) of a message that starts with a Header."""
    sec, nsec = _S_STAMP.unpack_from(b, 4)
    return sec * NS + nsec, _skip_string(b, 8)


def stamp_from_cdr(b: bytes) -> int:
    """Header stamp (ns) of a raw message whose first field is std_msgs/Header."""
    try:
        sec, nsec = _S_STAMP.unpack_from(b, 4)
    except _struct.error as exc:
        raise CdrError(f"truncated message ({len(b)} bytes): {exc}") from None
    return sec * NS + nsec


def _decoder(fn):
    def wrapped(b):
        try:
            return fn(b)
        except (_struct.error, IndexError) as exc:
            raise CdrError(f"cannot decode {len(b)} bytes as {fn.__name__[1:]}: {exc}") from None
    wrapped.__name__ = fn.__name__.lstrip("_")
    wrapped.__doc__ = fn.__doc__
    return wrapped


def clock_cdr(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock of integer nanoseconds, as CDR bytes."""
    return _ENCAP + _stamp_bytes(t_ns)


_ODOM_MID = _header_prefix(topics.FRAME_NED, (topics.FRAME_BODY,))
_COV36 = b"\0" * (36 * 8)


def odom_cdr(t_ns: int, p_n, q_wxyz, v_b, omega_b) -> bytes:
    """nav_msgs/Odometry (frames ned -> base_link_frd, zero covariances) as CDR; see :func:`odom_msg`."""
    return b"".join((_ENCAP, _stamp_bytes(t_ns), _ODOM_MID,
                     _S7.pack(p_n[0], p_n[1], p_n[2], q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]), _COV36,
                     _S6.pack(v_b[0], v_b[1], v_b[2], omega_b[0], omega_b[1], omega_b[2]), _COV36))


@_decoder
def _odom_from_cdr(b: bytes):
    """(t_ns, 13-tuple p_n, q_wxyz, v_b, omega_b) of a raw nav_msgs/Odometry."""
    t_ns, off = _after_header(b)
    off = _skip_string(b, off)
    off += _pad(off, 8)
    px, py, pz, qx, qy, qz, qw = _S7.unpack_from(b, 4 + off)
    tw = _S6.unpack_from(b, 4 + off + 43 * 8)
    if len(b) < 4 + off + 85 * 8:
        raise _struct.error("covariance truncated")
    return t_ns, (px, py, pz, qw, qx, qy, qz) + tw


odom_from_cdr = _odom_from_cdr

def _rotor_layout():
    head = _cdr_string("", 8)
    off = 8 + len(head)
    parts = [head]
    parts.append(b"\0" * _pad(off, 4) + _S_U32.pack(len(topics.ROTOR_NAMES)))
    off += len(parts[-1])
    for n in topics.ROTOR_NAMES:
        s = _cdr_string(n, off)
        parts.append(s)
        off += len(s)
    s = b"\0" * _pad(off, 4) + _S_U32.pack(0)  # position: empty
    parts.append(s)
    off += len(s)
    s = _S_U32.pack(8)  # velocity count (4-aligned already)
    parts.append(s)
    off += 4
    pad8 = b"\0" * _pad(off, 8)
    return b"".join(parts) + pad8, off + len(pad8)


_ROTOR_MID, _ROTOR_OFF = _rotor_layout()
_S8 = _struct.Struct("<8d")
_EFFORT_EMPTY = _S_U32.pack(0)


def rotor_cdr(t_ns: int, w) -> bytes:
    """sensor_msgs/JointState with names rotor_1..8 and the 8 speeds (rad/s) in ``velocity``, as CDR."""
    return b"".join((_ENCAP, _stamp_bytes(t_ns), _ROTOR_MID, _S8.pack(*w), _EFFORT_EMPTY))


def _f64_seq(b: bytes, off: int):
    """(tuple of doubles, new offset) of a CDR sequence<double> at data offset ``off``."""
    off += _pad(off, 4)
    (n,) = _S_U32.unpack_from(b, 4 + off)
    off += 4
    if n == 0:
        return (), off
    off += _pad(off, 8)
    if n > (len(b) - 4 - off) // 8:
        raise _struct.error(f"sequence of {n} doubles exceeds the message")
    return _struct.unpack_from(f"<{n}d", b, 4 + off), off + 8 * n


_ROTOR_VEL = 12 + len(_ROTOR_MID)   # byte offset of velocity[0] in :func:`rotor_cdr`'s layout


@_decoder
def _rotor_from_cdr(b: bytes):
    """(t_ns, velocity tuple) of a raw sensor_msgs/JointState (any names, any lengths)."""
    if b.startswith(_ROTOR_MID, 12) and len(b) >= _ROTOR_VEL + 68:  # our own layout: names rotor_1..8
        sec, nsec = _S_STAMP.unpack_from(b, 4)
        return sec * NS + nsec, _S8.unpack_from(b, _ROTOR_VEL)
    t_ns, off = _after_header(b)
    off += _pad(off, 4)
    (n,) = _S_U32.unpack_from(b, 4 + off)
    off += 4
    if n > len(b):
        raise _struct.error(f"{n} names exceed the message")
    for _ in range(n):
        off = _skip_string(b, off)
    _pos, off = _f64_seq(b, off)
    vel, off = _f64_seq(b, off)
    return t_ns, vel


rotor_from_cdr = _rotor_from_cdr

_WRENCH_MID = {f: _header_prefix(f) for f in (topics.FRAME_NED, topics.FRAME_BODY)}
_POSE_MID = _header_prefix(topics.FRAME_NED)


def wrench_cdr(t_ns: int, frame: str, force, torque) -> bytes:
    """geometry_msgs/WrenchStamped as CDR (frame ``ned`` or ``base_link_frd``)."""
    mid = _WRENCH_MID.get(frame) or _header_prefix(frame)
    return b"".join((_ENCAP, _stamp_bytes(t_ns), mid,
                     _S6.pack(force[0], force[1], force[2], torque[0], torque[1], torque[2])))


def _six_after_header(b: bytes):
    t_ns, off = _after_header(b)
    off += _pad(off, 8)
    return t_ns, _S6.unpack_from(b, 4 + off)


@_decoder
def _wrench4_from_cdr(b: bytes):
    """(t_ns, (f_x, f_y, f_z, m_psi)) of a raw WrenchStamped (torque.z = m_psi)."""
    t_ns, v = _six_after_header(b)
    return t_ns, (v[0], v[1], v[2], v[5])


wrench4_from_cdr = _wrench4_from_cdr


def pose4_cdr(t_ns: int, q4) -> bytes:
    """geometry_msgs/PoseStamped in ``ned`` of [x, y, z, psi] as CDR; yaw exact as :func:`pose4_msg`."""
    qx, qy, qz, qw = yaw_quat_xyzw(q4[3])
    return b"".join((_ENCAP, _stamp_bytes(t_ns), _POSE_MID, _S7.pack(q4[0], q4[1], q4[2], qx, qy, qz, qw)))


@_decoder
def _pose4_from_cdr(b: bytes):
    """(t_ns, (x, y, z, psi)) of a raw PoseStamped (psi = ZYX yaw, :func:`yaw_from_xyzw`)."""
    t_ns, off = _after_header(b)
    off += _pad(off, 8)
    x, y, z, qx, qy, qz, qw = _S7.unpack_from(b, 4 + off)
    return t_ns, (x, y, z, yaw_from_xyzw(qx, qy, qz, qw))


pose4_from_cdr = _pose4_from_cdr


def accel3_cdr(t_ns: int, a_n) -> bytes:
    """geometry_msgs/AccelStamped in ``ned`` of a_cmd (angular = 0) as CDR."""
    return b"".join((_ENCAP, _stamp_bytes(t_ns), _POSE_MID, _S6.pack(a_n[0], a_n[1], a_n[2], 0.0, 0.0, 0.0)))


def twist4_cdr(t_ns: int, q4_dot) -> bytes:
    """geometry_msgs/TwistStamped in ``ned``: linear = (x', y', z'), angular.z = psi' (as
    ``conversions.twist4_msg``), as CDR."""
    return b"".join((_ENCAP, _stamp_bytes(t_ns), _POSE_MID,
                     _S6.pack(q4_dot[0], q4_dot[1], q4_dot[2], 0.0, 0.0, q4_dot[3])))


def accel4_cdr(t_ns: int, q4_ddot) -> bytes:
    """geometry_msgs/AccelStamped in ``ned``: linear = (x'', y'', z''), angular.z = psi'' (as
    ``conversions.accel4_msg``), as CDR (the layout of a TwistStamped)."""
    return twist4_cdr(t_ns, q4_ddot)


@_decoder
def _accel3_from_cdr(b: bytes):
    """(t_ns, (a_x, a_y, a_z)) of a raw AccelStamped (linear part)."""
    t_ns, v = _six_after_header(b)
    return t_ns, v[:3]


accel3_from_cdr = _accel3_from_cdr


class LabelledCdr:
    """Labelled std_msgs/Float64MultiArray (``conversions.labelled_msg``) with a fixed label list, as CDR:
    the layout bytes are built once, each call packs only the values."""

    def __init__(self, labels):
        self.labels = tuple(labels)
        n = len(self.labels)
        head = _S_U32.pack(1)                      # layout.dim: one dimension
        off = 4
        s = _cdr_string(",".join(self.labels), off)
        head += s
        off += len(s)
        tail = b"\0" * _pad(off, 4) + _struct.pack("<III", n, n, 0)  # size, stride, data_offset
        head += tail
        off += len(tail)
        head += _S_U32.pack(n)                     # data count
        off += 4
        head += b"\0" * _pad(off, 8)
        self._head = _ENCAP + head
        self._pack = _struct.Struct(f"<{n}d").pack

    def __call__(self, values) -> bytes:
        if len(values) != len(self.labels):
            raise ValueError(f"labelled array: {len(self.labels)} labels but {len(values)} values")
        return self._head + self._pack(*values)


def _labelled_layout(b: bytes):
    """(labels, n, data offset after the data count) of a raw labelled Float64MultiArray."""
    (ndim,) = _S_U32.unpack_from(b, 4)
    off = 4
    labels = ()
    for i in range(ndim):
        (n,) = _S_U32.unpack_from(b, 4 + off)
        if n > len(b):
            raise _struct.error(f"label of {n} bytes exceeds the message")
        text = b[8 + off:8 + off + n - 1].decode()
        if i == 0:
            labels = tuple(text.split(",")) if text else ()
        off += 4 + n
        off += _pad(off, 4) + 8                    # size, stride (uint32 each)
    off += 4                                       # data_offset
    (n,) = _S_U32.unpack_from(b, 4 + off)
    return labels, n, off + 4


@_decoder
def _labelled_from_cdr(b: bytes):
    """(labels tuple, values tuple) of a raw labelled std_msgs/Float64MultiArray (``LabelledCdr``):
    the first dimension's label split at commas, and the data."""
    labels, n, off = _labelled_layout(b)
    off += _pad(off, 8)
    values = _struct.unpack_from(f"<{n}d", b, 4 + off)
    return labels, values


labelled_from_cdr = _labelled_from_cdr
__all__ += ["labelled_from_cdr"]


# -- whole topics at once -------------------------------------------------------------------------
# A topic read from a bag as one (N, L) uint8 array, one message a row (``BagReader.topic_data``).
# The layout of these types depends only on their strings and sequence lengths, all of which stand
# before the numbers; when every row has the first row's bytes there, every row has its layout, and
# the numbers are columns of the array, taken as float64 in one step: the same bytes, so the same
# values as the per-message decoders above. None when the rows differ there (then decode each).
# The alignment padding is not compared: a serializer may leave it unset (Fast CDR does).

def _uniform(rows, start: int, end: int) -> bool:
    """Every row has the first row's bytes ``start:end`` (the layout-defining part)."""
    return bool(len(rows)) and end <= rows.shape[1] and bool(np.all(rows[:, start:end] == rows[0, start:end]))


def _stamps(rows):
    sec = rows[:, 4:8].copy().view("<i4").ravel().astype(np.int64)
    nsec = rows[:, 8:12].copy().view("<u4").ravel().astype(np.int64)
    return sec * NS + nsec


def _f64(rows, at: int, n: int):
    return rows[:, at:at + 8 * n].copy().view("<f8")


def odom_rows(rows):
    """(t_ns (N,), (N, 13) p_n, q_wxyz, v_b, omega_b) of raw nav_msgs/Odometry rows, or None."""
    b = rows[0].tobytes()
    try:
        _t, end = _after_header(b)
        end = _skip_string(b, end)
    except (_struct.error, IndexError):
        return None
    off = end + _pad(end, 8)
    if rows.shape[1] < 4 + off + 85 * 8 or not _uniform(rows, 12, 4 + end):
        return None
    pose, tw = _f64(rows, 4 + off, 7), _f64(rows, 4 + off + 43 * 8, 6)
    return _stamps(rows), np.column_stack([pose[:, :3], pose[:, 6:7], pose[:, 3:6], tw])


def _header_f64_rows(rows, n: int):
    """(t_ns (N,), (N, n) float64) of raw rows of a stamped message whose body starts with ``n``
    float64 after its header (Pose, Wrench, Twist), or None when the rows do not share one layout."""
    b = rows[0].tobytes()
    try:
        _t, end = _after_header(b)
    except (_struct.error, IndexError):
        return None
    off = end + _pad(end, 8)
    if rows.shape[1] < 4 + off + 8 * n or not _uniform(rows, 12, 4 + end):
        return None
    return _stamps(rows), _f64(rows, 4 + off, n)


def _six_rows(rows):
    return _header_f64_rows(rows, 6)


def wrench4_rows(rows):
    """(t_ns (N,), (N, 4) f_x, f_y, f_z, m_psi) of raw WrenchStamped rows, or None."""
    got = _six_rows(rows)
    return None if got is None else (got[0], got[1][:, [0, 1, 2, 5]])


def pose4_rows(rows):
    """(t_ns (N,), (N, 4) x, y, z, psi) of raw PoseStamped rows (psi as :func:`pose4_from_cdr`), or None."""
    got = _header_f64_rows(rows, 7)
    if got is None:
        return None
    t_ns, v = got
    psi = [yaw_from_xyzw(qx, qy, qz, qw) for qx, qy, qz, qw in v[:, 3:7].tolist()]  # math.atan2, as per message
    return t_ns, np.column_stack([v[:, :3], psi])


def labelled_rows(rows):
    """(labels, (N, n) values) of raw labelled Float64MultiArray rows with one label list, or None."""
    b = rows[0].tobytes()
    try:
        labels, n, end = _labelled_layout(b)
    except (_struct.error, IndexError, UnicodeDecodeError):
        return None
    off = end + _pad(end, 8)
    if rows.shape[1] < 4 + off + 8 * n or not _uniform(rows, 4, 4 + end):
        return None
    return labels, _f64(rows, 4 + off, n)


__all__ += ["odom_rows", "wrench4_rows", "pose4_rows", "labelled_rows"]

"""Message <-> numpy conversions for every ftx8 topic, in one tested place.

Conventions (see ``topics``): positions/velocities in SI units; quaternions inside ftx8 are
(w, x, y, z) Hamilton, rotating F_b vectors into F_n (R_b^n); ROS messages store (x, y, z, w). The
4-channel quantities of the admittance (x, y, z, psi; paper Sec. 3) travel as Pose (position + a
pure-yaw quaternion), Twist/Accel (linear + angular.z). Time stamps are integer nanoseconds of sim
time (lock-step) or of the node clock (free-running).

Every ``*_arrays``/reader function returns float64 numpy arrays and never checks ranges: checking is
the receiving node's job (``timing.InputGuard``). Writers accept an existing message to refill in
place (no allocation per step).
"""
from __future__ import annotations

import math
import re

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from . import topics

__all__ = [
    "NS", "stamp", "stamp_ns", "clock_msg", "odom_msg", "odom_arrays", "rotor_msg", "rotor_arrays",
    "wrench_msg", "wrench_arrays", "pose4_msg", "pose4_arrays", "twist4_msg", "twist4_arrays",
    "accel4_msg", "accel4_arrays", "accel3_msg", "accel3_arrays", "yaw_quat_xyzw", "yaw_from_xyzw",
    "labelled_msg", "labelled_arrays", "labelled_dict", "named_fields", "tip_msg", "tip_arrays",
]

NS = 1_000_000_000


def stamp(t_ns: int, msg: Time | None = None) -> Time:
    """builtin_interfaces/Time of integer nanoseconds ``t_ns`` (>= 0)."""
    msg = Time() if msg is None else msg
    msg.sec, msg.nanosec = divmod(int(t_ns), NS)
    return msg


def stamp_ns(t: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return t.sec * NS + t.nanosec


def clock_msg(t_ns: int, msg: Clock | None = None) -> Clock:
    msg = Clock() if msg is None else msg
    stamp(t_ns, msg.clock)
    return msg


def _set3(v, arr) -> None:
    v.x, v.y, v.z = float(arr[0]), float(arr[1]), float(arr[2])


def _get3(v) -> np.ndarray:
    return np.array((v.x, v.y, v.z))


# -- odometry: the vehicle measurement ----------------------------------------------------------
def odom_msg(t_ns: int, p_n, q_wxyz, v_b, omega_b, msg: Odometry | None = None) -> Odometry:
    """nav_msgs/Odometry: pose of F_b in ``ned`` (p_n, q), twist in ``base_link_frd`` (v_b, omega_b).

    The ROS Odometry convention (pose in header.frame_id, twist in child_frame_id) is exactly the
    paper's measurement (p_n, v_b, omega_b, eta), Sec. 3.1.
    """
    if msg is None:
        msg = Odometry()
        msg.header.frame_id = topics.FRAME_NED
        msg.child_frame_id = topics.FRAME_BODY
    stamp(t_ns, msg.header.stamp)
    _set3(msg.pose.pose.position, p_n)
    o = msg.pose.pose.orientation
    o.w, o.x, o.y, o.z = float(q_wxyz[0]), float(q_wxyz[1]), float(q_wxyz[2]), float(q_wxyz[3])
    _set3(msg.twist.twist.linear, v_b)
    _set3(msg.twist.twist.angular, omega_b)
    return msg


def odom_arrays(msg: Odometry):
    """(t_ns, p_n (3,), q_wxyz (4,), v_b (3,), omega_b (3,)) of an Odometry message."""
    o = msg.pose.pose.orientation
    return (stamp_ns(msg.header.stamp), _get3(msg.pose.pose.position), np.array((o.w, o.x, o.y, o.z)),
            _get3(msg.twist.twist.linear), _get3(msg.twist.twist.angular))


# -- rotor speeds -------------------------------------------------------------------------------
def rotor_msg(t_ns: int, w, msg: JointState | None = None) -> JointState:
    """sensor_msgs/JointState with the 8 rotor speeds (rad/s) in ``velocity``, names rotor_1..8."""
    if msg is None:
        msg = JointState()
        msg.name = list(topics.ROTOR_NAMES)
    stamp(t_ns, msg.header.stamp)
    msg.velocity = np.asarray(w, dtype=float)
    return msg


def rotor_arrays(msg: JointState):
    """(t_ns, w (n,)) of a rotor JointState; length is checked by the receiver."""
    return stamp_ns(msg.header.stamp), np.array(msg.velocity, dtype=float)


# -- wrenches -------------------------------------------------------------------------------------
def wrench_msg(t_ns: int, frame: str, force, torque, msg: WrenchStamped | None = None) -> WrenchStamped:
    if msg is None:
        msg = WrenchStamped()
    msg.header.frame_id = frame
    stamp(t_ns, msg.header.stamp)
    _set3(msg.wrench.force, force)
    _set3(msg.wrench.torque, torque)
    return msg


def wrench_arrays(msg: WrenchStamped):
    """(t_ns, force (3,), torque (3,))."""
    return stamp_ns(msg.header.stamp), _get3(msg.wrench.force), _get3(msg.wrench.torque)


# -- 4-channel (x, y, z, psi) quantities ----------------------------------------------------------
def yaw_quat_xyzw(psi: float):
    """Quaternion (x, y, z, w) of a pure yaw rotation psi about z_n, chosen so that
    :func:`yaw_from_xyzw` returns psi bit for bit.

    (0, 0, sin(psi/2), cos(psi/2)), with z moved by a few ulps if needed: the lock-step graph must
    hand the yaw setpoint to the attitude stage exactly as the batch runner does (a 1e-17 change
    of psi_sp is enough to shift the contact interval by a sample). The quaternion stays unit to
    1e-15.
    """
    psi = float(psi)
    h = 0.5 * psi
    z, w = math.sin(h), math.cos(h)
    if 2.0 * math.atan2(z, w) != psi:
        for direction in (math.inf, -math.inf):
            zz = z
            for _ in range(16):
                zz = math.nextafter(zz, direction)
                if 2.0 * math.atan2(zz, w) == psi:
                    return 0.0, 0.0, zz, w
    return 0.0, 0.0, z, w


def yaw_from_xyzw(x: float, y: float, z: float, w: float) -> float:
    """ZYX yaw of a quaternion (x, y, z, w): 2 atan2(z, w) for a pure yaw (x = y = 0), else
    atan2(2(wz + xy), 1 - 2(y^2 + z^2))."""
    if x == 0.0 and y == 0.0:
        return 2.0 * math.atan2(z, w)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose4_msg(t_ns: int, q4, msg: PoseStamped | None = None) -> PoseStamped:
    """PoseStamped in ``ned`` of [x, y, z, psi]: position and a pure-yaw orientation."""
    if msg is None:
        msg = PoseStamped()
        msg.header.frame_id = topics.FRAME_NED
    stamp(t_ns, msg.header.stamp)
    _set3(msg.pose.position, q4)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = yaw_quat_xyzw(q4[3])
    return msg


def pose4_arrays(msg: PoseStamped):
    """(t_ns, [x, y, z, psi])."""
    p, o = msg.pose.position, msg.pose.orientation
    return stamp_ns(msg.header.stamp), np.array((p.x, p.y, p.z, yaw_from_xyzw(o.x, o.y, o.z, o.w)))


def twist4_msg(t_ns: int, q4_dot, msg: TwistStamped | None = None) -> TwistStamped:
    """TwistStamped in ``ned``: linear = (x', y', z'), angular.z = psi' (angular.x, .y = 0)."""
    if msg is None:
        msg = TwistStamped()
        msg.header.frame_id = topics.FRAME_NED
    stamp(t_ns, msg.header.stamp)
    _set3(msg.twist.linear, q4_dot)
    msg.twist.angular.z = float(q4_dot[3])
    return msg


def twist4_arrays(msg: TwistStamped):
    lin = msg.twist.linear
    return stamp_ns(msg.header.stamp), np.array((lin.x, lin.y, lin.z, msg.twist.angular.z))


def accel4_msg(t_ns: int, q4_ddot, msg: AccelStamped | None = None) -> AccelStamped:
    """AccelStamped in ``ned``: linear = (x'', y'', z''), angular.z = psi''."""
    if msg is None:
        msg = AccelStamped()
        msg.header.frame_id = topics.FRAME_NED
    stamp(t_ns, msg.header.stamp)
    _set3(msg.accel.linear, q4_ddot)
    msg.accel.angular.z = float(q4_ddot[3])
    return msg


def accel4_arrays(msg: AccelStamped):
    lin = msg.accel.linear
    return stamp_ns(msg.header.stamp), np.array((lin.x, lin.y, lin.z, msg.accel.angular.z))


def accel3_msg(t_ns: int, a_n, msg: AccelStamped | None = None) -> AccelStamped:
    """AccelStamped in ``ned`` of the acceleration command a_cmd (Sec. 3.3); angular = 0."""
    if msg is None:
        msg = AccelStamped()
        msg.header.frame_id = topics.FRAME_NED
    stamp(t_ns, msg.header.stamp)
    _set3(msg.accel.linear, a_n)
    return msg


def accel3_arrays(msg: AccelStamped):
    return stamp_ns(msg.header.stamp), _get3(msg.accel.linear)


# -- beam tip ---------------------------------------------------------------------------------------
def tip_msg(t_ns: int, xi, xi_dot, msg: Odometry | None = None) -> Odometry:
    """Odometry of the beam tip in ``beam_tip0`` (parallel to ned at p_T0): position = xi, twist = xi'."""
    if msg is None:
        msg = Odometry()
        msg.header.frame_id = topics.FRAME_BEAM0
        msg.child_frame_id = topics.FRAME_BEAM_TIP
        msg.pose.pose.orientation.w = 1.0
    stamp(t_ns, msg.header.stamp)
    _set3(msg.pose.pose.position, xi)
    _set3(msg.twist.twist.linear, xi_dot)
    return msg


def tip_arrays(msg: Odometry):
    """(t_ns, xi (3,), xi_dot (3,))."""
    return stamp_ns(msg.header.stamp), _get3(msg.pose.pose.position), _get3(msg.twist.twist.linear)


# -- labelled arrays (internal states) ----------------------------------------------------------------
def labelled_msg(labels, values, msg: Float64MultiArray | None = None) -> Float64MultiArray:
    """Float64MultiArray whose one dimension's label lists the comma-separated element names.

    By ftx8 convention the first element is ``t`` (s), since std_msgs arrays carry no header.
    """
    labels = tuple(labels)
    if msg is None:
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=",".join(labels), size=len(labels),
                                              stride=len(labels))]
    values = np.asarray(values, dtype=float)
    if values.shape != (len(labels),):
        raise ValueError(f"labelled_msg: {len(labels)} labels but values of shape {values.shape}")
    msg.data = values
    return msg


def labelled_arrays(msg: Float64MultiArray):
    """(labels tuple, values (n,)) of a labelled Float64MultiArray."""
    labels = tuple(msg.layout.dim[0].label.split(",")) if msg.layout.dim else ()
    values = np.array(msg.data, dtype=float)
    if len(labels) != values.size:
        raise ValueError(f"labelled array: {len(labels)} labels for {values.size} values")
    return labels, values


def labelled_dict(msg: Float64MultiArray) -> dict:
    labels, values = labelled_arrays(msg)
    return dict(zip(labels, values.tolist()))


_NAME_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def named_fields(labels, values) -> dict:
    """The elements of a labelled array as named fields: ``K_q1[0..3]`` -> ``{"K_q1": [4 values]}``,
    ``e_m[i][j]`` -> nested lists, ``alloc.w_cmd[k]`` -> ``{"alloc": {"w_cmd": [...]}}``; scalars
    stay scalars. What echo.py ``--field K_q1``, plot.py and the Foxglove named-state channels
    show. A label that is not ``name[.name][i]...`` (or a name given twice) is a ``ValueError``."""
    out: dict = {}
    for label, v in zip(labels, values):
        keys: list = []
        for part in label.split("."):
            m = _NAME_PART.match(part)
            if not m:
                raise ValueError(f"labelled array: element name {label!r} is not name[.name][i]...")
            keys.append(m.group(1))
            keys += [int(i) for i in re.findall(r"\d+", m.group(2))]
        node = out
        for key, nxt in zip(keys[:-1], keys[1:]):
            child = [] if isinstance(nxt, int) else {}
            if isinstance(key, int):
                while len(node) <= key:
                    node.append(None)
                if node[key] is None:
                    node[key] = child
                node = node[key]
            else:
                node = node.setdefault(key, child)
        last = keys[-1]
        if isinstance(last, int):
            while len(node) <= last:
                node.append(None)
            if node[last] is not None:
                raise ValueError(f"labelled array: element {label!r} given twice")
            node[last] = float(v)
        else:
            if last in node:
                raise ValueError(f"labelled array: element {label!r} given twice")
            node[last] = float(v)
    return out


# -- CDR fast path ------------------------------------------------------------------------------------
# rclpy builds a Python object tree for every message it delivers (an Odometry costs about 110 us to
# deserialise, three times per step) and converts every published object field by field. The
# per-step topics therefore travel as raw CDR bytes (``create_subscription(..., raw=True)`` and
# ``Publisher.publish(bytes)``), encoded and decoded here with ``struct``: the same bytes on the wire,
# so any ROS tool still reads them as the standard types. Layout: XCDR1 little-endian (encapsulation
# 00 01 00 00), each primitive aligned to its size relative to the end of the 4-byte encapsulation.
# Decoders accept any frame id / name lengths (a foreign publisher's message) and raise
# ``ValueError`` on truncated data; they never check values (that is ``timing.InputGuard``'s job).
import struct as _struct

__all__ += ["CdrError", "clock_cdr", "odom_cdr", "odom_from_cdr", "rotor_cdr", "rotor_from_cdr",
            "wrench_cdr", "wrench4_from_cdr", "pose4_cdr", "pose4_from_cdr", "accel3_cdr",
            "accel3_from_cdr", "LabelledCdr", "stamp_from_cdr"]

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


@_decoder
def _accel3_from_cdr(b: bytes):
    """(t_ns, (a_x, a_y, a_z)) of a raw AccelStamped (linear part)."""
    t_ns, v = _six_after_header(b)
    return t_ns, v[:3]


accel3_from_cdr = _accel3_from_cdr


class LabelledCdr:
    """Labelled std_msgs/Float64MultiArray (see :func:`labelled_msg`) with a fixed label list, as CDR:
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

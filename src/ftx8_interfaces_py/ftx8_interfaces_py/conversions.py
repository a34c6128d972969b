"""Message <-> numpy conversions for every ftx8 topic, in one tested place.

Conventions (see ``topics``): positions/velocities in SI units; quaternions inside ftx8 are
(w, x, y, z) Hamilton, rotating F_b vectors into F_n (R_b^n); ROS messages store (x, y, z, w). The
4-channel quantities of the admittance (x, y, z, psi; paper Sec. 3) travel as Pose (position + a
pure-yaw quaternion), Twist/Accel (linear + angular.z). Time stamps are integer nanoseconds of sim
time (lock-step) or of the node clock (free-running).

The raw-CDR codecs of the per-step topics (the same bytes, built with ``struct``) are in ``cdr``;
yaw <-> quaternion in ``quaternion``.

Every ``*_arrays``/reader function returns float64 numpy arrays and never checks ranges: checking is
the receiving node's job (``timing.InputGuard``). Writers accept an existing message to refill in
place (no allocation per step).
"""
from __future__ import annotations

import re

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension

from . import topics
from .cdr import NS
from .quaternion import yaw_from_xyzw, yaw_quat_xyzw

__all__ = [
    "NS", "stamp", "stamp_ns", "clock_msg", "run_start_msg", "run_start_of", "odom_msg", "odom_arrays", "rotor_msg", "rotor_arrays",
    "wrench_msg", "wrench_arrays", "pose4_msg", "pose4_arrays", "twist4_msg", "twist4_arrays",
    "accel4_msg", "accel4_arrays", "accel3_msg", "accel3_arrays",
    "labelled_msg", "labelled_arrays", "labelled_dict", "named_fields", "NamedFields", "tip_msg", "tip_arrays",
]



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


def run_start_msg(t_ns: int, by: str) -> Header:
    """``/ftx8/run/start`` (std_msgs/Header): the run's t = 0 at ``t_ns``, announced by node ``by``."""
    msg = Header(frame_id=str(by))
    stamp(t_ns, msg.stamp)
    return msg


def run_start_of(msg: Header) -> tuple[int, str]:
    """(t_ns, announcing node) of a ``/ftx8/run/start`` message."""
    return stamp_ns(msg.stamp), msg.frame_id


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


def _name_keys(label: str) -> tuple:
    keys: list = []
    for part in label.split("."):
        m = _NAME_PART.match(part)
        if not m:
            raise ValueError(f"labelled array: element name {label!r} is not name[.name][i]...")
        keys.append(m.group(1))
        keys += [int(i) for i in re.findall(r"\d+", m.group(2))]
    return tuple(keys)


class NamedFields:
    """:func:`named_fields` for one fixed label list, its parsing done once (the live view and the
    recorder's ``--scene`` tap name every state message)."""

    def __init__(self, labels):
        self.labels = tuple(labels)
        self.paths = [_name_keys(lab) for lab in self.labels]
        seen = set()
        for lab, path in zip(self.labels, self.paths):
            if path in seen:
                raise ValueError(f"labelled array: element {lab!r} given twice")
            seen.add(path)
        # the plan: the nested dicts / lists of the result with each leaf the index of its value
        self._plan = self._build(range(len(self.labels)), leaf=int)
        if any(v is None for v in _leaves(self._plan)):
            raise ValueError(f"labelled array: indices missing in {self.labels}")

    def _build(self, values, leaf=float):
        out: dict = {}
        for keys, v in zip(self.paths, values):
            node = out
            for key, nxt in zip(keys[:-1], keys[1:]):
                if isinstance(key, int):
                    while len(node) <= key:
                        node.append(None)
                    if node[key] is None:
                        node[key] = [] if isinstance(nxt, int) else {}
                    node = node[key]
                else:
                    if key not in node:
                        node[key] = [] if isinstance(nxt, int) else {}
                    node = node[key]
            last = keys[-1]
            if isinstance(last, int):
                while len(node) <= last:
                    node.append(None)
            node[last] = leaf(v)
        return out

    def __call__(self, values) -> dict:
        if len(values) != len(self.labels):
            raise ValueError(f"labelled array: {len(self.labels)} labels for {len(values)} values")
        return _fill(self._plan, [float(v) for v in values])


def _leaves(plan):
    if isinstance(plan, dict):
        return [x for v in plan.values() for x in _leaves(v)]
    if isinstance(plan, list):
        return [x for v in plan for x in _leaves(v)]
    return [plan]


def _fill(plan, values):
    if isinstance(plan, dict):
        return {k: (values[v] if type(v) is int else _fill(v, values)) for k, v in plan.items()}
    return [values[v] if type(v) is int else _fill(v, values) for v in plan]


def named_fields(labels, values) -> dict:
    """The elements of a labelled array as named fields: ``K_q1[0..3]`` -> ``{"K_q1": [4 values]}``,
    ``e_m[i][j]`` -> nested lists, ``alloc.w_cmd[k]`` -> ``{"alloc": {"w_cmd": [...]}}``; scalars
    stay scalars. What echo.py ``--field K_q1``, plot.py and the Foxglove named-state channels
    show. A label that is not ``name[.name][i]...`` (or a name given twice) is a ``ValueError``."""
    return NamedFields(labels)(values)



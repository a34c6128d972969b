"""Topic names, frame ids, node names and message types of the ftx8 node graph: the one place.

Everything that publishes or subscribes imports the names from here (never hard-codes them). The
table in ``docs/topics.md`` documents each topic: type, frame, units, rate, publisher, subscribers.

Frames
------
* ``ned``            inertial F_n, North-East-Down (paper Sec. 2), origin at p_n(0) = 0.
* ``base_link_frd``  body F_b, Forward-Right-Down at the centre of mass (paper Sec. 2).
* ``beam_tip0``      parallel to ``ned`` at the undeformed beam tip p_T0,n; the beam tip's
                     pose in it is the deformation xi (paper Sec. 4).
"""
from __future__ import annotations

__all__ = [
    "FRAME_NED", "FRAME_BODY", "FRAME_BEAM0", "FRAME_BEAM_TIP", "ROTOR_NAMES",
    "CLOCK", "ODOM", "ROTOR_SPEED", "ROTOR_CMD", "CONTACT_FORCE", "CONTACT_WRENCH_BODY",
    "CONTACT_STATE", "BEAM_TIP", "WRENCH_ESTIMATE", "REFERENCE_POSE", "REFERENCE_TWIST",
    "REFERENCE_ACCEL", "SETPOINT_POSE", "SETPOINT_TWIST", "SETPOINT_ACCEL", "ACCEL_CMD",
    "OBSERVER_STATE", "ADMITTANCE_STATE", "POSITION_STATE", "ATTITUDE_STATE", "SIM_STATUS", "BRIDGE_STATUS", "BRIDGE_ARM",
    "NODE_SIM", "NODE_OBSERVER", "NODE_ADMITTANCE", "NODE_POSITION", "NODE_ATTITUDE", "NODE_BRIDGE", "NODE_STANDIN_BRIDGE",
    "CONTROL_NODES", "LOCKSTEP_CHAIN", "GRAPH_SUBSCRIBERS", "LAYOUTS", "IN_ONE_PROCESS", "graph_subscribers", "TOPIC_TYPES", "ALL_TOPICS",
    "RECORD_PROGRESS", "STAMPED_TOPICS", "NAMESPACE", "relative", "in_namespace", "canonical",
]

# -- frames ------------------------------------------------------------------------------------
FRAME_NED = "ned"
FRAME_BODY = "base_link_frd"
FRAME_BEAM0 = "beam_tip0"
FRAME_BEAM_TIP = "beam_tip"
#: JointState names of the 8 rotors, in the numbering of ftx8_control.vehicle (paper Lambda columns)
ROTOR_NAMES = tuple(f"rotor_{i}" for i in range(1, 9))

# -- topics ------------------------------------------------------------------------------------
CLOCK = "/clock"
# simulator (or hardware bridge) -> controllers
ODOM = "/ftx8/odom"                          # p_n, q (F_b -> F_n), v_b, omega_b
ROTOR_SPEED = "/ftx8/rotor_speed"            # actual rotor speeds w (8), rad/s
# controllers -> simulator (or hardware bridge)
ROTOR_CMD = "/ftx8/rotor_cmd"                # commanded rotor speeds w_cmd (8), rad/s
# simulator ground truth (not used by the controllers)
CONTACT_FORCE = "/ftx8/contact/force"        # f_T,n on the beam tip, eq. (9)
CONTACT_WRENCH_BODY = "/ftx8/contact/wrench_body"  # w_e,b on the vehicle (Sec. 4)
CONTACT_STATE = "/ftx8/contact/state"        # s, s_dot, delta, delta_dot, a_n
BEAM_TIP = "/ftx8/beam/tip"                  # xi, xi_dot
SIM_STATUS = "/ftx8/sim/status"              # step index, real-time factor, done flag
#: std_msgs/Header, once per run, reliable + transient local (qos.LATCHED): stamp = the wall time of
#: the run's t = 0, frame_id = the node that started it. Free-running, the simulator (or a bridge)
#: starts the run when the chain first answers, the admittance's reference r_q(t) runs from it
RUN_START = "/ftx8/run/start"
# hardware-bridge template (ftx8_control/nodes/bridge_template.py)
BRIDGE_STATUS = "/ftx8/bridge/status"        # state, armed, writes, rejected commands/samples, losses
BRIDGE_ARM = "/ftx8/bridge/arm"              # std_msgs/Bool: arm (true) / disarm (false) request
# controller chain
WRENCH_ESTIMATE = "/ftx8/wrench_estimate"    # w_hat_e,n: force (3) and torque.z = m_psi
REFERENCE_POSE = "/ftx8/reference/pose"      # r_q: position and yaw
REFERENCE_TWIST = "/ftx8/reference/twist"    # r_q'
REFERENCE_ACCEL = "/ftx8/reference/accel"    # r_q''
SETPOINT_POSE = "/ftx8/setpoint/pose"        # q_sp
SETPOINT_TWIST = "/ftx8/setpoint/twist"      # q_sp'
SETPOINT_ACCEL = "/ftx8/setpoint/accel"      # q_sp''
ACCEL_CMD = "/ftx8/accel_cmd"                # a_cmd (F_n), Sec. 3.3
# internal states of each stage (labelled Float64MultiArray, first element t)
OBSERVER_STATE = "/ftx8/observer/state"
ADMITTANCE_STATE = "/ftx8/admittance/state"
POSITION_STATE = "/ftx8/position/state"
ATTITUDE_STATE = "/ftx8/attitude/state"

# -- nodes -------------------------------------------------------------------------------------
NODE_SIM = "ftx8_sim"
NODE_BRIDGE = "ftx8_bridge"          # the hardware-bridge template (ftx8_control.nodes.bridge_template)
NODE_STANDIN_BRIDGE = "ftx8_standin_bridge"   # the stand-in hardware bridge (replaces ftx8_sim)
NODE_OBSERVER = "observer"
NODE_ADMITTANCE = "admittance"
NODE_POSITION = "position"
NODE_ATTITUDE = "attitude"
CONTROL_NODES = (NODE_OBSERVER, NODE_ADMITTANCE, NODE_POSITION, NODE_ATTITUDE)

#: the lock-step data flow of one step, in order: (topic, publishing node). The simulator names the
#: first of these without a message for the current step when it times out.
LOCKSTEP_CHAIN = (
    (WRENCH_ESTIMATE, NODE_OBSERVER),
    (SETPOINT_POSE, NODE_ADMITTANCE),
    (ACCEL_CMD, NODE_POSITION),
    (ROTOR_CMD, NODE_ATTITUDE),
)

#: subscribers each lock-step topic has inside the full graph (simulator + four controllers), before
#: any recorder or tool; a topic not listed has none. The simulator waits for these before step 0.
GRAPH_SUBSCRIBERS = {
    ODOM: 3,            # observer, position, attitude
    ROTOR_SPEED: 2,     # observer, position (regressor f_b)
    WRENCH_ESTIMATE: 1,  # admittance
    SETPOINT_POSE: 3,   # position, attitude (yaw), simulator (metrics)
    ACCEL_CMD: 1,       # attitude
    ROTOR_CMD: 1,       # simulator
}

#: process layouts of the graph (``launch.py --layout``)
LAYOUTS = ("per-node", "controllers", "single")
#: DDS subscribers of each control topic when the four controllers share one process (layouts
#: ``controllers`` and ``single``, ftx8_interfaces_py.runtime.localbus): the chain's inner topics go
#: in-process (the simulator's setpoint reader stays), odometry and rotor speeds are read once
IN_ONE_PROCESS = {ODOM: 1, ROTOR_SPEED: 1, WRENCH_ESTIMATE: 0, SETPOINT_POSE: 1, ACCEL_CMD: 0, ROTOR_CMD: 1}


#: ... and with the simulator in that process too (layout ``single``): every control topic is read
#: in-process, none by a DDS subscriber of the graph (recorders and echo still subscribe over DDS)
IN_SINGLE_PROCESS = {tp: 0 for tp in GRAPH_SUBSCRIBERS}


def graph_subscribers(layout: str = "per-node") -> dict:
    """GRAPH_SUBSCRIBERS as DDS sees them in ``layout``."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout {layout!r} is not one of {LAYOUTS}")
    return dict({"per-node": GRAPH_SUBSCRIBERS, "controllers": IN_ONE_PROCESS, "single": IN_SINGLE_PROCESS}[layout])


#: topic -> "pkg/msg/Type" (standard common_interfaces types only)
TOPIC_TYPES = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    ODOM: "nav_msgs/msg/Odometry",
    ROTOR_SPEED: "sensor_msgs/msg/JointState",
    ROTOR_CMD: "sensor_msgs/msg/JointState",
    CONTACT_FORCE: "geometry_msgs/msg/WrenchStamped",
    CONTACT_WRENCH_BODY: "geometry_msgs/msg/WrenchStamped",
    CONTACT_STATE: "std_msgs/msg/Float64MultiArray",
    BEAM_TIP: "nav_msgs/msg/Odometry",
    SIM_STATUS: "std_msgs/msg/Float64MultiArray",
    RUN_START: "std_msgs/msg/Header",
    WRENCH_ESTIMATE: "geometry_msgs/msg/WrenchStamped",
    REFERENCE_POSE: "geometry_msgs/msg/PoseStamped",
    REFERENCE_TWIST: "geometry_msgs/msg/TwistStamped",
    REFERENCE_ACCEL: "geometry_msgs/msg/AccelStamped",
    SETPOINT_POSE: "geometry_msgs/msg/PoseStamped",
    SETPOINT_TWIST: "geometry_msgs/msg/TwistStamped",
    SETPOINT_ACCEL: "geometry_msgs/msg/AccelStamped",
    ACCEL_CMD: "geometry_msgs/msg/AccelStamped",
    OBSERVER_STATE: "std_msgs/msg/Float64MultiArray",
    ADMITTANCE_STATE: "std_msgs/msg/Float64MultiArray",
    POSITION_STATE: "std_msgs/msg/Float64MultiArray",
    ATTITUDE_STATE: "std_msgs/msg/Float64MultiArray",
}
ALL_TOPICS = tuple(TOPIC_TYPES)

#: the graph's topics whose CDR starts with a time stamp (std_msgs/Header first, or Clock)
STAMPED_TOPICS = tuple(t for t, ty in TOPIC_TYPES.items() if ty != "std_msgs/msg/Float64MultiArray")
#: published once per run (latched), not per step: no recorder's progress waits on them
ONCE_TOPICS = (RUN_START,)

#: published by ``record.py --progress`` (launch.py --record), rosgraph_msgs/msg/Clock: the oldest of
#: the newest stamps the recorder has written on each of STAMPED_TOPICS. In lock-step the simulator
#: holds the next step while the recorder is more than ``recorder_max_lag`` steps behind, so a
#: recorder that cannot keep up slows the run instead of losing messages. Not part of ALL_TOPICS
#: (not recorded; a flow-control signal, not data).
RECORD_PROGRESS = "/ftx8/record/progress"


# -- namespaces --------------------------------------------------------------------------------
#: the graph's default namespace (``launch.py --namespace``, default ftx8). The names above are the
#: graph's topics resolved in it; the nodes use them relative (:func:`relative`), so ``--ros-args -r
#: __ns:=/uav1`` (``launch.py --namespace uav1``) moves the whole graph. /clock stays global. A node
#: started without ``__ns`` is in ``/``: give it ``-r __ns:=/ftx8`` to join the default graph.
NAMESPACE = "/ftx8"


def relative(name: str) -> str:
    """The name a node creates its publisher or subscription with: ``/ftx8/odom`` -> ``odom``,
    resolved by ROS in the node's namespace; any other name (``/clock``, relative ones) unchanged."""
    prefix = NAMESPACE + "/"
    return name[len(prefix):] if name.startswith(prefix) else name


def in_namespace(name: str, namespace: str = NAMESPACE) -> str:
    """``name`` (one of the names above, or relative, e.g. ``odom``) resolved in ``namespace``
    (``uav1`` or ``/uav1``): ``/uav1/odom``. Other absolute names (``/clock``) are unchanged."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    rel = relative(name)
    return rel if rel.startswith("/") else f"{ns}/{rel}"


def canonical(name: str, namespace: str) -> str:
    """Inverse of :func:`in_namespace`: a name resolved in ``namespace`` as the graph's default
    name above (``/uav1/odom`` in ``/uav1`` -> ``/ftx8/odom``), the key of TOPIC_TYPES etc."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    if ns and name.startswith(ns + "/"):
        return f"{NAMESPACE}/{name[len(ns) + 1:]}"
    if not ns and name.startswith("/") and f"{NAMESPACE}{name}" in TOPIC_TYPES:
        return f"{NAMESPACE}{name}"
    return name

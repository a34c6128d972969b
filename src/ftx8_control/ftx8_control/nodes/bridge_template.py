"""Hardware-bridge template ``ftx8_bridge``: a small free-running node between the controllers and a vehicle.

Installable with ``ftx8_interfaces_py`` and ``ftx8_control`` alone (no simulator). The vehicle I/O is
one plug, a :class:`ftx8_control.bridge.VehicleIO` subclass named by the run parameter
``vehicle_io`` (``package.module:Class``, constructed with this node's loaded ``VehicleParams``
and the node itself); the decisions (safe start, arm/disarm, command checks, loss of command) are
``ftx8_control.bridge.BridgeCore``, described there. This shell only does the ROS side of the
contract (docs/hardware_bridge.md):

* publishes, every sensor period ``1 / rate_hz`` (wall clock), ``odom`` (nav_msgs/Odometry,
  header ``ned``, child ``base_link_frd``: p_n, q body->NED, v_b, omega_b in FRD) and
  ``rotor_speed`` (sensor_msgs/JointState, rotor_1..8, rad/s), CONTROL QoS, stamped with the
  sample's time (the node's clock), never /clock;
* takes ``rotor_cmd`` (JointState, 8 speeds rad/s, same numbering), every message through
  ``BridgeCore.command`` (checks: finite, 8 values, within [0, w_max] of vehicle.yaml, stamp
  order and age);
* ``bridge/arm`` (std_msgs/Bool) requests arm / disarm; ``arm_on_start`` arms as soon as every
  input is good (simulation, bench tests);
* ``bridge/status`` (labelled Float64MultiArray, 10 Hz): state, armed, writes, rejections, losses;
* ``run/start`` (std_msgs/Header, latched: reliable, transient local), once, at the first arming:
  the run's t = 0, from which the admittance's reference r_q(t) runs.

Start it like a controller node, e.g. ``python -m ftx8_control.nodes.bridge_template --ros-args
-r __ns:=/ftx8 -p vehicle_io:=my_pkg.my_io:MyVehicleIO``. ``ftx8_sim.nodes.plant_io:PlantIO`` is
a plug that flies the simulator's plant (``test/graph/test_bridge_template_flight.py``).
"""
from __future__ import annotations

import importlib
import os
import sys
import time
from pathlib import Path

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, Header

from ftx8_interfaces_py import conversions as cv

from ftx8_interfaces_py import cdr
from ftx8_interfaces_py import qos, topics
from ftx8_interfaces_py.config import ConfigError, default_config_dir, load_section
from ftx8_interfaces_py.runtime.node import RecordableNode, guarded, wall_clock
from ftx8_interfaces_py.runtime.params import declare_run_params
from ftx8_interfaces_py.runtime.executor import run_nodes
from ftx8_interfaces_py.runtime.transport import default_profile_dir, nonblocking_env

from ..bridge import BridgeCore, VehicleIO
from ..vehicle import VehicleParams

__all__ = ["BridgeTemplateNode", "STATUS_LABELS", "load_plug", "main"]

STATUS_LABELS = ("t", "state", "armed", "writes", "cmd_rejected", "sample_rejected", "lost_events", "stalls")
STATUS_S = 0.1
BRIDGE_EXTRA = {
    "vehicle_io": ("", "the plug: package.module:Class, a ftx8_control.bridge.VehicleIO subclass", None),
    "arm_on_start": (False, "arm as soon as every input is good (else wait for bridge/arm = true)", None),
    "min_good_cmds": (3, "consecutive good rotor commands before the bridge is ready", (1, 10000)),
}


def load_plug(spec: str):
    """The VehicleIO class named ``package.module:Class`` (ConfigError naming the spec otherwise)."""
    mod, _, cls = spec.partition(":")
    if not mod or not cls:
        raise ConfigError(f"vehicle_io = {spec!r}: expected package.module:Class")
    try:
        c = getattr(importlib.import_module(mod), cls)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"vehicle_io = {spec!r}: {exc}") from None
    if not (isinstance(c, type) and issubclass(c, VehicleIO)):
        raise ConfigError(f"vehicle_io = {spec!r} is not a ftx8_control.bridge.VehicleIO subclass")
    return c


class BridgeTemplateNode(RecordableNode, Node):
    @classmethod
    def extra_run_params(cls) -> dict:
        """Run parameters of this node besides ``RUN_PARAMS`` (read by ``declare_run_params``)."""
        return BRIDGE_EXTRA

    def __init__(self, io: VehicleIO | None = None, name: str = topics.NODE_BRIDGE, **kw):
        super().__init__(name, **kw)
        self.stop_code = None
        self.rp = rp = declare_run_params(self)
        cfg = Path(rp["config_dir"]) if rp["config_dir"] else default_config_dir("ftx8_control")
        self.vehicle = load_section(cfg / "vehicle.yaml", VehicleParams, "vehicle")
        if io is None:
            if not rp["vehicle_io"]:
                raise ConfigError(f"node {self.get_name()}: run parameter vehicle_io is empty: name the "
                                  "plug (package.module:Class, a ftx8_control.bridge.VehicleIO)")
            io = load_plug(rp["vehicle_io"])(self.vehicle, self)
        self.io = io
        log = self.get_logger()
        self.core = BridgeCore(io, self.vehicle.w_max, hold_s=rp["hold_s"], max_age_s=rp["max_age_s"],
                               min_good=rp["min_good_cmds"], arm_on_start=rp["arm_on_start"],
                               log=log.warn)
        self.pub_odom = self.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        self.pub_w = self.create_publisher(JointState, topics.ROTOR_SPEED, qos.CONTROL)
        self.pub_status = self.create_publisher(Float64MultiArray, topics.BRIDGE_STATUS, qos.TELEMETRY)
        self.pub_start = self.create_publisher(Header, topics.RUN_START, qos.LATCHED)
        self.start_sent = False
        # reliable keep-last 20: the bridge judges (and counts, in bridge/status) every command it is
        # sent; a command older than max_age_s is rejected by the age check anyway
        self.create_subscription(JointState, topics.ROTOR_CMD, guarded(self, self._on_cmd), qos.CONTROL, raw=True)
        self.create_subscription(Bool, topics.BRIDGE_ARM, guarded(self, self._on_arm),
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        wall = wall_clock()
        self.create_timer(1.0 / rp["rate_hz"], guarded(self, self._tick), clock=wall)
        self.create_timer(STATUS_S, guarded(self, self._status), clock=wall)
        self.m_status = None
        self.t0 = time.monotonic()
        log.info(f"bridge template: plug {type(io).__name__}, {rp['rate_hz']:.0f} Hz, w_max "
                 f"{self.vehicle.w_max} rad/s, arm_on_start {rp['arm_on_start']}")

    def _on_cmd(self, data):
        try:
            t_ns, w = cdr.rotor_from_cdr(data)
        except cdr.CdrError as exc:
            self.core.guard.reject(str(exc))
            self.core.good_run = 0
            return
        self.core.command(t_ns, w, time.time_ns())

    def _on_arm(self, msg):
        self.core.request_arm(bool(msg.data))

    def _tick(self):
        now = time.time_ns()  # the node's ROS clock without sim time (system clock)
        s = self.core.tick(now)
        if self.core.armed_ns is not None and not self.start_sent:
            self.start_sent = True
            self.pub_start.publish(cv.run_start_msg(self.core.armed_ns, self.get_name()))
        if s is None:
            return
        t = now if s.t_ns is None else int(s.t_ns)
        self.pub_odom.publish(cdr.odom_cdr(t, list(map(float, s.p_n)), list(map(float, s.q)),
                                          list(map(float, s.v_b)), list(map(float, s.omega_b))))
        self.pub_w.publish(cdr.rotor_cdr(t, list(map(float, s.w))))

    def _status(self):
        st = self.core.status()
        self.m_status = cv.labelled_msg(STATUS_LABELS, [time.monotonic() - self.t0, *st.values()], self.m_status)
        self.pub_status.publish(self.m_status)


def main(args=None) -> None:
    # a bridge never waits for a reader: UDP only on this host with non-blocking sends, unless the user
    # named a Fast DDS profiles file of their own (ftx8_interfaces_py.runtime.transport)
    os.environ.update(nonblocking_env(os.environ, default_profile_dir()))
    sys.exit(run_nodes([BridgeTemplateNode], args=args))


if __name__ == "__main__":
    main()

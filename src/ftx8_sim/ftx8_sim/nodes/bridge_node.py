"""Stand-in hardware bridge ``ftx8_standin_bridge``: fulfils the simulator's contract with latency and noise.

It proves the hardware-bridge boundary (docs/hardware_bridge.md): the same topics, types, frames,
QoS and lock-step timing as ``ftx8_sim``, but the measurement it publishes at t_k is the plant state
of ``latency_steps`` steps earlier plus Gaussian noise (seeded, so runs repeat): position
``noise_p`` m, velocity ``noise_v`` m/s, body rates ``noise_omega`` rad/s, rotor speeds
``noise_w`` rad/s. The noise and the delay are the simulator's sensor model (``ftx8_sim.sensor``,
the one the batch runner uses), switched on with these run parameters instead of sim.yaml's
``sensor`` section. The controller nodes run unchanged against it.
"""
from __future__ import annotations

import dataclasses
import sys

import numpy as np
from rclpy.serialization import serialize_message

from ftx8_interfaces_py import conversions as cv
from ftx8_interfaces_py import topics
from ftx8_interfaces_py.config import ConfigError, with_overrides
from ftx8_interfaces_py.runtime.executor import run_nodes
from ftx8_interfaces_py.runtime.steppolicy import FreePolicy
from ftx8_sim.nodes.sim_node import SimNode

FAULTS = ("none", "latency", "nan", "drop", "frame")
FAULT_LATENCY_S = 0.015   # s: above the contract's 5 ms median age, below the controllers' 20 ms max_age_s
FAULT_NAN_EVERY = 20
FAULT_DROP_KEEP = 3
BRIDGE_EXTRA = {
    "latency_steps": (3, "steps of measurement delay (1 step = dt)", (0, 100)),
    "noise_p": (1e-3, "m, position noise standard deviation", (0.0, 1.0)),
    "noise_v": (5e-3, "m/s, velocity noise standard deviation", (0.0, 10.0)),
    "noise_omega": (5e-3, "rad/s, body-rate noise standard deviation", (0.0, 10.0)),
    "noise_w": (2.0, "rad/s, rotor-speed noise standard deviation", (0.0, 100.0)),
    "seed": (1, "noise seed", (0, 2 ** 31 - 1)),
    "fault": ("none", "free-running: a contract violation to show scripts/check_bridge.py (latency: "
                      "measurement stamps FAULT_LATENCY_S older than the sample; nan: every FAULT_NAN_EVERY-th "
                      "odometry with a NaN velocity; drop: only one sample in FAULT_DROP_KEEP published; frame: "
                      "odometry in ROS's map/base_link frame names instead of ned/base_link_frd)", FAULTS),
}


class BridgeNode(SimNode):
    @classmethod
    def extra_run_params(cls) -> dict:
        """The simulator's run parameters and the bridge's (``BRIDGE_EXTRA``)."""
        return {**super().extra_run_params(), **BRIDGE_EXTRA}

    def __init__(self, name: str = topics.NODE_STANDIN_BRIDGE, **kw):
        super().__init__(name, **kw)
        self.fault = self.rp["fault"]
        if self.fault != "none" and self.policy.mode != FreePolicy.mode:
            raise ConfigError(f"node {self.get_name()}: fault = {self.fault!r} needs mode free "
                              "(a lock-step bridge publishes on the simulator's steps)")
        self.n_meas = 0
        self.m_fault = None
        self.get_logger().info(f"stand-in bridge: latency {self.rp['latency_steps']} steps, noise "
                               f"p {self.rp['noise_p']} m, v {self.rp['noise_v']} m/s, fault {self.fault}")

    # -- injected faults (free-running only; run parameter fault) ------------------------------------
    def publish_step(self):
        self.n_meas += 1
        if self.fault == "drop" and self.n_meas % FAULT_DROP_KEEP:
            pubs = self.pubs.odom, self.pubs.w
            self.pubs.odom = self.pubs.w = _Mute()
            try:
                super().publish_step()
            finally:
                self.pubs.odom, self.pubs.w = pubs
            return
        super().publish_step()

    def odom_bytes(self, t_ns, x) -> bytes:
        if self.fault == "latency":
            t_ns -= int(FAULT_LATENCY_S * 1e9)
        v = x.v_b.tolist()
        if self.fault == "nan" and self.n_meas % FAULT_NAN_EVERY == 0:
            v[0] = float("nan")
        if self.fault == "frame":
            self.m_fault = cv.odom_msg(t_ns, x.p_n, x.q, v, x.omega_b, self.m_fault)
            self.m_fault.header.frame_id, self.m_fault.child_frame_id = "map", "base_link"
            return serialize_message(self.m_fault)
        return super().odom_bytes(t_ns, dataclasses.replace(x, v_b=np.array(v)) if self.fault == "nan" else x)

    def rotor_bytes(self, t_ns, x) -> bytes:
        if self.fault == "latency":
            t_ns -= int(FAULT_LATENCY_S * 1e9)
        return super().rotor_bytes(t_ns, x)

    def make_sensor_params(self):
        """The sensor model on, with the bridge's run parameters (no bias, no attitude noise)."""
        rp = self.rp
        return with_overrides(super().make_sensor_params(), where=f"{topics.NODE_STANDIN_BRIDGE} run parameters",
                              enabled=True, seed=rp["seed"], latency_steps=rp["latency_steps"],
                              noise_p=rp["noise_p"], noise_v=rp["noise_v"], noise_omega=rp["noise_omega"],
                              noise_w=rp["noise_w"])


class _Mute:
    """A publisher that publishes nothing (the drop fault)."""

    def publish(self, _data) -> None:
        pass


def main(args=None) -> None:
    sys.exit(run_nodes([BridgeNode], args=args))


if __name__ == "__main__":
    main()

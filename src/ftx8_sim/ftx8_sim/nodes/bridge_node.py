"""Stand-in hardware bridge ``ftx8_bridge``: fulfils the simulator's contract with latency and noise.

It proves the hardware-bridge boundary (docs/hardware_bridge.md): the same topics, types, frames,
QoS and lock-step timing as ``ftx8_sim``, but the measurement it publishes at t_k is the plant state
of ``latency_steps`` steps earlier plus Gaussian noise (seeded, so runs repeat): position
``noise_p`` m, velocity ``noise_v`` m/s, body rates ``noise_omega`` rad/s, rotor speeds
``noise_w`` rad/s. The controller nodes run unchanged against it.
"""
from __future__ import annotations

import collections
import dataclasses
import sys

import numpy as np

from ftx8_interfaces_py import conversions as cv
from ftx8_interfaces_py import topics
from ftx8_sim.nodes.common import run_nodes
from ftx8_sim.nodes import sim_node

BRIDGE_EXTRA = {
    "latency_steps": (3, "steps of measurement delay (1 step = dt)", (0, 100)),
    "noise_p": (1e-3, "m, position noise standard deviation", (0.0, 1.0)),
    "noise_v": (5e-3, "m/s, velocity noise standard deviation", (0.0, 10.0)),
    "noise_omega": (5e-3, "rad/s, body-rate noise standard deviation", (0.0, 10.0)),
    "noise_w": (2.0, "rad/s, rotor-speed noise standard deviation", (0.0, 100.0)),
    "seed": (1, "noise seed", (0, 2 ** 31 - 1)),
}


class BridgeNode(sim_node.SimNode):
    def __init__(self, name: str = topics.NODE_BRIDGE, **kw):
        saved = dict(sim_node.SIM_EXTRA)
        sim_node.SIM_EXTRA.update(BRIDGE_EXTRA)
        try:
            super().__init__(name, **kw)
        finally:
            sim_node.SIM_EXTRA.clear()
            sim_node.SIM_EXTRA.update(saved)
        self.rng = np.random.default_rng(self.rp["seed"])
        self.hist = collections.deque(maxlen=self.rp["latency_steps"] + 1)
        self.get_logger().info(f"stand-in bridge: latency {self.rp['latency_steps']} steps, noise "
                               f"p {self.rp['noise_p']} m, v {self.rp['noise_v']} m/s")

    def _publish_step(self):
        # the true state is advanced and logged as in the simulator; only the measurement differs
        x = self.x
        t = self.k * self.dt
        if x.t != t:
            self.x = x = dataclasses.replace(x, t=t)
        self.hist.append(x)
        super()._publish_step()

    def odom_bytes(self, t_ns, x) -> bytes:
        old, rp, rng = self.hist[0], self.rp, self.rng
        return cv.odom_cdr(t_ns, (old.p_n + rng.normal(0, rp["noise_p"], 3)).tolist(), old.q.tolist(),
                           (old.v_b + rng.normal(0, rp["noise_v"], 3)).tolist(),
                           (old.omega_b + rng.normal(0, rp["noise_omega"], 3)).tolist())

    def rotor_bytes(self, t_ns, x) -> bytes:
        old = self.hist[0]
        return cv.rotor_cdr(t_ns, np.clip(old.w + self.rng.normal(0, self.rp["noise_w"], 8), 0, None).tolist())


def main(args=None) -> None:
    sys.exit(run_nodes([BridgeNode], args=args))


if __name__ == "__main__":
    main()

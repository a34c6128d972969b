"""Stand-in hardware bridge ``ftx8_bridge``: fulfils the simulator's contract with latency and noise.

It proves the hardware-bridge boundary (docs/hardware_bridge.md): the same topics, types, frames,
QoS and lock-step timing as ``ftx8_sim``, but the measurement it publishes at t_k is the plant state
of ``latency_steps`` steps earlier plus Gaussian noise (seeded, so runs repeat): position
``noise_p`` m, velocity ``noise_v`` m/s, body rates ``noise_omega`` rad/s, rotor speeds
``noise_w`` rad/s. The noise and the delay are the simulator's sensor model (``ftx8_sim.sensor``,
the one the batch runner uses), switched on with these run parameters instead of sim.yaml's
``sensor`` section. The controller nodes run unchanged against it.
"""
from __future__ import annotations

import sys

from ftx8_interfaces_py import topics
from ftx8_interfaces_py.runtime import run_nodes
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
        self.get_logger().info(f"stand-in bridge: latency {self.rp['latency_steps']} steps, noise "
                               f"p {self.rp['noise_p']} m, v {self.rp['noise_v']} m/s")

    def make_sensor_params(self):
        """The sensor model on, with the bridge's run parameters (no bias, no attitude noise)."""
        from ftx8_interfaces_py.config import with_overrides
        rp = self.rp
        return with_overrides(super().make_sensor_params(), where=f"{topics.NODE_BRIDGE} run parameters",
                              enabled=True, seed=rp["seed"], latency_steps=rp["latency_steps"],
                              noise_p=rp["noise_p"], noise_v=rp["noise_v"], noise_omega=rp["noise_omega"],
                              noise_w=rp["noise_w"])


def main(args=None) -> None:
    sys.exit(run_nodes([BridgeNode], args=args))


if __name__ == "__main__":
    main()

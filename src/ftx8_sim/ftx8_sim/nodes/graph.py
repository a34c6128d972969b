"""All five nodes in one process (``launch.py --single-process``), on one EventsExecutor."""
from __future__ import annotations

import sys

from ftx8_interfaces_py.runtime.executor import run_nodes
from ftx8_sim.nodes.bridge_node import BridgeNode
from ftx8_sim.nodes.sim_node import SimNode

from ftx8_control.nodes.stages import NODE_CLASSES


def main(args=None) -> None:
    """All nodes in one process; ``--bridge`` puts the stand-in hardware bridge in place of the sim."""
    plant = BridgeNode if "--bridge" in sys.argv else SimNode
    sys.exit(run_nodes([plant, *NODE_CLASSES.values()], args=args))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Serve a running ftx8 graph to Foxglove live: a Foxglove WebSocket on localhost with every topic,
the 3D scene and the internal states' named fields (``ftx8_sim.nodes.foxglove_node``).

    scripts/foxglove.py --run latest [--port 8765]            # the newest launch.py run
    scripts/foxglove.py [--port 8765] [--namespace ftx8]      # in $ROS_DOMAIN_ID

Open Foxglove, "Open connection" -> "Foxglove WebSocket" -> ws://localhost:8765, and import the
layout config/foxglove_layout.json (interaction-axis position and setpoint, contact force, beam-tip
deformation, adapted parameters, 3D scene). ``launch.py --foxglove [PORT]`` starts the same server
beside its graph. Exit 0 on Ctrl-C / SIGTERM, 2 on bad arguments or a port in use.
"""
import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))

if __name__ != "__main__":
    # Every script runs with scripts/ first on sys.path, so `import foxglove` (the Foxglove SDK, in
    # ftx8_sim.scene and the live node) would find this file: hand the importer the SDK instead.
    import importlib
    _saved = list(sys.path)
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]
    try:
        del sys.modules[__name__]
        sys.modules[__name__] = importlib.import_module("foxglove")
    finally:
        sys.path[:] = _saved
else:
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]
    from ftx8_sim.nodes.foxglove_node import main
    sys.exit(main())

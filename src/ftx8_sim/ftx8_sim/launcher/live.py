"""The launcher's live view (``--foxglove [PORT]``, ``--scene``) and its registration for ``--run latest``."""
from __future__ import annotations

import sys

from ftx8_interfaces_py.runtime.runs import register

from .children import Child


def add_live_args(ap) -> None:
    ap.add_argument("--foxglove", type=int, nargs="?", const=8765, metavar="PORT",
                    help="serve the graph live to Foxglove on ws://127.0.0.1:PORT (default 8765; scripts/foxglove.py)")
    ap.add_argument("--scene", action="store_true",
                    help="with --record: also write the Foxglove 3D scene and the named internal states into the bag")
    ap.add_argument("--record-wall-time", action="store_true",
                    help="with --record in lock-step: log times in wall time (default: sim time, from /clock)")


def live_children(args, env, out, cwd) -> list:
    """The Foxglove server beside the graph (``--foxglove``), started before the nodes."""
    if args.foxglove is None:
        return []
    return [Child("foxglove", ["-m", "ftx8_sim.nodes.foxglove_node", "--port", str(args.foxglove),
                               "--namespace", args.namespace], env, out, cwd)]


def announce_run(args, domain: int):
    """Record the running graph for ``--run latest`` (ftx8_interfaces_py.runtime.runs) and say how to join."""
    path = register(args.run_id, domain, args.namespace, args.record, scenario=args.scenario,
                    controller=args.controller, mode=args.mode)
    if not args.quiet:
        sys.stderr.write(f"ftx8 launch: join this run from another terminal with --run latest (or --run {args.run_id}), "
                         f"e.g. .venv/bin/python scripts/echo.py odom --run latest; or ROS_DOMAIN_ID={domain} "
                         f"and namespace /{args.namespace.strip('/')}\n")
    return path

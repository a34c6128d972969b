"""The processes of a layout and the run file every node reads (``--params-file``)."""
from __future__ import annotations

from pathlib import Path

import yaml

from ftx8_interfaces_py import topics as tp
from ftx8_control.reference import trajectory_section
from ftx8_interfaces_py.config import to_dict
from ftx8_sim.scenario import load_scenario

NODES = (
    (tp.NODE_SIM, ["-m", "ftx8_sim.nodes.sim_node"]),
    (tp.NODE_OBSERVER, ["-m", "ftx8_control.nodes.stages", "observer"]),
    (tp.NODE_ADMITTANCE, ["-m", "ftx8_control.nodes.stages", "admittance"]),
    (tp.NODE_POSITION, ["-m", "ftx8_control.nodes.stages", "position"]),
    (tp.NODE_ATTITUDE, ["-m", "ftx8_control.nodes.stages", "attitude"]),
)
BRIDGE = (tp.NODE_STANDIN_BRIDGE, ["-m", "ftx8_sim.nodes.bridge_node"])
SINGLE = ("graph", ["-m", "ftx8_sim.nodes.graph"])
CONTROLLERS = ("controllers", ["-m", "ftx8_control.nodes.stages", "controllers"])
#: steps the recorder may fall behind before the lock-step simulator holds the next step (its
#: readers keep 1000 per topic; the telemetry topics may trail the stamped ones by a few steps)
RECORDER_MAX_LAG = 250


def layout_specs(layout: str, bridge: bool) -> list:
    """(name, argv) of every process of a layout: ``per-node`` one per node, ``controllers`` the
    simulator (or bridge) beside the four controller nodes in one process, ``single`` all in one.
    The simulator (or bridge) comes first: the run ends when it exits."""
    plant = BRIDGE if bridge else NODES[0]
    if layout == "single":
        return [("graph", SINGLE[1] + (["--bridge"] if bridge else []))]
    if layout == "controllers":
        return [plant, CONTROLLERS]
    return [plant] + list(NODES[1:])


def _common_params(path: Path, args, dt: float) -> dict:
    """The run parameters of every node (runtime.RUN_PARAMS)."""
    tele = args.telemetry_every if args.telemetry_every is not None else (1 if args.record else 10)
    common = dict(controller=args.controller, dt=float(dt), run_id=args.run_id,
                  stats_dir=str(path.parent / "stats"),
                  config_dir=str(args.config_dir or ""), mode=args.mode,
                  use_sim_time=args.mode == "lockstep", telemetry_every=int(tele),
                  extra_subscribers=1 if args.record else 0, layout=args.layout)
    if args.hold_s is not None:
        common["hold_s"] = float(args.hold_s)
    if args.rt_priority:
        common["rt_priority"] = int(args.rt_priority)
    return common


def _sim_params(args, metrics_json: Path) -> dict:
    """The simulator's (and the stand-in bridge's) run parameters."""
    sim = dict(scenario=args.scenario, alpha=float(args.alpha), t_end=float(args.t_end) if args.t_end is not None else 0.0,
               metrics_json=str(metrics_json), step_timeout_s=float(args.step_timeout),
               log_npz=str(args.log.resolve()) if args.log else "",
               clock_every=int(args.clock_every if args.clock_every is not None else 1),
               recorder_max_lag=RECORDER_MAX_LAG if args.record else 0,
               plant_config_dir=str(args.plant_config_dir.resolve()) if args.plant_config_dir else "")
    if not args.bridge:   # the stand-in bridge flies our plant only (args refuses the combination)
        sim.update(plant=args.plant, beam=args.beam)
    if args.recorder_timeout is not None:
        sim["recorder_timeout_s"] = float(args.recorder_timeout)
    return sim


def write_reference_file(path: Path, reference) -> None:
    """``reference`` (a scenario's ``ScenarioParams.reference``: ReferenceParams, or the sysid
    scenario's ExcitationParams) as the admittance node's ``reference_file``
    (``ftx8_control.reference.load_trajectory`` reads it back)."""
    doc = {trajectory_section(reference): to_dict(reference)}
    path.write_text(yaml.safe_dump({tp.NODE_ADMITTANCE: {"ros__parameters": doc}}))


def write_run_params(path: Path, args, metrics_json: Path) -> None:
    """The run file every node reads (``--params-file``), and beside it ``reference.yaml``: the
    scenario's reference for the admittance node, so the controllers fly what the plant starts from."""
    sc = load_scenario(args.scenario, config_dir=args.config_dir)
    ref_file = path.parent / "reference.yaml"
    write_reference_file(ref_file, sc.reference)
    sim = _sim_params(args, metrics_json)
    # "/**/<node>": the node in any namespace (a plain "<node>" key matches it only in "/")
    doc = {"/**": {"ros__parameters": _common_params(path, args, sc.dt)},
           f"/**/{tp.NODE_SIM}": {"ros__parameters": sim},
           f"/**/{tp.NODE_ADMITTANCE}": {"ros__parameters": {"reference_file": str(ref_file)}}}
    if args.bridge:
        doc[f"/**/{tp.NODE_STANDIN_BRIDGE}"] = {"ros__parameters": dict(sim, fault=args.bridge_fault)}
    # rcl's YAML reads a bare nan as a double: the string parameter fault = "nan" is quoted
    path.write_text(yaml.safe_dump(doc).replace("fault: nan\n", "fault: 'nan'\n"))


def ros_args(params: Path, root: Path, namespace: str) -> list[str]:
    """The nodes' ROS arguments: ``config/graph.yaml`` of ``root`` (if there is one), the run file,
    the namespace (the nodes' topic names are relative)."""
    ros = ["--ros-args", "--params-file", str(params)]
    graph = root / "config" / "graph.yaml"
    if graph.exists():
        ros = ["--ros-args", "--params-file", str(graph), "--params-file", str(params)]
    return ros + ["-r", f"__ns:=/{namespace.strip('/')}"]

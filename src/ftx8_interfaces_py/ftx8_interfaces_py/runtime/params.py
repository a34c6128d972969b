"""Run-level parameters of every ftx8 node and the strict model parameters declared on it.

Every node declares ``RUN_PARAMS`` with descriptions and ranges (``--ros-args --params-file
config/graph.yaml`` and the launcher's run file); a node adds its own (the simulator: scenario,
alpha, t_end). The model parameters are loaded strictly from the ROS-2-layout files in
``config_dir`` (``ftx8_interfaces_py.config``): a controller node reads ``vehicle.yaml`` and
``control.yaml`` (the admittance node also its reference, ``reference.yaml``), the simulator its
scenario with the files it names (``ftx8_sim.batch.setup``); the loaded values are then declared
read-only on the node, with unit, meaning and bounds in the descriptor, so ``ros2 param describe``
shows what the node runs with. An invalid value of either kind stops the node at start-up with a
message naming file, key, value and bound (exit code 2). ``flatten`` / ``Flattener`` turn a
block's state dataclass into the flat vector its state topic carries.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import re
import sys
from pathlib import Path

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, ParameterException

from ftx8_interfaces_py.config import ConfigError, default_config_dir, describe, load_yaml, to_dict
from ftx8_interfaces_py.runtime.node import raw_sim_clock


#: run-level parameters of every node: name -> (default, description, (lo, hi) or choices)
RUN_PARAMS = {
    "controller": ("aa", "admittance: fa (eq. 5) or aa (Sec. 3.2)", ("fa", "aa")),
    "dt": (0.001, "s, control period T_s = the simulator's step (Sec. 4: 1 ms); the simulator stops "
                  "unless it equals its scenario's dt", (1e-5, 0.01)),
    "config_dir": ("", "directory of the vehicle/control/reference (and sim/scenario) files; empty = "
                       "the repository's config/ (editable install) or the installed share/<package>/config",
                   None),
    "mode": ("lockstep", "lockstep (sim owns time, deterministic) or free (wall clock)",
             ("lockstep", "free")),
    "hold_s": (0.1, "s, how long a rejected/missing input is replaced by its last good value", (0.0, 10.0)),
    "max_age_s": (0.02, "s, free-running: age beyond which an input counts as missing", (0.0, 10.0)),
    "future_tol_s": (0.002, "s, free-running: how far ahead of the node's clock an input stamp may be "
                            "(ftx8_interfaces_py.runtime.timing, stamp rules); must stay below max_age_s", (0.0, 1.0)),
    "rt_priority": (0, "SCHED_FIFO priority of the thread that spins the node's executor (1..99; the "
                       "middleware threads stay SCHED_OTHER; runtime.executor_thread_realtime); 0 = the "
                       "fair scheduler (default)", (0, 99)),
    "run_id": ("", "identity of the run (launch.py sets one; in the record and the nodes' logs)", None),
    "stats_dir": ("", "directory where each node writes its run statistics at exit (launch.py sets "
                      "it); empty = none", None),
    "rate_hz": (1000.0, "Hz, free-running: a controller node's own rate (its blocks' dt = 1 / rate_hz; it steps on its "
                         "trigger input, decimating a faster one; ftx8_control/nodes/stages.py)", (1.0, 10000.0)),
    "layout": ("per-node", "process layout (launch.py --layout): per-node, controllers or single; with "
                           "the controllers in one process their inner topics are delivered in-process "
                           "(ftx8_interfaces_py.runtime.localbus) and DDS counts fewer subscribers",
               ("per-node", "controllers", "single")),
    "extra_subscribers": (0, "subscribers beyond the graph's own (e.g. a recorder) that every ftx8 topic "
                             "this node publishes must have matched before its first step, so they miss "
                             "no step (launch.py --record sets 1; waits at most MATCH_WAIT_S)", (0, 16)),
    "telemetry_every": (10, "steps between two messages on the telemetry topics (ground truth, "
                            "reference, setpoint twist/accel, internal states); 1 = every step "
                            "(launch.py --record sets 1)", (1, 100000)),
}


def _descriptor(name, description, read_only=False, rng=None, ptype=None):
    d = ParameterDescriptor(name=name, description=description, read_only=read_only)
    if ptype is not None:
        d.type = ptype
    if rng is not None and isinstance(rng, tuple) and len(rng) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng):
        lo, hi = rng
        if isinstance(lo, float) or isinstance(hi, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        else:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
    return d


def declare_run_params(node, extra: dict | None = None) -> dict:
    """Declare RUN_PARAMS (+ ``extra``) with descriptors and ranges; return validated values.

    ``extra`` defaults to the node's own run parameters, ``node.extra_run_params()`` (a classmethod a
    node class defines, and a subclass extends: name -> (default, description, (lo, hi) or choices)).

    Raises ConfigError naming the node, parameter, value and bound. Later changes are refused by a
    set-parameters callback (these parameters fix a run).
    """
    raw_sim_clock(node)
    if extra is None:
        hook = getattr(node, "extra_run_params", None)
        extra = hook() if hook is not None else {}
    spec = dict(RUN_PARAMS)
    spec.update(extra)
    values = {}
    for name, (default, desc, rng) in spec.items():
        choices = rng if isinstance(rng, tuple) and rng and isinstance(rng[0], str) else None
        text = desc + (f" (one of {list(choices)})" if choices else "")
        try:
            p = node.declare_parameter(name, default, _descriptor(name, text, rng=None if choices else rng))
        except ParameterException as exc:  # out of range or wrong type in a params file
            raise ConfigError(f"node {node.get_name()}: parameter {name}: {exc}") from None
        v = p.value
        if isinstance(default, float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if type(v) is not type(default):
            raise ConfigError(f"node {node.get_name()}: parameter {name} = {v!r}: expected "
                              f"{type(default).__name__}")
        if choices and v not in choices:
            raise ConfigError(f"node {node.get_name()}: parameter {name} = {v!r}: must be one of "
                              f"{list(choices)}")
        if isinstance(v, float) and not math.isfinite(v):
            raise ConfigError(f"node {node.get_name()}: parameter {name} = {v!r}: must be finite")
        values[name] = v

    def _refuse(params):
        names = [p.name for p in params if p.name in spec]
        if names:
            return SetParametersResult(successful=False,
                                       reason=f"{names} fix the run; restart the graph to change them")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(_refuse)
    return values


_MODEL_HINT = ("model parameters are read from the files in the run parameter config_dir; change them "
               "there (a copy of config/), not as ROS parameter overrides")


def _same_value(a, b) -> bool:
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        a, b = list(a or []), list(b or [])
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def declare_readonly(node, prefix: str, obj) -> None:
    """Declare a loaded parameter dataclass read-only (values as loaded; unit/doc/bounds in text).

    Raises ConfigError when the node was given (``--params-file`` or ``-p``) a value for one of these
    parameters that differs from the loaded one, or one of the wrong type.
    """

    rows = {r["name"]: r for r in describe(type(obj))}
    flat = {}

    def walk(d, pre):
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, f"{pre}{k}.")
            else:
                flat[f"{pre}{k}"] = v
    walk(to_dict(obj), "")
    for name, v in flat.items():
        if isinstance(v, list):
            v = [float(x) for x in v] if v and not isinstance(v[0], str) else v
            if not v:
                continue
        r = rows.get(name, {})
        bounds = ", ".join(f"{k} {r[k]}" for k in ("gt", "ge", "lt", "le") if r.get(k) is not None)
        text = f"{r.get('doc', '')} [{r.get('unit', '?')}]" + (f"; bounds: {bounds}" if bounds else "")
        full = f"{prefix}.{name}"
        try:
            node.declare_parameter(full, v, _descriptor(full, text, read_only=True))
        except InvalidParameterTypeException as exc:
            raise ConfigError(f"node {node.get_name()}: parameter {full}: {exc} ({_MODEL_HINT})") from None
        except Exception:  # noqa: BLE001 - introspection only; the strict loader has checked the value
            continue
        # A --params-file / -p override is applied at declaration: the node computes with the values
        # the strict loader read from config_dir, so a different override must stop it, not be ignored.
        got = node.get_parameter(full).value
        if not _same_value(got, v):
            raise ConfigError(f"node {node.get_name()}: parameter {full} = {got!r} given to the node differs "
                              f"from {v!r} in the config files ({_MODEL_HINT})")


def params_files(args) -> list[str]:
    """The ``--params-file`` paths in a node's command line (``args``, default ``sys.argv``), in order."""
    args = list(sys.argv if args is None else args)
    return [args[i + 1] for i, a in enumerate(args[:-1]) if a == "--params-file"]


def _node_key_matches(key: str, fqn: str) -> bool:
    """Does a parameter file's top-level key (``/**``, ``/**/name``, ``name``, ``/ns/*``) address the
    node with fully qualified name ``fqn``? (rcl's rules: ``/**`` any number of tokens, ``*`` one;
    a key without a leading ``/`` is taken from the root.)"""
    key = key if key.startswith("/") else "/" + key
    rx = "".join("(?:/[^/]+)*" if tok == "**" else "/[^/]+" if tok == "*" else "/" + re.escape(tok)
                 for tok in key.strip("/").split("/"))
    return re.fullmatch(rx, fqn) is not None


def _flat_params(d, prefix=""):
    for k, v in (d or {}).items():
        if isinstance(v, dict):
            yield from _flat_params(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


#: run parameters that only some nodes of the graph declare (besides RUN_PARAMS, which all do):
#: a graph-wide ``/**`` entry may hold them, and a node that does not declare one leaves it to the
#: node that does. Kept equal to the nodes' own lists (their ``extra_run_params()``: the simulator, the
#: stand-in bridge, the stages) by test_unknown_params.py; this layer cannot import them.
GRAPH_RUN_PARAMS = {
    "ftx8_sim": ("alpha", "beam", "clock_every", "command_grace_s", "log_npz", "metrics_json", "plant", "plant_config_dir", "probe_s", "progress_s", "recorder_max_lag",
                 "recorder_timeout_s", "scenario", "startup_timeout_s", "step_timeout_s", "t_end"),
    "ftx8_standin_bridge": ("fault", "latency_steps", "noise_omega", "noise_p", "noise_v", "noise_w", "seed"),
    "admittance": ("reference_file",),
}


def _config_dir_of(node):
    d = getattr(node, "config_dir", None)
    if d:
        return Path(d)
    rp = getattr(node, "rp", None) or {}
    if rp.get("config_dir"):
        return Path(rp["config_dir"])
    for pkg in ("ftx8_sim", "ftx8_control"):
        try:
            return default_config_dir(pkg)
        except ConfigError:
            continue
    return None


def _model_values(config_dir) -> dict:
    """Every parameter of the graph's model files in ``config_dir`` (``*.yaml``, ``scenarios/*.yaml``):
    dotted name -> list of the values it has there."""
    values: dict = {}
    if config_dir is None or not Path(config_dir).is_dir():
        return values
    for f in sorted(Path(config_dir).glob("*.yaml")) + sorted(Path(config_dir).glob("scenarios/*.yaml")):
        try:
            doc = load_yaml(f)
        except ConfigError:
            continue
        for entry in doc.values():
            if isinstance(entry, dict) and isinstance(entry.get("ros__parameters"), dict):
                for name, v in _flat_params(entry["ros__parameters"]):
                    values.setdefault(name, []).append(v)
    return values


def _matching_entries(args, fqn: str, name: str):
    """(file, node key, value) of every ``--params-file`` entry addressing ``fqn`` that sets ``name``,
    the last file first (the one rcl applies)."""
    for f in reversed(params_files(args)):
        try:
            doc = load_yaml(f)
        except ConfigError:
            continue
        for key, entry in doc.items():
            if isinstance(entry, dict) and _node_key_matches(str(key), fqn):
                flat = dict(_flat_params(entry.get("ros__parameters")))
                if name in flat:
                    yield f, str(key), flat[name]


def check_unknown_overrides(node, args=None) -> None:
    """Raise ConfigError for a parameter the node was given (``--params-file`` or ``-p``) and would
    leave unused: rclpy keeps an override that no declaration asks for, so a typo (``hold_S``) ran on
    the default. Call after the node declared everything it reads. A parameter it does not declare is
    accepted only when it is

    - a key of the graph's model files in the node's config directory (``vehicle.yaml``, ...: the
      same files may be passed as ``--params-file``) with the value it has there (another value
      would be shown but not used: the model comes from the files, see :func:`declare_readonly`), or
    - given through a wildcard entry (``/**``, ``/ns/*``) and a run parameter of another node of the
      graph (``GRAPH_RUN_PARAMS``: e.g. the simulator's ``scenario`` in a graph-wide file).

    The message names the file, the key (``<node key>.ros__parameters.<name>``) and the value, or
    the ``-p`` argument, and the closest parameter names the node has."""

    overrides = getattr(node, "_parameter_overrides", {}) or {}
    declared = set(node._parameters)
    unknown = sorted(n for n in overrides if n not in declared)
    if not unknown:
        return
    fqn = node.get_fully_qualified_name()
    model = _model_values(_config_dir_of(node))
    others = {n for names in GRAPH_RUN_PARAMS.values() for n in names}
    problems = []
    for name in unknown:
        value = overrides[name].value
        entries = list(_matching_entries(args, fqn, name))
        where = f"{entries[0][0]}: {entries[0][1]}.ros__parameters.{name}" if entries else f"-p {name}:={value!r}"
        if name in model:
            if any(_same_value(value, v) for v in model[name]):
                continue
            problems.append(f"{where} = {value!r} given to node {fqn} differs from {model[name][0]!r} in the "
                            f"config files ({_MODEL_HINT})")
            continue
        # graph-wide: the entry's node name is a wildcard (``/**``, ``/ns/*``), not ``/**/observer``
        wildcard = bool(entries) and all(key.rstrip("/").split("/")[-1] in ("*", "**") for _f, key, _v in entries)
        if wildcard and name in others:
            continue
        close = difflib.get_close_matches(name, sorted(declared | set(model)), n=3)
        problems.append(f"{where} = {value!r}: unknown parameter of node {fqn}"
                        + (f" (did you mean {', '.join(close)}?)" if close else ""))
    if problems:
        raise ConfigError("; ".join(problems))


def flatten(obj, skip=()) -> tuple[tuple[str, ...], np.ndarray]:
    """(labels, values) of every numeric field of a (nested) outputs dataclass, row-major indices."""
    labels, values = [], []

    def walk(o, pre):
        for f in dataclasses.fields(o):
            if f.name in skip:
                continue
            v = getattr(o, f.name)
            name = pre + f.name
            if dataclasses.is_dataclass(v):
                walk(v, name + ".")
            elif isinstance(v, (bool, np.bool_)):
                labels.append(name)
                values.append(float(v))
            elif isinstance(v, (int, float, np.floating, np.integer)):
                labels.append(name)
                values.append(float(v))
            elif isinstance(v, np.ndarray) and v.dtype.kind in "fiub":
                for idx in np.ndindex(v.shape):
                    labels.append(name + "".join(f"[{i}]" for i in idx))
                    values.append(float(v[idx]))
    walk(obj, "")
    return tuple(labels), np.array(values, dtype=float)


class Flattener:
    """:func:`flatten` with the labels and field layout computed once (per-step cost: one concatenate)."""

    def __init__(self, skip=()):
        self.skip = skip
        self.labels = None
        self._get = None

    def __call__(self, obj):
        if self.labels is None:
            self.labels, _ = flatten(obj, self.skip)
            getters = []

            def walk(o, path):
                for f in dataclasses.fields(o):
                    if f.name in self.skip:
                        continue
                    v = getattr(o, f.name)
                    if dataclasses.is_dataclass(v):
                        walk(v, path + (f.name,))
                    elif isinstance(v, (bool, np.bool_, int, float, np.floating, np.integer)) or (
                            isinstance(v, np.ndarray) and v.dtype.kind in "fiub"):
                        getters.append(path + (f.name,))
            walk(obj, ())
            self._get = getters

        def get(o, path):
            for name in path:
                o = getattr(o, name)
            return o
        return np.concatenate([np.ravel(np.asarray(get(obj, p), dtype=float)) for p in self._get])

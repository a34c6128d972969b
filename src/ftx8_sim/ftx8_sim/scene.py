"""The 3D scene of a run for Foxglove: vehicle with its eight tilted rotors, contact arm, beam and its
deformation, contact force arrow, setpoint and reference, with the frame transforms between them.

:class:`SceneModel` is the fixed geometry (``vehicle.yaml``: rotor positions and tilted thrust axes,
Table 1; the scenario and ``sim.yaml``: p_T0, L_B, a_b, r_a,b). :class:`SceneState` keeps the newest
value of each topic the scene needs, read from the raw CDR the graph publishes (``cdr``), so the
live view and the recorder decode nothing else. :func:`frames` and :func:`entities` give the scene
as plain data; :func:`foxglove_scene` encodes it as ``foxglove.FrameTransforms`` and
``foxglove.SceneUpdate`` (protobuf, the Foxglove SDK's schemas), the same bytes live
(``nodes/foxglove_node.py``) and in a bag (``record.py --scene``).

Frames: ``world`` (z up, for the viewer) -> ``ned`` (rotated 180 deg about x) -> ``base_link_frd``
(the odometry pose p_n, q), ``ned`` -> ``beam_tip0`` (the undeformed tip p_T0) -> ``beam_tip``
(the deformation xi). The beam is drawn as the static cantilever deflection curve
w(x) = xi (3 x^2 L - x^3) / (2 L^3) from the base p_0 = p_T0 - L_B x_n to the deformed tip.
The contact force arrow starts at the beam tip, FORCE_SCALE m per N along f_T,n.
No rclpy; the Foxglove SDK is imported by :func:`foxglove_scene` only.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ftx8_interfaces_py import cdr, topics

__all__ = ["SceneModel", "SceneState", "frames", "entities", "foxglove_scene", "FORCE_SCALE",
           "SCENE_TOPIC", "TF_TOPIC", "NAMED_SUFFIX", "named_state", "named_schema", "STATE_TOPICS", "beam_curve",
           "SceneStream", "SceneTap"]

#: m of arrow per N of contact force (the forces are 0.2-0.4 N: arrows of 0.2-0.4 m)
FORCE_SCALE = 1.0
#: the scene's own channels (relative: resolved in the graph's namespace)
SCENE_TOPIC = "scene"
TF_TOPIC = "tf"
#: a labelled internal-state topic's named-fields JSON channel is the topic + this suffix
NAMED_SUFFIX = "/named"
#: labelled std_msgs/Float64MultiArray topics (the internal states, contact state, status)
STATE_TOPICS = tuple(t for t, ty in topics.TOPIC_TYPES.items() if ty == "std_msgs/msg/Float64MultiArray")
_WORLD_FROM_NED = (1.0, 0.0, 0.0, 0.0)  # (x, y, z, w): 180 deg about x, z down -> z up


@dataclasses.dataclass(frozen=True)
class SceneModel:
    """Fixed geometry of the scene (m, F_b / F_n)."""

    rotor_pos: tuple          # 8 x (x, y, z) in F_b
    rotor_axis: tuple         # 8 unit thrust axes in F_b (tilted by beta, Table 1)
    rotor_radius: float
    arm_length: float         # vehicle arm l (Table 1), for the body size
    a_b: tuple                # contact-arm axis in F_b
    r_a_b: tuple              # arm base in F_b
    p_T0: tuple               # undeformed beam tip in F_n
    L_B: float                # beam length

    @classmethod
    def from_config(cls, case: str = "yb", config_dir=None) -> "SceneModel":
        """The geometry of scenario ``case`` from the config files (strict loaders)."""
        from ftx8_control.vehicle import rotor_geometry
        from .plant import load_plant_params
        from .scenario import load_scenario
        sc = load_scenario(case, config_dir=config_dir)
        pp = load_plant_params(sc.path("vehicle_file", config_dir), sc.path("sim_file", config_dir),
                               a_b=sc.a_b, alpha=sc.alpha, p_T0=sc.p_T0)
        pos, axes, _spin, _eff = rotor_geometry(pp.vehicle)
        return cls(rotor_pos=tuple(map(tuple, pos.tolist())), rotor_axis=tuple(map(tuple, axes.tolist())),
                   rotor_radius=0.3 * pp.vehicle.arm_length, arm_length=pp.vehicle.arm_length,
                   a_b=tuple(sc.a_b), r_a_b=tuple(pp.arm.r_a_b), p_T0=tuple(sc.p_T0), L_B=pp.beam.L_B)


@dataclasses.dataclass
class SceneState:
    """Newest value of every topic the scene shows (SI units, F_n unless said)."""

    t_ns: int = 0
    p_n: tuple = (0.0, 0.0, 0.0)
    q_wxyz: tuple = (1.0, 0.0, 0.0, 0.0)
    q_sp: tuple | None = None
    r: tuple | None = None
    xi: tuple = (0.0, 0.0, 0.0)
    f_T_n: tuple = (0.0, 0.0, 0.0)
    s: float = 0.0
    a_n: tuple | None = None  # arm axis in F_n (contact/state): the arm is drawn along R_b^n^T a_n
    w: tuple = (0.0,) * 8

    def update(self, rel_topic: str, data: bytes) -> bool:
        """Take a raw message of ``rel_topic`` (the graph's default name, ``topics.canonical`` of the
        name in its namespace); True if the scene uses it. Undecodable data is a ``cdr.CdrError``."""
        if rel_topic == topics.ODOM:
            t, v = cdr.odom_from_cdr(data)
            self.t_ns, self.p_n, self.q_wxyz = max(self.t_ns, t), v[0:3], v[3:7]
        elif rel_topic == topics.SETPOINT_POSE:
            self.q_sp = cdr.pose4_from_cdr(data)[1]
        elif rel_topic == topics.REFERENCE_POSE:
            self.r = cdr.pose4_from_cdr(data)[1]
        elif rel_topic == topics.BEAM_TIP:
            self.xi = cdr.odom_from_cdr(data)[1][0:3]
        elif rel_topic == topics.CONTACT_FORCE:
            self.f_T_n = cdr.wrench4_from_cdr(data)[1][0:3]
        elif rel_topic == topics.CONTACT_STATE:
            labels, values = cdr.labelled_from_cdr(data)
            if "s" in labels:
                self.s = values[labels.index("s")]
            if "a_n[2]" in labels:
                i = labels.index("a_n[0]")
                self.a_n = tuple(values[i:i + 3])
        elif rel_topic == topics.ROTOR_SPEED:
            self.w = tuple(cdr.rotor_from_cdr(data)[1])
        else:
            return False
        return True


def _quat_between(u, v):
    """Unit quaternion (x, y, z, w) rotating unit vector u onto v (plain floats)."""
    ux, uy, uz = u
    vx, vy, vz = v
    c = ux * vx + uy * vy + uz * vz
    if c < -1.0 + 1e-12:  # opposite: half turn about an axis normal to u
        ax, ay, az = (0.0, -uz, uy) if abs(ux) < 0.9 else (uz, 0.0, -ux)
        n = math.sqrt(ax * ax + ay * ay + az * az)
        return (ax / n, ay / n, az / n, 0.0)
    q = (uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx, 1.0 + c)
    n = math.sqrt(sum(x * x for x in q))
    return tuple(x / n for x in q)


def frames(model: SceneModel, st: SceneState) -> list[tuple]:
    """(parent, child, translation (3,), rotation (x, y, z, w)) of every frame of the scene."""
    w, x, y, z = st.q_wxyz
    return [
        ("world", topics.FRAME_NED, (0.0, 0.0, 0.0), _WORLD_FROM_NED),
        (topics.FRAME_NED, topics.FRAME_BODY, tuple(st.p_n), (x, y, z, w)),
        (topics.FRAME_NED, "beam_tip0", tuple(model.p_T0), (0.0, 0.0, 0.0, 1.0)),
        ("beam_tip0", "beam_tip", tuple(st.xi), (0.0, 0.0, 0.0, 1.0)),
    ]


def beam_curve(model: SceneModel, xi, n: int = 21) -> list[tuple]:
    """Points (F_n) of the beam centre line, base to deformed tip (module doc)."""
    L = model.L_B
    out = []
    for i in range(n):
        s = L * i / (n - 1)
        shape = (3 * s * s * L - s ** 3) / (2 * L ** 3)  # 0 at the base, 1 at the tip
        out.append((model.p_T0[0] - L + s + shape * xi[0], model.p_T0[1] + shape * xi[1],
                    model.p_T0[2] + shape * xi[2]))
    return out


def entities(model: SceneModel, st: SceneState) -> list[dict]:
    """The scene's primitives as plain dicts: ``id``, ``frame``, ``kind`` (cube, cylinder, line,
    arrow, sphere), ``position``, ``orientation`` (x, y, z, w), ``size`` or ``points``, ``color``."""
    ident = (0.0, 0.0, 0.0, 1.0)
    body = 2.0 * model.arm_length / math.sqrt(2.0)
    out = [dict(id="body", frame=topics.FRAME_BODY, kind="cube", position=(0.0, 0.0, 0.0), orientation=ident,
                size=(body, body, 0.04), color=(0.2, 0.2, 0.2, 0.9))]
    w_max = max(max(st.w), 1.0)
    for i, (p, a) in enumerate(zip(model.rotor_pos, model.rotor_axis)):
        # a disc normal to the thrust axis z_i (cylinder axis = its local z); brighter when faster
        q = _quat_between((0.0, 0.0, 1.0), tuple(a))
        k = st.w[i] / w_max if w_max > 0 else 0.0
        out.append(dict(id=f"rotor_{i + 1}", frame=topics.FRAME_BODY, kind="cylinder", position=tuple(p),
                        orientation=q, size=(2 * model.rotor_radius, 2 * model.rotor_radius, 0.005),
                        color=(0.1 + 0.8 * k, 0.3, 0.9 - 0.6 * k, 0.6)))
        out.append(dict(id=f"rotor_arm_{i + 1}", frame=topics.FRAME_BODY, kind="line",
                        points=[(0.0, 0.0, 0.0), tuple(p)], size=(0.006,), color=(0.3, 0.3, 0.3, 1.0)))
    base = np.asarray(model.r_a_b, float)
    a_b = np.asarray(model.a_b, float)
    if st.a_n is not None and np.linalg.norm(st.a_n) > 0.5:  # the run's own arm axis: R_b^n^T a_n
        from ftx8_control.rotation import R9_from_quat
        R = np.array(R9_from_quat(*st.q_wxyz)).reshape(3, 3)
        a_b = R.T @ np.asarray(st.a_n, float)
    tip = base + max(st.s, 0.02) * a_b  # at least 2 cm (s* of Sec. 4), so the arm shows before contact
    out.append(dict(id="contact_arm", frame=topics.FRAME_BODY, kind="line",
                    points=[tuple(base.tolist()), tuple(tip.tolist())], size=(0.01,), color=(0.85, 0.1, 0.1, 1.0)))
    out.append(dict(id="contact_arm_tip", frame=topics.FRAME_BODY, kind="sphere", position=tuple(tip.tolist()),
                    orientation=ident, size=(0.02, 0.02, 0.02), color=(0.85, 0.1, 0.1, 1.0)))
    p0 = (model.p_T0[0] - model.L_B, model.p_T0[1], model.p_T0[2])
    out.append(dict(id="beam_mount", frame=topics.FRAME_NED, kind="cube", position=p0, orientation=ident,
                    size=(0.05, 0.3, 0.3), color=(0.5, 0.5, 0.5, 1.0)))
    out.append(dict(id="beam", frame=topics.FRAME_NED, kind="line", points=beam_curve(model, st.xi),
                    size=(0.02,), color=(0.55, 0.27, 0.07, 1.0)))
    f = np.asarray(st.f_T_n, float)
    fn = float(np.linalg.norm(f))
    if fn > 1e-6:
        tip_n = tuple(np.asarray(model.p_T0) + np.asarray(st.xi))
        out.append(dict(id="contact_force", frame=topics.FRAME_NED, kind="arrow", position=tip_n,
                        orientation=_quat_between((1.0, 0.0, 0.0), tuple((f / fn).tolist())),
                        size=(FORCE_SCALE * fn, 0.008, 0.02), color=(1.0, 0.6, 0.0, 1.0)))
    for name, q4, color in (("setpoint", st.q_sp, (0.1, 0.7, 0.1, 0.9)), ("reference", st.r, (0.1, 0.1, 0.1, 0.6))):
        if q4 is not None:
            out.append(dict(id=name, frame=topics.FRAME_NED, kind="sphere", position=tuple(q4[:3]),
                            orientation=ident, size=(0.03, 0.03, 0.03), color=color))
    return out


_NAMERS: dict = {}


def named_state(data: bytes) -> dict:
    """The named fields (``conversions.named_fields``: ``{"t": .., "K_q1": [..], ...}``) of a raw
    labelled array: the payload of its ``NAMED_SUFFIX`` JSON channel."""
    from ftx8_interfaces_py.conversions import NamedFields
    labels, values = cdr.labelled_from_cdr(data)
    namer = _NAMERS.get(labels)
    try:
        if namer is None:
            namer = _NAMERS[labels] = NamedFields(labels)
        return namer(values)
    except ValueError as exc:
        raise cdr.CdrError(str(exc)) from None


def named_schema(named: dict) -> dict:
    """JSON schema of a named-state payload (numbers and nested arrays of numbers)."""
    def sch(v):
        if isinstance(v, list):
            return {"type": "array", "items": sch(v[0]) if v else {"type": "number"}}
        if isinstance(v, dict):
            return {"type": "object", "properties": {k: sch(x) for k, x in v.items()}}
        return {"type": "number"}
    return sch(named)


def foxglove_scene(model: SceneModel, st: SceneState):
    """(FrameTransforms, SceneUpdate) Foxglove messages of the scene at ``st.t_ns``."""
    from foxglove import messages as fm

    sec, nsec = divmod(int(st.t_ns), 1_000_000_000)
    ts = fm.Timestamp(sec=sec, nsec=nsec)
    tfs = fm.FrameTransforms(transforms=[
        fm.FrameTransform(timestamp=ts, parent_frame_id=p, child_frame_id=c,
                          translation=fm.Vector3(x=t[0], y=t[1], z=t[2]),
                          rotation=fm.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))
        for p, c, t, q in frames(model, st)])
    by_frame: dict[str, dict] = {}
    for e in entities(model, st):
        d = by_frame.setdefault(e["frame"], {"cubes": [], "cylinders": [], "lines": [], "arrows": [], "spheres": []})
        color = fm.Color(r=e["color"][0], g=e["color"][1], b=e["color"][2], a=e["color"][3])
        if e["kind"] == "line":
            d["lines"].append(fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, thickness=e["size"][0],
                                               scale_invariant=False, color=color,
                                               points=[fm.Point3(x=p[0], y=p[1], z=p[2]) for p in e["points"]]))
            continue
        pose = fm.Pose(position=fm.Vector3(x=e["position"][0], y=e["position"][1], z=e["position"][2]),
                       orientation=fm.Quaternion(x=e["orientation"][0], y=e["orientation"][1],
                                                 z=e["orientation"][2], w=e["orientation"][3]))
        size = fm.Vector3(x=e["size"][0], y=e["size"][1], z=e["size"][2])
        if e["kind"] == "cube":
            d["cubes"].append(fm.CubePrimitive(pose=pose, size=size, color=color))
        elif e["kind"] == "cylinder":
            d["cylinders"].append(fm.CylinderPrimitive(pose=pose, size=size, bottom_scale=1.0, top_scale=1.0,
                                                       color=color))
        elif e["kind"] == "sphere":
            d["spheres"].append(fm.SpherePrimitive(pose=pose, size=size, color=color))
        elif e["kind"] == "arrow":
            L = e["size"][0]
            d["arrows"].append(fm.ArrowPrimitive(pose=pose, shaft_length=0.75 * L, shaft_diameter=e["size"][1],
                                                 head_length=0.25 * L, head_diameter=e["size"][2], color=color))
    update = fm.SceneUpdate(entities=[
        fm.SceneEntity(timestamp=ts, frame_id=frame, id=f"ftx8_{frame}", frame_locked=True, **prims)
        for frame, prims in by_frame.items()])
    return tfs, update


class SceneStream:
    """Raw graph messages in, Foxglove scene messages out: one implementation for the live view
    (``nodes/foxglove_node.py``) and the recorder (``record.py --scene``).

    :meth:`feed` takes ``(topic, data, t_ns)`` (``topic`` as resolved in ``namespace``) and returns
    the messages to emit, ``(channel, bytes or dict, t_ns)``: the transforms and the scene at most
    every ``scene_period_ns`` (of ``t_ns``), and for each labelled state topic its named fields
    (``<topic>/named``, JSON) at most every ``named_period_ns`` (0: every message).
    :meth:`channels` lists ``(channel, schema name, schema encoding, schema bytes, message
    encoding)`` of those channels."""

    def __init__(self, namespace: str = topics.NAMESPACE, model: SceneModel | None = None,
                 scene_period_ns: int = 33_000_000, named_period_ns: int = 0):
        self.ns = namespace
        self.model = model or SceneModel.from_config("yb")
        self.state = SceneState()
        self.scene_period, self.named_period = int(scene_period_ns), int(named_period_ns)
        self.tf_topic = topics.in_namespace(TF_TOPIC, namespace)
        self.scene_topic = topics.in_namespace(SCENE_TOPIC, namespace)
        self.state_topics = {topics.in_namespace(t, namespace): t for t in STATE_TOPICS}
        self._last_scene = None
        self._last_named: dict[str, int] = {}
        self.named_schemas: dict[str, dict] = {}

    def channels(self) -> list[tuple]:
        from foxglove import messages as fm
        out = []
        for topic, cls in ((self.tf_topic, fm.FrameTransforms), (self.scene_topic, fm.SceneUpdate)):
            sch = cls.get_schema()
            out.append((topic, sch.name, sch.encoding, bytes(sch.data), "protobuf"))
        return out

    def feed(self, topic: str, data: bytes, t_ns: int) -> list[tuple]:
        out = []
        canon = topics.canonical(topic, self.ns)
        try:
            used = self.state.update(canon, data)
        except cdr.CdrError:
            return out  # a foreign or truncated message: the scene keeps its last value
        if topic in self.state_topics:
            last = self._last_named.get(topic)
            if last is None or t_ns - last >= self.named_period or t_ns < last:
                try:
                    named = named_state(data)
                except cdr.CdrError:
                    named = None
                if named is not None:
                    self._last_named[topic] = t_ns
                    self.named_schemas.setdefault(topic + NAMED_SUFFIX, named_schema(named))
                    out.append((topic + NAMED_SUFFIX, named, t_ns))
        if used and (self._last_scene is None or t_ns - self._last_scene >= self.scene_period
                     or t_ns < self._last_scene):
            self._last_scene = t_ns
            tfs, upd = foxglove_scene(self.model, self.state)
            out.append((self.tf_topic, tfs.encode(), t_ns))
            out.append((self.scene_topic, upd.encode(), t_ns))
        return out


class SceneTap:
    """``Recorder`` tap (``record.py --scene``): writes a :class:`SceneStream`'s output into the bag
    beside the ROS topics, with the log time of the message that produced it."""

    def __init__(self, writer, stream: SceneStream):
        import json
        self.writer, self.stream, self._json = writer, stream, json
        for ch in stream.channels():
            writer.add_channel(*ch)

    def __call__(self, topic: str, data: bytes, t_ns: int) -> None:
        for channel, payload, t in self.stream.feed(topic, data, t_ns):
            if isinstance(payload, dict):
                if channel not in self.writer._channels:
                    self.writer.add_channel(channel, channel, "jsonschema",
                                            self._json.dumps(self.stream.named_schemas[channel]).encode(), "json")
                payload = self._json.dumps(payload, separators=(",", ":")).encode()
            self.writer.write(channel, payload, t, t)

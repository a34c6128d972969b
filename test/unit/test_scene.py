"""The 3D scene (ftx8_sim.scene) from known inputs (record.py --scene writing it into a bag: test/graph/test_scene_record.py)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftx8_interfaces_py import cdr, topics
from ftx8_sim.scene import SceneModel, SceneState, SceneStream, beam_curve, entities, frames

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def model():
    return SceneModel.from_config("yb")


def test_rotors_are_tilted_by_beta_and_the_beam_bends_to_its_tip(model):
    st = SceneState(xi=(0.001, 0.02, -0.003))
    ents = {e["id"]: e for e in entities(model, st)}
    rotors = [ents[f"rotor_{i}"] for i in range(1, 9)]
    for e, axis in zip(rotors, model.rotor_axis):
        x, y, z, w = e["orientation"]  # the disc's local z is the tilted thrust axis
        zl = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))
        np.testing.assert_allclose(zl, axis, atol=1e-12)
        assert math.degrees(math.acos(-axis[2])) == pytest.approx(31.0)  # beta, Table 1
    pts = beam_curve(model, st.xi)
    np.testing.assert_allclose(pts[0], (model.p_T0[0] - model.L_B, *model.p_T0[1:]), atol=1e-12)
    np.testing.assert_allclose(pts[-1], np.add(model.p_T0, st.xi), atol=1e-12)
    assert ents["beam"]["points"] == pts and ents["beam"]["frame"] == topics.FRAME_NED


def test_force_arrow_arm_setpoint_and_frames_follow_the_messages(model):
    st = SceneState()
    t = 12_000_000_000
    q = (math.cos(0.3), 0.0, 0.0, math.sin(0.3))  # yaw 0.6 rad
    assert st.update(topics.ODOM, cdr.odom_cdr(t, [1.0, 0.9, -1.0], q, [0.0] * 3, [0.0] * 3))
    assert st.update(topics.CONTACT_FORCE, cdr.wrench_cdr(t, topics.FRAME_NED, [0.0, 0.3, 0.0], [0.0] * 3))
    assert st.update(topics.SETPOINT_POSE, cdr.pose4_cdr(t, [1.0, 1.02, -1.0, 0.0]))
    lab = cdr.LabelledCdr(("t", "s", "s_dot", "delta", "delta_dot", "a_n[0]", "a_n[1]", "a_n[2]"))
    a_n = (-math.sin(0.6), math.cos(0.6), 0.0)  # y_b rotated by the yaw
    assert st.update(topics.CONTACT_STATE, lab((12.0, 0.015, 0.0, 0.0, 0.0, *a_n)))
    assert not st.update(topics.ACCEL_CMD, b"")
    ents = {e["id"]: e for e in entities(model, st)}
    arrow = ents["contact_force"]
    assert arrow["size"][0] == pytest.approx(0.3)           # 1 m per N
    x, y, z, w = arrow["orientation"]                        # arrow's +x along f_T,n = +y_n
    np.testing.assert_allclose((1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)), (0, 1, 0),
                               atol=1e-12)
    np.testing.assert_allclose(ents["contact_arm_tip"]["position"], (0.0, 0.02, 0.0), atol=1e-12)  # a_b = y_b
    assert ents["setpoint"]["position"] == (1.0, 1.02, -1.0) and "reference" not in ents
    tf = {(p, c): (tr, rot) for p, c, tr, rot in frames(model, st)}
    assert tf[(topics.FRAME_NED, topics.FRAME_BODY)] == ((1.0, 0.9, -1.0), (0.0, 0.0, math.sin(0.3), math.cos(0.3)))
    assert tf[("world", topics.FRAME_NED)][1] == (1.0, 0.0, 0.0, 0.0)  # z down -> z up


def test_stream_throttles_the_scene_and_names_the_states():
    s = SceneStream("/uav1", scene_period_ns=100_000_000, named_period_ns=0)
    odom = cdr.odom_cdr(0, [0.0] * 3, [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3)
    outs = [s.feed("/uav1/odom", odom, k * 10_000_000) for k in range(25)]
    assert sum(1 for o in outs for ch, *_ in o if ch == "/uav1/scene") == 3   # t = 0, 0.1, 0.2 s
    state = cdr.LabelledCdr(("t", "failsafe", "V_p[0]", "V_p[1]", "V_p[2]"))((0.5, 0.0, 1.0, 2.0, 3.0))
    out = s.feed("/uav1/position/state", state, 0)
    assert out == [("/uav1/position/state/named", {"t": 0.5, "failsafe": 0.0, "V_p": [1.0, 2.0, 3.0]}, 0)]
    assert s.feed("/uav1/odom", b"\0\1\0\0garbage", 0) == []  # undecodable: ignored, scene kept


def test_foxglove_layout_names_only_topics_and_fields_the_graph_serves():
    from ftx8_interfaces_py.bag import msgdefs
    from ftx8_interfaces_py.bag.fmt import get_field, to_plain
    layout = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    panels = layout["configById"]

    def ids(node):
        return [node] if isinstance(node, str) else ids(node["first"]) + ids(node["second"])
    assert sorted(ids(layout["layout"])) == sorted(panels)
    assert {p.split("!")[0] for p in panels} == {"3D", "Plot"}
    named = {t + "/named" for t in topics.TOPIC_TYPES if topics.TOPIC_TYPES[t].endswith("Float64MultiArray")}
    adm_labels = ("t", "failsafe") + tuple(f"{n}[{i}]" for n in ("K_q1", "M_hat", "C_hat", "K_hat") for i in range(4))
    from ftx8_interfaces_py.conversions import named_fields
    adm = named_fields(adm_labels, np.arange(len(adm_labels), dtype=float))
    seen = set()
    for pid, cfg in panels.items():
        for p in cfg.get("paths", []):
            topic, _, field = p["value"].partition(".")
            seen.add(topic)
            if topic in named:
                get_field(adm, field)  # a named element the admittance state has
            else:
                cls = msgdefs.message_class(topics.TOPIC_TYPES[topic])
                get_field(to_plain(cls()), field)  # the field exists in the message type
    assert {"/ftx8/odom", "/ftx8/setpoint/pose", "/ftx8/contact/force", "/ftx8/beam/tip",
            "/ftx8/admittance/state/named"} <= seen
    assert set(panels["3D!scene"]["topics"]) == {"/ftx8/scene", "/ftx8/tf"}


def test_echo_field_names_internal_state_elements_in_a_bag(tmp_path):
    from ftx8_interfaces_py.bag import BagWriter
    qos = {"history": "keep_last", "depth": 50, "reliability": "reliable", "durability": "volatile"}
    labels = ("t", "failsafe", "K_q1[0]", "K_q1[1]", "K_q1[2]", "K_q1[3]", "e_m[0][0]", "e_m[0][1]")
    with BagWriter(tmp_path / "b") as w:
        w.add_topic(topics.ADMITTANCE_STATE, topics.TOPIC_TYPES[topics.ADMITTANCE_STATE], [qos])
        w.write(topics.ADMITTANCE_STATE, cdr.LabelledCdr(labels)((0.5, 0.0, 1.5, 2.5, 3.5, 4.5, 0.25, -0.5)), 1, 1)
    out = {}
    for field in ("K_q1", "K_q1[2]", "e_m[0]"):
        r = subprocess.run([sys.executable, str(ROOT / "scripts/echo.py"), "admittance/state", "--bag", str(tmp_path / "b"),
                            "--field", field, "--flow-style"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        out[field] = r.stdout.split("---")[0].strip()
    assert out == {"K_q1": "[1.5, 2.5, 3.5, 4.5]", "K_q1[2]": "3.5", "e_m[0]": "[0.25, -0.5]"}
    r = subprocess.run([sys.executable, str(ROOT / "scripts/echo.py"), "admittance/state", "--bag", str(tmp_path / "b"),
                        "--field", "K_zz"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "K_q1" in r.stderr  # the error names the known fields

"""A recorded run written the way the simulator and the controllers publish it: synthetic signals
(``run_signals``, a log dict of ``scripts/simulate.py --log``'s keys) and the bag of their topics
(``write_run_bag``), for the bag -> log-dict conversion and the figure tests."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message as ser

from ftx8_interfaces_py import conversions as cv, topics as tp
from ftx8_interfaces_py.bag import BagWriter

QOS = {"history": "keep_last", "depth": 50, "reliability": "reliable", "durability": "volatile"}


def run_signals(case: str, n=801, t_end=40.0):
    t = np.linspace(0.0, t_end, n)
    a_n = np.tile([0.0, 1.0, 0.0] if case == "yb" else [0.0, 0.0, 1.0], (n, 1))
    p_n = np.column_stack([np.sin(0.1 * t), 0.02 * t, -1.0 - 0.01 * t])
    r = np.column_stack([p_n + 0.01, 0.1 * np.sin(0.05 * t)])
    q_sp = np.column_stack([p_n - 0.02, 0.1 * np.cos(0.05 * t)])
    contact = (t > 10) & (t < 36)
    f_T_n = a_n * np.where(contact, -5.0 * np.sin(0.2 * t) ** 2, 0.0)[:, None]
    xi = np.column_stack([0.001 * t, -0.002 * t, 0.0005 * np.cos(t)])
    s = 0.01 * t
    delta = np.where(contact, 0.003, 0.0)
    return dict(t=t, p_n=p_n, r=r, q_sp=q_sp, f_T_n=f_T_n, xi=xi, a_n=a_n, s=s, delta=delta)


def write_run_bag(path: Path, log: dict):
    with BagWriter(path) as w:
        for topic in (tp.ODOM, tp.SETPOINT_POSE, tp.REFERENCE_POSE, tp.CONTACT_FORCE, tp.BEAM_TIP, tp.CONTACT_STATE):
            w.add_topic(topic, tp.TOPIC_TYPES[topic], [QOS])
        labels = ("t", "s", "s_dot", "delta", "delta_dot", "a_n_x", "a_n_y", "a_n_z")
        wall0 = 1_700_000_000_000_000_000
        for k, tk in enumerate(log["t"]):
            t_ns = int(round(tk * 1e9))
            wall = wall0 + 3 * t_ns  # the graph ran at 1/3 real time: log time is not sim time
            msgs = [
                (tp.ODOM, cv.odom_msg(t_ns, log["p_n"][k], (1.0, 0.0, 0.0, 0.0), np.zeros(3), np.zeros(3))),
                (tp.SETPOINT_POSE, cv.pose4_msg(t_ns, log["q_sp"][k])),
                (tp.REFERENCE_POSE, cv.pose4_msg(t_ns, log["r"][k])),
                (tp.CONTACT_FORCE, cv.wrench_msg(t_ns, tp.FRAME_NED, log["f_T_n"][k], np.zeros(3))),
                (tp.BEAM_TIP, cv.tip_msg(t_ns, log["xi"][k], np.zeros(3))),
                (tp.CONTACT_STATE, cv.labelled_msg(labels, [tk, log["s"][k], 0.0, log["delta"][k], 0.0,
                                                            *log["a_n"][k]])),
            ]
            for i, (topic, m) in enumerate(msgs):
                w.write(topic, ser(m), wall + i)

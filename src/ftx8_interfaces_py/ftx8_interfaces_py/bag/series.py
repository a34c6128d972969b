"""Time series out of a bag: a field of a topic as arrays, and a recorded run as the paper's log dict.

:func:`field_series` gives ``(t, values)`` for ``TOPIC:field.path`` (a scalar, an array or a nested
message: every numeric leaf becomes a column). :func:`run_log` turns a recorded run of the ftx8 graph
into the log dict of ``scripts/simulate.py --log`` (keys ``t, p_n, q_sp, r, f_T_n, xi, a_n, s,
delta``), so ``ftx8_sim.figures.paper_figures`` draws the same figures from a bag as from a batch
run. Time is the message stamp (sim time on a lock-step run) where the message has a header, else
the log time; both in seconds.
"""
from __future__ import annotations

import numpy as np

from .fmt import FieldError, flatten_numeric, get_field, named_view, to_plain
from .reader import BagError, BagReader

__all__ = ["parse_spec", "has_header", "field_series", "run_log", "run_params", "detect_case"]


def parse_spec(spec: str) -> tuple[str, str]:
    """``/topic:field.path`` -> (topic, field); a missing ``:`` is a :class:`BagError`."""
    topic, sep, field = spec.partition(":")
    if not sep or not topic or not field:
        raise BagError(f"{spec!r}: expected TOPIC:field.path, e.g. /ftx8/odom:pose.pose.position.z")
    return topic, field


def _stamp_s(plain) -> float | None:
    """``header.stamp`` (s), or the element ``t`` of a labelled array (the ftx8 internal states carry
    their stamp there, std_msgs arrays having no header); None for other messages."""
    h = plain.get("header") if isinstance(plain, dict) else None
    if isinstance(h, dict) and isinstance(h.get("stamp"), dict):
        return h["stamp"]["sec"] + 1e-9 * h["stamp"]["nanosec"]
    named = named_view(plain)
    if named is not None and isinstance(named.get("t"), float):
        return named["t"]
    return None


def has_header(bag: BagReader, topic: str) -> bool:
    """Whether ``topic``'s messages carry ``header.stamp`` (judged on the first message)."""
    decode = bag.decoder(topic)
    for _t, _tl, _pt, data in bag.messages([topic]):
        return _stamp_s(to_plain(decode(data))) is not None
    return False


def field_series(bag: BagReader, topic: str, field: str, x: str = "auto"):
    """(t (N,), values (N, k), column labels) of ``field`` on ``topic``; ``x``: auto|stamp|log."""
    bag.check_topics([topic])
    if bag.topics[topic].count == 0:
        raise BagError(f"{bag.path}: topic {topic} has no messages")
    decode = bag.decoder(topic)
    ts, rows, labels = [], [], None
    for _tp, t_log, _pt, data in bag.messages([topic]):
        plain = to_plain(decode(data))
        value = get_field(plain, field)
        try:
            row = flatten_numeric(value)
        except FieldError:
            raise FieldError(f"{topic}:{field} is not numeric (value {value!r})") from None
        if labels is None:
            labels = _labels(value, field)
        if len(row) != len(labels):
            raise FieldError(f"{topic}:{field} changes length ({len(labels)} then {len(row)})")
        stamp = _stamp_s(plain) if x in ("auto", "stamp") else None
        if x == "stamp" and stamp is None:
            raise FieldError(f"{topic} has no header.stamp; use --x log")
        ts.append(stamp if stamp is not None else t_log * 1e-9)
        rows.append(row)
    return np.asarray(ts), np.asarray(rows, dtype=float), labels


def _labels(value, prefix):
    if isinstance(value, dict):
        return [l for k, v in value.items() for l in _labels(v, f"{prefix}.{k}")]
    if isinstance(value, list):
        return [l for i, v in enumerate(value) for l in _labels(v, f"{prefix}[{i}]")]
    return [prefix]


def _rclpy_series(bag: BagReader, topic: str, convert):
    """Deserialise ``topic`` with the installed class (fast C path) and map ``convert`` over it."""
    from rclpy.serialization import deserialize_message
    from . import msgdefs
    cls = msgdefs.message_class(bag.topics[topic].type)
    return [convert(deserialize_message(data, cls)) for _t, _tl, _pt, data in bag.messages([topic])]


def run_params(bag: BagReader) -> dict:
    """``scenario``, ``controller``, ``alpha`` of the run, from the nodes' parameter declarations
    recorded on ``/parameter_events`` (every ftx8 node declares them); missing ones are absent."""
    found = {}
    if "/parameter_events" not in bag.topics or bag.topics["/parameter_events"].decode_problem():
        return found
    for _t, _ts, ev in bag.decoded(["/parameter_events"]):
        for p in list(ev.new_parameters) + list(ev.changed_parameters):
            if p.name in ("scenario", "controller") and p.value.type == 4:  # PARAMETER_STRING
                found.setdefault(p.name, p.value.string_value)
            elif p.name == "alpha" and p.value.type == 3:  # PARAMETER_DOUBLE
                found.setdefault("alpha", p.value.double_value)
        if len(found) == 3:
            break
    return found


def detect_case(a_n_mean) -> str:
    """``'yb'`` or ``'zb'``: the paper's two cases differ in the interaction axis a_n (Sec. 4)."""
    a = np.abs(np.asarray(a_n_mean, dtype=float))
    return "zb" if a[2] >= a[1] else "yb"


def run_log(bag: BagReader) -> dict:
    """The log dict of a recorded ftx8 run (see module doc); :class:`BagError` naming missing topics."""
    from .. import conversions as cv, topics as tp
    need = [tp.ODOM, tp.SETPOINT_POSE, tp.REFERENCE_POSE, tp.CONTACT_FORCE, tp.BEAM_TIP, tp.CONTACT_STATE]
    missing = [t for t in need if t not in bag.topics or bag.topics[t].count == 0]
    if missing:
        raise BagError(f"{bag.path}: not a recorded ftx8 run: no messages on {missing}; "
                       f"topics present: {sorted(bag.topics)}")
    odom = _rclpy_series(bag, tp.ODOM, cv.odom_arrays)
    t_ns = np.array([o[0] for o in odom], dtype=np.int64)
    t = (t_ns - t_ns[0]) * 1e-9 if t_ns[0] > 10**17 else t_ns * 1e-9  # wall stamps: from 0

    def on_grid(series, pick):
        ts = np.array([s[0] for s in series], dtype=np.int64)
        vals = np.array([pick(s) for s in series], dtype=float)
        order = np.argsort(ts, kind="stable")
        ts, vals = ts[order], vals[order]
        vals = vals.reshape(len(vals), -1)
        out = np.column_stack([np.interp(t_ns.astype(float), ts.astype(float), vals[:, j])
                               for j in range(vals.shape[1])])
        return out

    log = {"t": t, "p_n": np.array([o[1] for o in odom])}
    log["q_sp"] = on_grid(_rclpy_series(bag, tp.SETPOINT_POSE, cv.pose4_arrays), lambda s: s[1])
    log["r"] = on_grid(_rclpy_series(bag, tp.REFERENCE_POSE, cv.pose4_arrays), lambda s: s[1])
    log["f_T_n"] = on_grid(_rclpy_series(bag, tp.CONTACT_FORCE, cv.wrench_arrays), lambda s: s[1])
    log["xi"] = on_grid(_rclpy_series(bag, tp.BEAM_TIP, cv.tip_arrays), lambda s: s[1])

    def state(msg):
        d = cv.labelled_dict(msg)
        a = [v for k, v in d.items() if k.startswith("a_n")]
        if len(a) != 3 or "s" not in d or "delta" not in d:
            raise BagError(f"{tp.CONTACT_STATE}: expected labels s, delta, a_n (3); got {list(d)}")
        ts = d.get("t")
        return (int(round(ts * 1e9)) if ts is not None else None, [d["s"], d["delta"], *a])
    st = _rclpy_series(bag, tp.CONTACT_STATE, state)
    if st[0][0] is None:  # no t element: take the contact state as aligned with odom
        st = [(int(t_ns[min(i, len(t_ns) - 1)]), v) for i, (_n, v) in enumerate(st)]
    cs = on_grid(st, lambda s: s[1])
    log["s"], log["delta"], log["a_n"] = cs[:, 0], cs[:, 1], cs[:, 2:5]
    for k, v in log.items():
        if not np.all(np.isfinite(v)):
            raise BagError(f"{bag.path}: the recorded {k} holds NaN/Inf")
    return log

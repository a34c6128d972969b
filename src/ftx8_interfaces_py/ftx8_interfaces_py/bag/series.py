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


def _one(plain, t_log: int, topic: str, field: str, x: str):
    """(time s, row, value) of one message's ``field`` (``plain``: the message as plain data)."""
    value = get_field(plain, field)
    try:
        row = flatten_numeric(value)
    except FieldError:
        raise FieldError(f"{topic}:{field} is not numeric (value {value!r})") from None
    stamp = _stamp_s(plain) if x in ("auto", "stamp") else None
    if x == "stamp" and stamp is None:
        raise FieldError(f"{topic} has no header.stamp; use --x log")
    return (stamp if stamp is not None else t_log * 1e-9), row, value


def _columns(bag: BagReader, topic: str, field: str, x: str):
    """:func:`field_series` of a topic whose messages share one layout, as columns of its byte array
    (:mod:`.layout`); None where that does not apply (then each message is decoded)."""
    from . import layout
    info = bag.topics[topic]
    if info.decode_problem():
        return None
    data = bag.topic_data([topic])[topic]
    if data.rows is None or not len(data.rows):
        return None
    rows = data.rows
    try:
        if info.schema_data:
            text = info.schema_data.decode()
        else:
            from . import msgdefs
            text = msgdefs.schema_text(info.type)
        plain, leaves, fixed = layout.walk(rows[0].tobytes(), info.type, layout.definitions(info.type, text))
    except Exception:  # noqa: BLE001 - anything unusual: the per-message path decides (and names the error)
        return None
    if not layout.uniform(rows, fixed):
        return None
    try:
        value = get_field(plain, field)
    except FieldError:
        return None
    got = layout.leaves_of(value, leaves)
    if not got:
        return None
    vals = np.column_stack([layout.column(rows, lf) for lf in got])
    t = None
    if x in ("auto", "stamp"):
        h = plain.get("header")
        named = None
        if isinstance(h, dict) and isinstance(h.get("stamp"), dict):
            sec, nsec = h["stamp"].get("sec"), h["stamp"].get("nanosec")
            if not (isinstance(sec, layout.Leaf) and isinstance(nsec, layout.Leaf)):
                return None
            t = layout.column(rows, sec) + 1e-9 * layout.column(rows, nsec)
        else:
            named = named_view(plain)
            if named is not None and isinstance(named.get("t"), float):
                tl = layout.leaves_of(named["t"], leaves)
                if tl is None:
                    return None
                t = layout.column(rows, tl[0])
        if x == "stamp" and t is None:
            return None  # the per-message path raises the error
    if t is None:
        t = data.log_ns * 1e-9
    # the per-message decoder on the first and the last message: the same times, values and labels
    decode = bag.decoder(topic)
    for i in (0, len(rows) - 1):
        ti, row, v = _one(to_plain(decode(data.data[i] if data._data is not None else rows[i].tobytes())),
                          int(data.log_ns[i]), topic, field, x)
        same = np.array_equal(np.asarray(row, dtype=float), vals[i], equal_nan=True)
        if not same or not (ti == t[i] or ti != ti and t[i] != t[i]) or (i == 0 and _labels(v, field) != _labels(value, field)):
            return None
    return t, vals, _labels(value, field)


def field_series(bag: BagReader, topic: str, field: str, x: str = "auto"):
    """(t (N,), values (N, k), column labels) of ``field`` on ``topic``; ``x``: auto|stamp|log.

    A topic whose messages share one layout (every fixed-size type; strings and sequences of the
    same lengths throughout) is read as columns of its bytes (:func:`_columns`), any other message
    by message through the bag's definitions; both give the same arrays."""
    bag.check_topics([topic])
    if bag.topics[topic].count == 0:
        raise BagError(f"{bag.path}: topic {topic} has no messages")
    fast = _columns(bag, topic, field, x)
    if fast is not None:
        return fast
    decode = bag.decoder(topic)
    ts, rows, labels = [], [], None
    for _tp, t_log, _pt, data in bag.messages([topic]):
        stamp, row, value = _one(to_plain(decode(data)), t_log, topic, field, x)
        if labels is None:
            labels = _labels(value, field)
        if len(row) != len(labels):
            raise FieldError(f"{topic}:{field} changes length ({len(labels)} then {len(row)})")
        ts.append(stamp)
        rows.append(row)
    return np.asarray(ts), np.asarray(rows, dtype=float), labels


def _labels(value, prefix):
    if isinstance(value, dict):
        return [l for k, v in value.items() for l in _labels(v, f"{prefix}.{k}")]
    if isinstance(value, list):
        return [l for i, v in enumerate(value) for l in _labels(v, f"{prefix}[{i}]")]
    return [prefix]


def _cdr_series(bag: BagReader, data, topic: str, rows_decode, decode):
    """``(t_ns (N,), values (N, k))`` of ``topic`` (its :class:`TopicData` ``data``) through the
    raw-CDR codecs of :mod:`ftx8_interfaces_py.cdr`: all rows at once (``rows_decode``) where the
    messages share one layout, else ``decode`` message by message. The bytes as stored, no message
    objects (the bag's messages were published through the same codecs, or are the same standard
    types from any other publisher)."""
    from ..cdr import CdrError
    if data.rows is not None:
        got = rows_decode(data.rows)
        if got is not None:
            return got
    try:
        each = [decode(b) for b in data.data]
    except CdrError as exc:
        raise BagError(f"{bag.path}: {topic} ({bag.topics[topic].type}): {exc}") from None
    return np.array([e[0] for e in each], dtype=np.int64), np.array([e[1] for e in each], dtype=float)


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
    from .. import cdr, topics as tp
    need = [tp.ODOM, tp.SETPOINT_POSE, tp.REFERENCE_POSE, tp.CONTACT_FORCE, tp.BEAM_TIP, tp.CONTACT_STATE]
    missing = [t for t in need if t not in bag.topics or bag.topics[t].count == 0]
    if missing:
        raise BagError(f"{bag.path}: not a recorded ftx8 run: no messages on {missing}; "
                       f"topics present: {sorted(bag.topics)}")
    raw = bag.topic_data(need)
    t_ns, odom = _cdr_series(bag, raw[tp.ODOM], tp.ODOM, cdr.odom_rows, cdr.odom_from_cdr)
    t = (t_ns - t_ns[0]) * 1e-9 if t_ns[0] > 10**17 else t_ns * 1e-9  # wall stamps: from 0

    def on_grid(ts, vals):
        order = np.argsort(ts, kind="stable")
        ts, vals = ts[order], vals[order]
        vals = vals.reshape(len(vals), -1)
        return np.column_stack([np.interp(t_ns.astype(float), ts.astype(float), vals[:, j])
                                for j in range(vals.shape[1])])

    def series(topic, rows_decode, decode, cols):
        ts, vals = _cdr_series(bag, raw[topic], topic, rows_decode, decode)
        return on_grid(ts, vals[:, cols])

    log = {"t": t, "p_n": odom[:, :3]}
    log["q_sp"] = series(tp.SETPOINT_POSE, cdr.pose4_rows, cdr.pose4_from_cdr, slice(0, 4))
    log["r"] = series(tp.REFERENCE_POSE, cdr.pose4_rows, cdr.pose4_from_cdr, slice(0, 4))
    log["f_T_n"] = series(tp.CONTACT_FORCE, cdr.wrench4_rows, cdr.wrench4_from_cdr, slice(0, 3))
    log["xi"] = series(tp.BEAM_TIP, cdr.odom_rows, cdr.odom_from_cdr, slice(0, 3))

    st = raw[tp.CONTACT_STATE]
    got = cdr.labelled_rows(st.rows) if st.rows is not None else None
    if got is None:
        try:
            each = [cdr.labelled_from_cdr(b) for b in st.data]
        except cdr.CdrError as exc:
            raise BagError(f"{bag.path}: {tp.CONTACT_STATE}: {exc}") from None
        labels = each[0][0]
        if any(e[0] != labels or len(e[1]) != len(labels) for e in each):
            raise BagError(f"{tp.CONTACT_STATE}: the labels change within the run")
        got = labels, np.array([e[1] for e in each], dtype=float).reshape(len(each), len(labels))
    labels, vals = got
    cols = {k: i for i, k in enumerate(labels)}
    a = [i for k, i in cols.items() if k.startswith("a_n")]
    if len(a) != 3 or "s" not in cols or "delta" not in cols or vals.shape[1] != len(labels):
        raise BagError(f"{tp.CONTACT_STATE}: expected labels s, delta, a_n (3); got {list(labels)}")
    if "t" in cols:
        st_ns = np.array([int(round(x * 1e9)) for x in vals[:, cols["t"]].tolist()], dtype=np.int64)
    else:  # no t element: take the contact state as aligned with odom
        st_ns = t_ns[np.minimum(np.arange(len(vals)), len(t_ns) - 1)]
    cs = on_grid(st_ns, vals[:, [cols["s"], cols["delta"], *a]])
    log["s"], log["delta"], log["a_n"] = cs[:, 0], cs[:, 1], cs[:, 2:5]
    for k, v in log.items():
        if not np.all(np.isfinite(v)):
            raise BagError(f"{bag.path}: the recorded {k} holds NaN/Inf")
    return log

"""A flight log as arrays for the identification: the three topics a bridge publishes.

From a bag (``ftx8_interfaces_py.bag``; a bag directory or an ``.mcap`` file) this reads

* ``/ftx8/odom`` (nav_msgs/Odometry): p_n (m, F_n), q (body -> NED, wxyz), v_b (m/s, F_b), omega_b (rad/s);
* ``/ftx8/rotor_speed`` (sensor_msgs/JointState, velocity): measured rotor speeds w (8, rad/s);
* ``/ftx8/rotor_cmd`` (sensor_msgs/JointState, velocity): commanded rotor speeds w_cmd (8, rad/s),

each by its header stamp, decoded by the raw-CDR codecs the nodes use (``ftx8_interfaces_py.cdr``),
and puts them on one uniform grid of the odometry's median period: odometry and rotor speeds
interpolated linearly (the quaternion renormalised), the command held (zero-order hold: the last
command stamped at or before the sample, as a motor receives it). A bag that is not readable, lacks
one of the topics, has too few samples or non-finite values raises :class:`SysidError` naming the
topic (``scripts/identify.py`` exits 2 on it). Numpy and mcap only; no rclpy.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ftx8_interfaces_py import cdr, topics
from ftx8_interfaces_py.bag import BagError, open_bag

__all__ = ["SysidError", "FlightData", "read_bag", "NEEDED_TOPICS"]

#: the topics the identification reads (what a bridge publishes), with their types
NEEDED_TOPICS = {tp: topics.TOPIC_TYPES[tp] for tp in (topics.ODOM, topics.ROTOR_SPEED, topics.ROTOR_CMD)}
#: shortest flight worth identifying from (s)
MIN_DURATION_S = 2.0


class SysidError(ValueError):
    """The flight log cannot be identified from (bad or incomplete bag, too short, not finite)."""


@dataclasses.dataclass
class FlightData:
    """Uniformly sampled flight: t (N,) s; p_n (N, 3) m; q (N, 4) wxyz; v_b (N, 3) m/s; omega_b (N, 3)
    rad/s; w (N, 8) measured and w_cmd (N, 8) commanded rotor speeds, rad/s; ``dt`` s; ``source``."""

    t: np.ndarray
    p_n: np.ndarray
    q: np.ndarray
    v_b: np.ndarray
    omega_b: np.ndarray
    w: np.ndarray
    w_cmd: np.ndarray
    dt: float
    source: str = ""
    max_gap_s: float = 0.0

    def window(self, t0=None, t1=None) -> "FlightData":
        """The samples with t0 <= t <= t1 (s, the log's time)."""
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        m = (self.t >= lo) & (self.t <= hi)
        if m.sum() * self.dt < MIN_DURATION_S:
            raise SysidError(f"{self.source}: window [{t0}, {t1}] s holds {m.sum()} samples "
                             f"({m.sum() * self.dt:.2f} s); at least {MIN_DURATION_S} s are needed")
        return dataclasses.replace(self, **{k: getattr(self, k)[m] for k in
                                            ("t", "p_n", "q", "v_b", "omega_b", "w", "w_cmd")})


def _decode(bag, topic, decode, width):
    """(stamps ns (n,), values (n, width)) of ``topic``, sorted by stamp, duplicates dropped."""
    ts, rows = [], []
    for _tp, _tl, _pt, data in bag.messages([topic]):
        try:
            t_ns, vals = decode(data)
        except cdr.CdrError as exc:
            raise SysidError(f"{bag.path}: {topic}: cannot decode a message ({exc})") from None
        if len(vals) != width:
            raise SysidError(f"{bag.path}: {topic}: a message holds {len(vals)} values, expected {width}")
        ts.append(t_ns)
        rows.append(vals)
    t = np.asarray(ts, dtype=np.int64)
    v = np.asarray(rows, dtype=float).reshape(len(rows), width)
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.r_[True, np.diff(t) > 0]
    t, v = t[keep], v[keep]
    bad = ~np.all(np.isfinite(v), axis=1)
    if bad.any():
        raise SysidError(f"{bag.path}: {topic}: non-finite values at t = {t[bad][0] * 1e-9:.4f} s "
                         f"({int(bad.sum())} messages)")
    return t, v


def _odom(b):
    t_ns, vals = cdr.odom_from_cdr(b)
    return t_ns, vals


def read_bag(path, namespace: str = topics.NAMESPACE) -> FlightData:
    """The flight in the bag at ``path`` on a uniform grid (module doc); :class:`SysidError` otherwise.
    ``namespace``: the graph's (``launch.py --namespace``; default ``/ftx8``)."""
    try:
        bag = open_bag(path)
    except BagError as exc:
        raise SysidError(str(exc)) from None
    name = {tp: topics.in_namespace(tp, namespace) for tp in NEEDED_TOPICS}
    for tp, ty in NEEDED_TOPICS.items():
        if name[tp] not in bag.topics or bag.topics[name[tp]].count == 0:
            raise SysidError(f"{path}: no messages on {name[tp]} ({ty}); the identification needs "
                             f"{[name[t] for t in NEEDED_TOPICS]}; topics in the bag: {sorted(bag.topics)}")
    t_o, odom = _decode(bag, name[topics.ODOM], _odom, 13)
    t_w, w = _decode(bag, name[topics.ROTOR_SPEED], cdr.rotor_from_cdr, 8)
    t_c, wc = _decode(bag, name[topics.ROTOR_CMD], cdr.rotor_from_cdr, 8)
    for tp, tt in ((name[topics.ODOM], t_o), (name[topics.ROTOR_SPEED], t_w), (name[topics.ROTOR_CMD], t_c)):
        if len(tt) < 10:
            raise SysidError(f"{path}: {tp}: {len(tt)} messages; at least 10 are needed")
    dt_ns = float(np.median(np.diff(t_o)))
    lo = max(t_o[0], t_w[0], t_c[0])
    hi = min(t_o[-1], t_w[-1])
    if hi - lo < MIN_DURATION_S * 1e9:
        raise SysidError(f"{path}: the topics overlap for {(hi - lo) * 1e-9:.2f} s; at least "
                         f"{MIN_DURATION_S} s of {list(NEEDED_TOPICS)} together are needed")
    n = int(np.floor((hi - lo) / dt_ns)) + 1
    grid = lo + np.arange(n) * dt_ns

    def interp(ts, vals):
        return np.column_stack([np.interp(grid, ts.astype(float), vals[:, j]) for j in range(vals.shape[1])])

    o = interp(t_o, odom)
    q = o[:, 3:7] / np.linalg.norm(o[:, 3:7], axis=1, keepdims=True)
    idx = np.searchsorted(t_c, grid, side="right") - 1        # the command held at each sample
    gaps = max(float(np.diff(t_o).max()), float(np.diff(t_w).max()))
    t0 = grid[0] if grid[0] > 10**17 else 0.0                 # wall-clock stamps: from the first sample
    return FlightData(t=(grid - t0) * 1e-9, p_n=o[:, 0:3], q=q, v_b=o[:, 7:10], omega_b=o[:, 10:13],
                      w=interp(t_w, w), w_cmd=wc[idx], dt=dt_ns * 1e-9, source=str(path), max_gap_s=gaps * 1e-9)

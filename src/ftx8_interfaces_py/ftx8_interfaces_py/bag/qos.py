"""QoS profiles <-> the YAML rosbag2 stores in ``offered_qos_profiles``.

rosbag2 (Jazzy, bag metadata version 9) writes a list of profiles with the policies as lower-case
names (``history: keep_last``, ``reliability: reliable``, ...) and durations as ``{sec, nsec}``;
older bags (version <= 8) use the integer enum values. Both are read. Profiles are plain dicts here
so this module needs no rclpy; :func:`to_rclpy` and :func:`from_rclpy` convert at the edge.
"""
from __future__ import annotations

import yaml

from ..config import parse_yaml

__all__ = ["QosError", "HISTORY", "RELIABILITY", "DURABILITY", "LIVELINESS", "normalize_profile",
           "dump_profiles", "load_profiles", "from_rclpy", "to_rclpy", "playback_profile",
           "recording_profile"]

# rmw enum values (rmw/types.h), the integers of version-8 bags.
HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
LIVELINESS = {0: "system_default", 1: "automatic", 2: "manual_by_node", 3: "manual_by_topic",
              4: "unknown", 5: "best_available"}
_POLICIES = {"history": HISTORY, "reliability": RELIABILITY, "durability": DURABILITY,
             "liveliness": LIVELINESS}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE


class QosError(ValueError):
    """An offered_qos_profiles entry cannot be understood."""


def normalize_profile(p: dict) -> dict:
    """One profile with policy names (str), ``depth`` (int) and durations ``{sec, nsec}``."""
    if not isinstance(p, dict):
        raise QosError(f"QoS profile {p!r}: expected a mapping")
    out = {}
    for key, table in _POLICIES.items():
        v = p.get(key, "system_default")
        if isinstance(v, int) and not isinstance(v, bool):
            v = table.get(v, "unknown")
        if not isinstance(v, str) or v.lower() not in table.values():
            raise QosError(f"QoS profile: {key} = {v!r}: must be one of {sorted(table.values())}")
        out[key] = v.lower()
    depth = p.get("depth", 0)
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise QosError(f"QoS profile: depth = {depth!r}: must be an integer >= 0")
    out["depth"] = depth
    for key in _DURATIONS:
        d = p.get(key, {"sec": 0, "nsec": 0})
        try:
            out[key] = {"sec": int(d["sec"]), "nsec": int(d["nsec"])}
        except (TypeError, KeyError, ValueError):
            raise QosError(f"QoS profile: {key} = {d!r}: expected {{sec, nsec}}") from None
    out["avoid_ros_namespace_conventions"] = bool(p.get("avoid_ros_namespace_conventions", False))
    order = ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
             "liveliness_lease_duration", "avoid_ros_namespace_conventions")
    return {k: out[k] for k in order}


def dump_profiles(profiles) -> str:
    """The channel-metadata string (a YAML block list, version-9 spelling)."""
    profiles = [normalize_profile(p) for p in profiles]
    if not profiles:
        return ""
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False).strip()


def load_profiles(data) -> list[dict]:
    """Parse ``offered_qos_profiles`` given as YAML text (either version) or as a list."""
    if data in (None, "", []):
        return []
    if isinstance(data, str):
        try:
            data = parse_yaml(data)  # the repository's one YAML parser (duplicate keys are errors)
        except yaml.YAMLError as exc:
            raise QosError(f"offered_qos_profiles is not valid YAML: {exc}") from None
    if not isinstance(data, list):
        raise QosError(f"offered_qos_profiles = {data!r}: expected a list of profiles")
    return [normalize_profile(p) for p in data]


def _ns(d: dict) -> int:
    return d["sec"] * 1_000_000_000 + d["nsec"]


def from_rclpy(qos) -> dict:
    """An ``rclpy.qos.QoSProfile`` (e.g. from ``get_publishers_info_by_topic``) as a profile dict."""
    def dur(x):
        ns = int(x.nanoseconds)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
    return normalize_profile({
        "history": int(qos.history), "depth": int(qos.depth), "reliability": int(qos.reliability),
        "durability": int(qos.durability), "deadline": dur(qos.deadline), "lifespan": dur(qos.lifespan),
        "liveliness": int(qos.liveliness), "liveliness_lease_duration": dur(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions)})


def recording_profile(offered: list[dict], depth: int = 1000) -> dict:
    """The profile a recorder requests to match every offered one (as rosbag2 adapts it).

    Reliable only if every publisher offers reliable (a reliable reader does not match a
    best-effort writer); transient-local only if every publisher offers it (so latched data is
    received). Keep-last with a deep queue so bursts are not dropped.
    """
    offered = [normalize_profile(p) for p in offered]
    rel = "reliable" if offered and all(p["reliability"] == "reliable" for p in offered) else "best_effort"
    dur = "transient_local" if offered and all(p["durability"] == "transient_local" for p in offered) \
        else "volatile"
    return normalize_profile({"history": "keep_last", "depth": depth, "reliability": rel, "durability": dur})


def playback_profile(offered: list[dict], depth: int = 1000) -> dict:
    """The profile a player offers: the recorded one (first publisher), with a usable depth."""
    offered = [normalize_profile(p) for p in offered]
    if not offered:
        return normalize_profile({"history": "keep_last", "depth": depth, "reliability": "reliable",
                                  "durability": "volatile"})
    p = dict(offered[0])
    p["history"], p["depth"] = "keep_last", max(depth, p["depth"])
    for key, default in (("reliability", "reliable"), ("durability", "volatile")):
        if p[key] not in ("reliable", "best_effort", "transient_local", "volatile"):
            p[key] = default
    return p


def to_rclpy(profile: dict):
    """A profile dict as an ``rclpy.qos.QoSProfile`` (imports rclpy)."""
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)
    p = normalize_profile(profile)
    inv = {k: {v: i for i, v in t.items()} for k, t in _POLICIES.items()}

    def dur(d):
        ns = _ns(d)
        return Duration(nanoseconds=0) if ns >= _ns(INFINITE) else Duration(nanoseconds=ns)
    kwargs = dict(
        history=HistoryPolicy(inv["history"][p["history"]] if p["history"] != "unknown" else 1),
        depth=max(1, p["depth"]),
        reliability=ReliabilityPolicy(inv["reliability"][p["reliability"]] if p["reliability"] != "unknown" else 1),
        durability=DurabilityPolicy(inv["durability"][p["durability"]] if p["durability"] != "unknown" else 2),
        liveliness=LivelinessPolicy(inv["liveliness"][p["liveliness"]] if p["liveliness"] != "unknown" else 1),
        deadline=dur(p["deadline"]), lifespan=dur(p["lifespan"]),
        liveliness_lease_duration=dur(p["liveliness_lease_duration"]),
        avoid_ros_namespace_conventions=p["avoid_ros_namespace_conventions"])
    return QoSProfile(**kwargs)

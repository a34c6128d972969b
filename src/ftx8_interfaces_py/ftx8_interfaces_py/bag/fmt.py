"""Messages as plain data: YAML like ``ros2 topic echo``, and field-path access (``pose.position.x``).

Works on both message kinds the tools meet: rclpy message objects (``get_fields_and_field_types``)
and the objects ``mcap_ros2`` decodes from a bag's stored definition (``__slots__``). Arrays
(numpy, ``array.array``, lists, bytes) become lists. Imports numpy and PyYAML only.
"""
from __future__ import annotations

import array
import math
import re

import numpy as np
import yaml

__all__ = ["FieldError", "to_plain", "to_yaml", "field_names", "get_field", "parse_field_path",
           "flatten_numeric"]


class FieldError(KeyError):
    """A field path does not exist in a message; the message names the known fields."""

    def __str__(self):
        return self.args[0] if self.args else ""


def _fields(msg):
    get = getattr(type(msg), "get_fields_and_field_types", None)
    if get is not None:
        return list(get())
    slots = getattr(msg, "__slots__", None)
    if slots is not None and not isinstance(msg, (np.ndarray, array.array)):
        return [s for s in slots if not s.startswith("_")]
    return None


def to_plain(msg):
    """A message as nested dicts / lists / scalars (field order kept)."""
    names = _fields(msg)
    if names is not None:
        return {n: to_plain(getattr(msg, n)) for n in names}
    if isinstance(msg, (bytes, bytearray)):
        return list(msg)
    if isinstance(msg, (np.ndarray, array.array, list, tuple)):
        return [to_plain(x) for x in msg]
    if isinstance(msg, np.generic):
        return msg.item()
    return msg


class _Dumper(yaml.SafeDumper):
    pass


def _float(dumper, value):
    if math.isnan(value):
        text = ".nan"
    elif math.isinf(value):
        text = ".inf" if value > 0 else "-.inf"
    else:
        text = repr(float(value))
    return dumper.represent_scalar("tag:yaml.org,2002:float", text)


_Dumper.add_representer(float, _float)


def to_yaml(msg, flow_style: bool = False) -> str:
    """YAML text of ``msg`` (a message or plain data) as ``ros2 topic echo`` prints it."""
    plain = to_plain(msg)
    if not isinstance(plain, (dict, list)):
        return yaml.dump(plain, Dumper=_Dumper, width=float("inf"), explicit_end=False).replace("\n...\n", "\n")
    return yaml.dump(plain, Dumper=_Dumper, sort_keys=False, default_flow_style=flow_style,
                     width=float("inf"), allow_unicode=True)


_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[-?\d+\])*)$")


def parse_field_path(path: str) -> list:
    """``a.b[2].c`` -> ``['a', 'b', 2, 'c']``; a malformed path is a :class:`FieldError`."""
    out = []
    if not path:
        raise FieldError("empty field path")
    for part in path.split("."):
        m = _PART.match(part)
        if not m:
            raise FieldError(f"malformed field path {path!r} (at {part!r}); use e.g. pose.position.x or velocity[0]")
        out.append(m.group(1))
        out += [int(i) for i in re.findall(r"-?\d+", m.group(2))]
    return out


def field_names(plain, prefix: str = "") -> list[str]:
    """Every leaf field path of a plain message (arrays of scalars are one leaf)."""
    if isinstance(plain, dict):
        out = []
        for k, v in plain.items():
            out += field_names(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"]
        return out
    return [prefix.rstrip(".")] if prefix else []


def named_view(plain):
    """A labelled std_msgs/Float64MultiArray (the ftx8 internal states: ``layout.dim[0].label`` lists
    the element names) as its named fields (``conversions.named_fields``); None for anything else."""
    if not (isinstance(plain, dict) and set(plain) == {"layout", "data"}):
        return None
    dims = plain["layout"].get("dim") or []
    if not dims or not dims[0].get("label"):
        return None
    labels = dims[0]["label"].split(",")
    if len(labels) != len(plain["data"]):
        return None
    from ..conversions import named_fields
    try:
        return named_fields(labels, plain["data"])
    except ValueError:
        return None


def get_field(msg, path: str):
    """The value at ``path`` in ``msg`` (a message or plain data), as plain data. On a labelled
    array (:func:`named_view`) a path that is not one of its own fields names elements: ``K_q1``,
    ``K_q1[2]``, ``e_m[0]``, ``alloc.w_cmd``."""
    value = to_plain(msg)
    keys = parse_field_path(path)
    if isinstance(value, dict) and keys and keys[0] not in value:
        named = named_view(value)
        if named is not None:
            value = named
    walked = []
    for key in keys:
        if isinstance(key, int):
            if not isinstance(value, list):
                raise FieldError(f"field {'.'.join(walked) or '<root>'} is not an array (in {path!r})")
            if not -len(value) <= key < len(value):
                raise FieldError(f"index {key} out of range for {'.'.join(walked)} (length {len(value)})")
            value = value[key]
            walked[-1] = f"{walked[-1]}[{key}]"
            continue
        if not isinstance(value, dict) or key not in value:
            known = sorted(value) if isinstance(value, dict) else []
            where = ".".join(walked) or "the message"
            raise FieldError(f"no field {key!r} in {where} (path {path!r}); known fields: {known}")
        value = value[key]
        walked.append(key)
    return value


def flatten_numeric(value) -> list[float]:
    """A scalar or a (nested) array/dict of numbers as a flat list of floats; else :class:`FieldError`."""
    if isinstance(value, bool):
        return [float(value)]
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, list):
        return [x for v in value for x in flatten_numeric(v)]
    if isinstance(value, dict):
        return [x for v in value.values() for x in flatten_numeric(v)]
    raise FieldError(f"value {value!r} is not numeric")
